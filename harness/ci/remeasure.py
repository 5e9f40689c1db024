"""Re-measuring a group before calling it slower: the one loop that compare and gate share.

A shared machine has windows of a second or more in which a co-tenant slows a whole unit of
trials, and no floor or median taken inside that unit can see past it. So a group whose
timing fails is run again from its run's run.json arguments (same seed, so the same targets;
the code installed here; local workers; a temporary directory), up to N times. After each
rerun the caller judges the group again, on the run pooled with its reruns so far
(:func:`harness.ci.runs.pool`: per trial the fastest measurement) or on the rerun alone, and
stops at the first attempt that passes. A real slowdown is in the code, so it is in every
measurement and pooling cannot hide it. A run made at another git commit than the code here
is not re-measured.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from robots.errors import InputError, RunError

from ..run import run as run_benchmark
from ..run.config import RunConfig, load_plugins
from ..run.machine import git_commit
from .runs import Key, Run, load_run, pool

DEFAULT_CONFIRM = 3  # reruns of a slower group before it is called slower (compare and gate --confirm)


def check_attempts(attempts) -> int:
    """``attempts`` as a rerun count: an integer >= 0, else RunError."""
    if not isinstance(attempts, int) or isinstance(attempts, bool) or attempts < 0:
        raise RunError(f"--confirm must be a non-negative integer (reruns of a slower group), got {attempts!r}")
    return attempts


def rerun_config(run: Run, key: Key) -> RunConfig:
    """The RunConfig that re-measures one robot x solver x suite of ``run``: its run.json arguments
    (seed, start, n, tolerances, iteration cap, batch, workers), that group alone, local workers, with
    the plugin modules the run recorded loaded here.

    Raises:
        RunError: run.json has no usable arguments, it was made at another git commit than the code
            here (a rerun would measure different code), or a plugin it recorded cannot be loaded.
    """
    args = run.meta.args
    if not all(k in args for k in ("robots", "solvers", "suites", "seed", "n")):
        raise RunError("run.json has no run arguments to repeat")
    made_at = run.meta.git_commit
    here = git_commit().get("commit")
    if made_at and here and made_at != here:
        raise RunError(f"the run was made at commit {made_at[:12]}, the code here is {here[:12]}")
    recorded = [m for m in (run.meta.data.get("plugins") or []) if isinstance(m, str)]
    if recorded:  # the solver may live in a plugin: re-measure with the run's own, or not at all
        try:
            load_plugins(recorded)
        except InputError as e:
            raise RunError(f"the run used plugin(s) {', '.join(recorded)}, which cannot be loaded here: {e}") from None
    d = dict(args, robots=[key[0]], solvers=[key[1]], suites=[key[2]], executor="local", scheduler=None)
    try:
        return RunConfig.from_dict(d)
    except (TypeError, ValueError) as e:
        raise RunError(f"run.json's arguments cannot be repeated: {e}") from None


def reruns(run: Run, key: Key, attempts: int, what: str, log=None):
    """Re-measure group ``key`` of ``run`` up to ``attempts`` times: yield (rerun, pooled) after each.

    ``pooled`` is ``run`` pooled with every rerun so far. The caller judges each and stops the
    loop (``break``) at the first that passes. ``what`` begins the line logged before each
    rerun ("compare: panda/dls/reachable is slower (x1.43)").

    Raises:
        RunError: the run cannot be repeated here (:func:`rerun_config`), before any rerun.
    """
    cfg = rerun_config(run, key)
    log = log or sys.stderr
    pooled = run
    with tempfile.TemporaryDirectory(prefix="ikbench-rerun-") as tmp:
        for attempt in range(1, attempts + 1):
            print(f"{what}; re-measuring it (rerun {attempt} of {attempts})", file=log, flush=True)
            out = Path(tmp) / f"{attempt}-{'-'.join(key)}"
            run_benchmark(cfg, out, progress=False)
            rerun = load_run(out, f"rerun {attempt} of {'/'.join(key)}")
            pooled = pool(pooled, rerun, key)
            yield rerun, pooled
