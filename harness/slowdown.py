"""A test-only slowdown, to prove that compare and gate catch a slower solver.

``IKBENCH_TEST_SLOWDOWN="dls=1.5"`` (a comma-separated list of SOLVER=FACTOR, FACTOR >= 1)
makes the runner stretch every timed solve of that solver to FACTOR times its measured
duration: after the solve returns, and before the clock is read for the last time (gc still
off), the worker busy-waits until t0 + FACTOR * (t1 - t0). The wait is CPU work inside the
timed region, so it behaves like a slower solver: it is affected by the same machine noise,
and the results (q, iterations, success) are unchanged. A sleep would not do: its resolution
(~0.1 ms) is coarser than many solves. run.json records the factors of a run made with it.
"""

from __future__ import annotations

import math
import os
import time

from robots.errors import RunError

ENV = "IKBENCH_TEST_SLOWDOWN"


def factors(environ=None) -> dict[str, float]:
    """The factors in ``IKBENCH_TEST_SLOWDOWN`` ({} when unset or empty).

    Raises:
        RunError: a malformed entry, a factor that is not a finite number >= 1, or an
            unknown solver name (the known ones are listed).
    """
    text = (os.environ if environ is None else environ).get(ENV, "").strip()
    if not text:
        return {}
    out: dict[str, float] = {}
    for item in text.split(","):
        name, eq, value = item.strip().partition("=")
        try:
            f = float(value)
        except ValueError:
            f = math.nan
        if not eq or not name or not (math.isfinite(f) and f >= 1):
            raise RunError(f"{ENV}={text!r}: each entry must be SOLVER=FACTOR with FACTOR >= 1, got {item.strip()!r}")
        import solvers

        solvers.get_class(name.strip())  # UnknownNameError lists the solvers
        out[name.strip()] = f
    return out


def stretch(t0_ns: int, t1_ns: int, factor: float) -> int:
    """Busy-wait until t0 + factor * (t1 - t0) [ns]; return the clock read at the end (perf_counter_ns)."""
    until = t0_ns + int(factor * (t1_ns - t0_ns))
    now = time.perf_counter_ns()
    while now < until:
        now = time.perf_counter_ns()
    return now
