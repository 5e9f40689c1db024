"""Solvers with injected faults, for the runner's fault-containment tests.

Not a test module. The classes are registered only where they are wanted, never silently in
the pytest process (other test modules list every registered solver when they are collected,
and must not meet a solver that hangs on purpose):

- in a process whose ``IKBENCH_PLUGINS`` names this module (a CLI run in a subprocess), and in
  any multiprocessing child (the runner's worker processes import this module by name);
- in the pytest process, only between :func:`install` and :func:`uninstall` (the tests'
  module-scoped fixtures).

Each fault hits only the trials whose seed selects it, so a test can check that the fault
costs only those trials; the others are solved by damped least squares.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from dataclasses import replace

import numpy as np

from solvers.base import REGISTRY, IKResult
from solvers.jacobian import DLS

CLASSES: list[type] = []


def register(cls):
    """Collect a fault class (registered by :func:`install`)."""
    CLASSES.append(cls)
    return cls


def install() -> None:
    """Register every fault solver (idempotent)."""
    for cls in CLASSES:
        REGISTRY.setdefault(cls.name, cls)


def uninstall() -> None:
    """Remove the fault solvers from the registry."""
    for cls in CLASSES:
        if REGISTRY.get(cls.name) is cls:
            del REGISTRY[cls.name]


def _wanted() -> bool:
    plugins = [m.strip() for m in os.environ.get("IKBENCH_PLUGINS", "").split(",")]
    return __name__ in plugins or multiprocessing.parent_process() is not None


FAULT_MESSAGE = "injected fault"


def hit(seed, every: int) -> bool:
    """True for the trials this fault hits: seed divisible by ``every``."""
    return seed is not None and seed % every == 0


class _Faulty(DLS):
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver
    every = 2

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        if hit(seed, self.every):
            return self.fault(kin, q0, deadline_ns)
        return super().solve(kin, target, q0, tol_pos, tol_rot, max_iters, seed=seed, record=record,
                             deadline_ns=deadline_ns)


@register
class Raises(_Faulty):
    name = "fault-raise"
    description = "test fault: raises RuntimeError on even seeds"

    def fault(self, kin, q0, deadline_ns):
        raise RuntimeError(FAULT_MESSAGE)


@register
class ReturnsNaN(_Faulty):
    name = "fault-nan"
    description = "test fault: returns a NaN configuration on even seeds"

    def fault(self, kin, q0, deadline_ns):
        q = np.full(kin.dof, np.nan)
        return IKResult(q=q, success=True, iterations=1, pos_err=0.0, rot_err=0.0, status="converged")


@register
class Hangs(_Faulty):
    name = "fault-hang"
    description = "test fault: ignores its deadline and sleeps for an hour on seeds divisible by 3"
    every = 3

    def fault(self, kin, q0, deadline_ns):
        time.sleep(3600)


@register
class Overruns(_Faulty):
    name = "fault-overrun"
    description = "test fault: works until its deadline, then returns status timeout, on seeds divisible by 3"
    every = 3

    def fault(self, kin, q0, deadline_ns):
        while time.perf_counter_ns() < deadline_ns:
            time.sleep(0.001)
        q = np.array(q0, dtype=float)
        return IKResult(q=q, success=False, iterations=0, pos_err=1.0, rot_err=1.0, status="timeout",
                        message="per-solve time budget exceeded")


@register
class Dies(_Faulty):
    name = "fault-die"
    description = "test fault: kills its own process (SIGKILL) on seeds divisible by 4"
    every = 4

    def fault(self, kin, q0, deadline_ns):
        os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(10)


@register
class Late(DLS):
    """DLS that ignores its deadline and answers after a 2 ms sleep: under --protocol time with a smaller
    budget, a good answer that comes too late."""

    name = "test-late"
    description = "test fault: damped least squares without a deadline, after a 2 ms sleep"
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        time.sleep(0.002)
        return super().solve(kin, target, q0, tol_pos, tol_rot, max_iters, seed=seed, record=record)


@register
class Slow(DLS):
    """DLS that sleeps a little before every solve: gives the kill-and-resume test time to kill."""

    name = "fault-slow"
    description = "test fault: damped least squares after a 20 ms sleep"
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver

    def solve(self, *args, **kwargs):
        time.sleep(0.02)
        return super().solve(*args, **kwargs)


@register
class Lies(_Faulty):
    name = "fault-lie"
    description = "test fault: claims convergence at its start configuration on even seeds"

    def fault(self, kin, q0, deadline_ns):
        return IKResult(q=np.array(q0, dtype=float), success=True, iterations=0, pos_err=0.0, rot_err=0.0,
                        status="converged")


@register
class LeavesLimits(_Faulty):
    name = "fault-limits"
    description = "test fault: returns a configuration 0.1 rad past every upper joint limit on even seeds"

    def fault(self, kin, q0, deadline_ns):
        q = kin.joint_limits[:, 1] + 0.1
        return IKResult(q=q, success=False, iterations=1, pos_err=1.0, rot_err=1.0, status="max_iters")


@register
class PlanarOnly(DLS):
    name = "test-planar-only"
    description = "test solver: damped least squares that supports only robots of at most 3 joints"
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver

    def supports(self, kin):
        if kin.dof > 3:
            return False, f"supports at most 3 joints, {kin.robot.name} has {kin.dof}"
        return True, ""


@register
class Unavailable(DLS):
    name = "test-unavailable"
    description = "test solver: never available (its library is 'not installed')"
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver

    @classmethod
    def available(cls):
        return False, "pip install ikbench-test-nothing"


@register
class ReturnsGarbage(_Faulty):
    name = "fault-garbage"
    description = "test fault: returns None instead of an IKResult on even seeds"

    def fault(self, kin, q0, deadline_ns):
        return None



@register
class TurnsOutsideLimits(DLS):
    """dls, with joint 1 then turned by a whole turn: the same pose, q outside the limits (joint 1's
    range is less than a turn on the arms it is used on)."""

    name = "fault-turn"

    def solve(self, kin, target, q0, *args, **kwargs):
        res = super().solve(kin, target, q0, *args, **kwargs)
        q = res.q.copy()
        q[0] += 2 * np.pi
        return replace(res, q=q)


@register
class NeverConverges(DLS):
    """dls limited to one iteration per search whatever the cap: it fails (almost) every target."""

    name = "test-one-step"

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, **kwargs):
        return super().solve(kin, target, q0, tol_pos, tol_rot, 1, **kwargs)


if _wanted():
    install()
