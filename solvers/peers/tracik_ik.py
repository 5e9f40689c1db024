"""TRAC-IK (Beeson and Ames) through ``pytracik``: KDL's Newton iteration with random restarts and an
NLopt SQP solve, run side by side in two threads until one succeeds or the timeout passes.

Settings and why:

- The model is ``pytracik.TRAC_IK("base", "ee", urdf, timeout, epsilon, solve_type)`` on the robot's
  URDF (:func:`robots.urdf.urdf_path`), from the base link to the ``ee`` link, built once per robot
  and setting. TRAC-IK reads the URDF's joint limits into floats (2.8973 becomes 2.8973000049...), so an
  answer on a limit would lie up to about 1e-7 outside it; the adapter gives it the robot's limits as
  doubles (``set_joint_limits``, which rebuilds both inner solvers). Continuous joints keep TRAC-IK's
  unbounded range; their answers are moved by whole turns into the robot's (-pi, pi] after the clock.
  TRAC-IK's FK of the URDF equals MuJoCo's to about 1e-15 (tests/test_peers.py).
- ``solve_type``: TRAC-IK's Speed (default: the first solution found), Distance (the solution nearest
  the seed found within the timeout), Manip1 or Manip2 (the most manipulable by two measures); all but
  Speed use the whole timeout.
- ``timeout`` [s] (default 0.005, TRAC-IK's own): the budget of one call, which TRAC-IK counts in wall
  time rather than iterations. Under every protocol a search is one call from the harness's start, so
  this is TRAC-IK's per-search budget; ``max_iters`` does not apply and a deadline does not stop a
  call (C++, uninterruptible), so under ``--protocol time`` the last search may overrun the budget by
  up to the timeout.
- ``epsilon``: TRAC-IK stops when every component of the error twist (the position error [m] and the
  rotation vector [rad], each of three components) is below epsilon, so an answer it accepts can be
  sqrt(3) epsilon away in position and in rotation. ``"auto"`` (default) sets epsilon =
  min(tol_pos, tol_rot) / sqrt(3), so that every answer TRAC-IK accepts meets the protocol's
  tolerance (5.8e-6 at the strict 1e-5 m / 1e-4 rad); TRAC-IK's default 1e-5 is ``epsilon=1e-5``, with
  which some accepted answers miss the strict position tolerance.
- Seeding: TRAC-IK's restarts draw from C's ``rand()``; a solve with a seed first calls ``srand`` with
  it (as rtb-lm's adapter does). Its two threads and its wall-clock timeout still make the answer
  depend on timing wherever a restart is needed, so TRAC-IK is not deterministic.
- On failure TRAC-IK returns no configuration (the binding leaves it unset) and keeps no iterate, so the
  adapter reports no answer (``IKResult.answered`` False; the trial's answer and errors stay empty), with
  status "max_iters" and a message saying so. ``iterations`` counts calls (1).
- What is timed (:meth:`TracIK.prepare`): ``srand`` and the ``pytracik.ik(solver, seed, x, y, z, qx, qy,
  qz, qw)`` call, on the seed in TRAC-IK's joint order and the target's quaternion computed before.
"""

from __future__ import annotations

import math

import numpy as np

from robots.chain import FIXED
from robots.errors import InputError

from ..base import Param, one_of, positive, register
from ._common import PeerSolver, no_answer, result
from .rtb_ik import c_srand, srand_seed

SOLVE_TYPES = ("Speed", "Distance", "Manip1", "Manip2")


def auto_epsilon(tol_pos: float, tol_rot: float) -> float:
    """TRAC-IK's epsilon for which its every accepted answer meets both tolerances:
    min(tol_pos, tol_rot) / sqrt(3) (its test is per component of the 3-vectors)."""
    return min(tol_pos, tol_rot) / math.sqrt(3.0)


class _Model:
    """A TRAC_IK solver of one robot at one (timeout, epsilon, solve type), with the maps of joint order."""

    def __init__(self, robot, timeout: float, eps: float, solve_type: str):
        import pytracik

        from robots.urdf import BASE_LINK, EE_LINK, urdf_path

        self.pt = pytracik
        self.solver = pytracik.TRAC_IK(BASE_LINK, EE_LINK, urdf_path(robot).read_text(), float(timeout), float(eps),
                                       getattr(pytracik.SolveType, solve_type))
        self.perm = np.array([link.qindex for link in robot.chain().links if link.joint != FIXED])
        n = pytracik.get_num_joints(self.solver)
        if n != robot.dof:
            raise InputError(f"TRAC-IK's chain of {robot.name} has {n} joints, the robot {robot.dof}")
        lo = np.array(pytracik.get_joint_lower_bounds(self.solver))
        hi = np.array(pytracik.get_joint_upper_bounds(self.solver))
        cont = np.array(getattr(robot, "continuous", (False,) * robot.dof), dtype=bool)[self.perm]
        lim = robot.joint_limits[self.perm]
        lo = np.where(cont, lo, lim[:, 0])
        hi = np.where(cont, hi, lim[:, 1])
        pytracik.set_joint_limits(self.solver, lo.tolist(), hi.tolist())
        self.continuous = np.flatnonzero(np.array(getattr(robot, "continuous", (False,) * robot.dof), dtype=bool))
        self.srand = c_srand()

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """TRAC-IK's (KDL's) FK of the robot's q."""
        T = self.pt.fk(self.solver, np.asarray(q, dtype=float)[self.perm])
        return T[:3, 3], T[:3, :3]


@register
class TracIK(PeerSolver):
    """TRAC-IK through pytracik on the URDF (see the module docstring)."""

    name = "trac-ik"
    description = "TRAC-IK (KDL Newton with restarts and NLopt SQP, two threads) on the URDF, pytracik"
    MODULES = ("pytracik",)
    HINT = "pip install 'ikbench[peers]'"
    PARAMS = {
        "solve_type": Param("Speed", one_of(*SOLVE_TYPES), " or ".join(SOLVE_TYPES), "TRAC-IK's solve type"),
        "timeout": Param(0.005, positive, "> 0", "TRAC-IK's time budget per call (one search) [s]"),
        "epsilon": Param("auto", lambda x: x == "auto" or positive(x), "auto or > 0",
                         "TRAC-IK's per-component tolerance; auto: min(tol_pos, tol_rot) / sqrt(3)"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        import weakref

        self._by_robot: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def supports(self, kin):
        ok, why = super().supports(kin)
        if ok and len(kin.task_rows) != 6:
            return False, f"TRAC-IK solves full poses; {kin.robot.name} has a {len(kin.task_rows)}-row task"
        return ok, why

    def epsilon_for(self, tol_pos: float, tol_rot: float) -> float:
        return auto_epsilon(tol_pos, tol_rot) if self.epsilon == "auto" else float(self.epsilon)

    def model_at(self, kin, eps: float) -> _Model:
        """The TRAC_IK solver of ``kin``'s robot at epsilon ``eps`` (built once per robot and epsilon)."""
        models = self._by_robot.get(kin.robot)
        if models is None:
            models = self._by_robot[kin.robot] = {}
        m = models.get(eps)
        if m is None:
            self.model_for(kin)  # imports, with the pip command when missing
            m = models[eps] = _Model(kin.robot, self.timeout, eps, self.solve_type)
        return m

    def _build(self, robot):
        return None

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        m = self.model_at(kin, self.epsilon_for(tol_pos, tol_rot))
        ik, solver, srand = m.pt.ik, m.solver, m.srand
        q_start = np.clip(np.asarray(q0, dtype=float), kin.joint_limits[:, 0], kin.joint_limits[:, 1])
        seed_q = np.ascontiguousarray(q_start[m.perm])
        w, x, y, z = (float(v) for v in target.quat)
        px, py, pz = (float(v) for v in target.p)
        cseed = None if seed is None else srand_seed(seed)

        def call(deadline_ns=None):
            if cseed is not None:
                srand(cseed)
            return ik(solver, seed_q, px, py, pz, x, y, z, w)

        def finish(out):
            out = np.asarray(out, dtype=float)
            if out[0] < 0:  # TRAC-IK keeps no iterate to report: no answer of its own
                return no_answer(q_start, 1, message=f"TRAC-IK found no solution within its {self.timeout:g} s "
                                                     f"timeout; it returns no configuration then")
            q = np.empty(kin.dof)
            q[m.perm] = out[1:]
            if len(m.continuous):
                q[m.continuous] = np.mod(q[m.continuous] + math.pi, 2 * math.pi) - math.pi
            return result(kin, target, q, tol_pos, tol_rot, 1, stopped="max_iters",
                          history=_history(kin, target, q_start, q) if record else None,
                          message=f"TRAC-IK found {int(out[0])} solution(s)")

        return call, finish


def _history(kin, target, q0, q) -> np.ndarray:
    from ..loop import pose_errors

    e0, e = pose_errors(kin, target, q0), pose_errors(kin, target, q)
    return np.array([[e0[0], e0[1], float(np.linalg.norm(q - q0))], [e[0], e[1], 0.0]])
