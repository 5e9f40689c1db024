"""The first code of every worker process of ikbench's own Dask LocalCluster.

The cluster puts this folder first on the workers' PYTHONPATH and sets ``IKBENCH_DASK_WORKER=1``, so
that Python's ``site`` runs this module before anything else is imported: Ctrl-C is ignored from then
on. The workers share the terminal of the run, whose Ctrl-C reaches every process of its group, and
ikbench alone handles it; a worker still importing (the cluster starting, or a worker restarted by its
nanny) would print a KeyboardInterrupt traceback. Any other ``sitecustomize`` on the path then runs
as it would have.
"""

import importlib.machinery
import importlib.util
import os
import signal
import sys

if os.environ.get("IKBENCH_DASK_WORKER") == "1":
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_the_next_one() -> None:
    here = os.path.dirname(os.path.abspath(__file__))
    rest = [p for p in sys.path if os.path.abspath(p or ".") != here]
    spec = importlib.machinery.PathFinder.find_spec("sitecustomize", rest)
    if spec is not None and spec.loader is not None:
        spec.loader.exec_module(importlib.util.module_from_spec(spec))


_run_the_next_one()
