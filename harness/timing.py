"""The calibration floor that ``time_floor_norm`` (harness/compare.py) divides by.

Why short blocks and why often: on a shared machine the speed of a core changes over windows of
about a second (other processes, a virtual CPU whose host is busy: that lost time is
counted as the process's own CPU time here, so CPU clocks do not help). Measured on this
2-core machine under load: whole groups of 20 trials ran 2x slower than in a rerun minutes
later, while a calibration timed once when the worker started saw none of it. So the
reference must be timed in the same window as the solve it normalises.

Why the minimum of short repeats: noise only ever adds time (a preemption, a cache refill),
so the fastest of a few repeats of a fixed workload is the best estimate of what the core
can do right now; a median of long repeats absorbs the very interruptions it should
exclude.

The workload: ``CALLS`` MuJoCo FK + Jacobian evaluations of the Panda at fixed
configurations, each followed by the 6x6 damped least-squares solve (J J^T + lambda^2 I) x = e,
the core of one differential IK iteration. :meth:`LocalCalibration.measure` returns the
minimum over ``REPEATS`` repeats [s].
"""

from __future__ import annotations

import gc
import time

import numpy as np

import robots

ROBOT = "panda"
CALLS = 10  # FK + Jacobian + 6x6 solve per repeat (~50 us on this machine)
REPEATS = 20
CONFIGURATIONS = 8
DAMPING = 0.05
DESCRIPTION = (f"call_floor_s: the fastest of {REPEATS} blocks of {CALLS} calls (MuJoCo FK + Jacobian of the {ROBOT}, "
               f"then the 6x6 damped least-squares solve) per calibration, divided by {CALLS}; the run's is the "
               f"minimum over every calibration of every worker and the samples each worker takes after every unit "
               f"of trials")

_instance: "LocalCalibration | None" = None


def call_floor() -> float:
    """One call of the workload at this process's fastest right now [s]: :meth:`LocalCalibration.measure` / CALLS."""
    global _instance
    if _instance is None:
        _instance = LocalCalibration()
    return _instance.measure() / CALLS


class LocalCalibration:
    """The per-trial calibration workload; owns its kinematics object and buffers."""

    def __init__(self):
        robot = robots.load(ROBOT)
        self.kin = robot.kinematics()
        rng = np.random.default_rng(7)
        self.Q = robot.random_q(rng, CONFIGURATIONS)
        self.e = rng.standard_normal(6)
        self.lam2 = DAMPING * DAMPING
        self.measure()  # first-call costs

    def measure(self) -> float:
        """Minimum over REPEATS repeats of the workload [s], gc off."""
        fkj, Q, e, lam2, solve = self.kin.fk_jacobian, self.Q, self.e, self.lam2, np.linalg.solve
        best = None
        was = gc.isenabled()
        gc.disable()
        try:
            for _ in range(REPEATS):
                t0 = time.perf_counter_ns()
                for i in range(CALLS):
                    _p, _R, J = fkj(Q[i % CONFIGURATIONS])
                    A = J @ J.T
                    A.flat[::7] += lam2
                    solve(A, e)
                dt = time.perf_counter_ns() - t0
                best = dt if best is None or dt < best else best
        finally:
            if was:
                gc.enable()
        return best * 1e-9
