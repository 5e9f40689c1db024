"""The compiled kernels as groups a run needs, and compiling the missing ones ahead of the solves.

numba compiles a kernel on its first call and keeps the machine code in its cache (beside the
kernel modules, or where ``NUMBA_CACHE_DIR`` says), so only a first run pays: tens of seconds for
lm-fast's solve and the closed forms. :func:`prepare` does that work before a run's first solve,
once, with the groups compiled side by side in processes of their own, so that no trial waits for
it, the worker processes load the code from the cache, and the run can say what the first run
cost.
"""

from __future__ import annotations

import importlib
import os
import time

GROUPS = {
    "lm": ("solvers._lmkernel", ("solve_single",)),
    "lm-batch": ("solvers._lmkernel", ("solve_many",)),
    "analytic": ("solvers._analytickernel", ("solve_arm", "solutions", "nearest", "raw_solutions", "fk_into",
                                             "arm_angle")),
    "analytic-batch": ("solvers._analytickernel", ("nearest_many",)),
}
"""Group name -> (kernel module, its entry points): what a solve of each kind calls."""


def _module(group: str):
    name, _ = GROUPS[group]
    return importlib.import_module(name)


def missing(groups) -> list[str]:
    """The groups of ``groups`` (names of :data:`GROUPS`) with an entry point neither compiled in this
    process nor in numba's cache, in order."""
    return [g for g in dict.fromkeys(groups) if _module(g).missing(GROUPS[g][1])]


def ready_here(groups) -> None:
    """Compile (or load) ``groups`` in this process."""
    for g in groups:
        _module(g).ready(GROUPS[g][1])


def prepare(groups, processes: int | None = None) -> tuple[list[str], float]:
    """Compile the groups of ``groups`` that are missing, into numba's cache, each in a process of its own
    (at most ``processes`` at a time, default the cores), and return (the groups compiled, wall seconds).
    Nothing is compiled (and ([], 0.0) returned) when every group is cached already or numba is absent.

    Raises:
        RuntimeError: a group failed to compile (the message of the failure).
    """
    todo = missing(groups)
    if not todo:
        return [], 0.0
    t0 = time.monotonic()
    n = max(1, min(len(todo), processes or os.cpu_count() or 1))
    if n == 1:
        ready_here(todo)
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(n) as pool:
            pool.map(ready_here, [[g] for g in todo])
    return todo, time.monotonic() - t0
