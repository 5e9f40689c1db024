"""EAIK (Ostermeier et al.): every solution of a pose, by its subproblem decomposition of the robot.

Settings and why:

- The model is ``EAIK.Robot(H, P, R6T, fixed_axes, True)`` (the binding under EAIK's ``HPRobot``, which
  would fix R6T to the identity) from the robot's own chain (:mod:`solvers.peers._geometry`): the joint
  axes and points at q = 0 in the base frame, the ``ee`` site's offset and rotation as the tool. So
  it runs on any arm EAIK decomposes, built-in or a user's file; :meth:`EAIKSolver.supports` says why
  not where EAIK finds no decomposition (``has_known_decomposition``) or a joint is not a hinge. Before
  an arm is accepted, EAIK's own FK (``fwdkin``) of the model must equal MuJoCo's to 1e-9 at seeded
  random configurations (it does on ur5e, panda, iiwa7 and gen3: about 1e-15).
- A 7-joint arm is solved with one joint held (EAIK's ``fixed_axes``): ``fixed_joint`` (default: the
  first of 7, 3, 1, 2, 4, 5, 6 that EAIK decomposes: joint 7 on the Panda and the iiwa, as the closed
  form's and frankik's q7, joint 3 on the Gen3) at ``fixed_value`` (default: the start's value, within
  the limits). EAIK builds a model per held value; the adapter builds it in ``prepare``, outside the
  clock, and keeps the last few (about 20-100 us each).
- What is timed (:meth:`EAIKSolver.prepare`): one ``robot.calculate_IK(T)`` on the 4x4 target. Its
  solutions (``Q``, with ``is_LS``) are mapped to the limits, sorted and checked after the clock
  (:mod:`solvers.peers._solutions`); a least-squares solution is not counted as one.
"""

from __future__ import annotations

import numpy as np

from ..base import register
from ._common import peer_available
from ._geometry import FK_TOL, GENERIC_VALUES, Screws, fk_mismatch, lock_candidates
from ._solutions import HELD_PARAMS, SolutionSetPeer

HINT = "pip install 'ikbench[peers]'"


class _Plan:
    """The robot's chain for EAIK: (H, P) in chain order, the tool rotation, the held joint (chain index and
    robot joint index, or None), and the chain order of the robot's joints."""

    def __init__(self, s: Screws, lock: int | None):
        self.H, self.P = s.hp()
        self.R6T = s.R_T.copy()
        self.lock = lock
        self.order = np.array(s.joints)  # chain position k holds robot joint order[k]
        self.joint = None if lock is None else int(s.joints[lock])
        self.dof = s.n


def _robot(plan: _Plan, value):
    import eaik.pybindings.EAIK as E

    fixed = [] if plan.lock is None else [(int(plan.lock), float(value))]
    return E.Robot(plan.H.T, plan.P.T, plan.R6T, fixed, True)


def _checked(kin, plan: _Plan, value) -> str:
    """"" when EAIK decomposes the robot held at ``value`` and its FK equals MuJoCo's; else why not."""
    rob = _robot(plan, value)
    if not rob.has_known_decomposition():
        return rob.get_kinematic_family()

    def fk(q):
        T = rob.fwdkin(np.asarray(q, dtype=float)[plan.order])
        return T[:3, 3], T[:3, :3]

    err = fk_mismatch(kin, fk, held=None if plan.joint is None else (plan.joint, value))
    return "" if err <= FK_TOL else f"its FK differs from MuJoCo's by {err:.1e}"


@register
class EAIKSolver(SolutionSetPeer):
    """EAIK's calculate_IK: every solution of a pose (see the module docstring)."""

    name = "eaik"
    description = "EAIK: every solution by subproblem decomposition (6R, or 7R with one joint held)"
    MODULES = ("eaik",)
    HINT = HINT
    LIBRARY = "EAIK"
    PARAMS = dict(HELD_PARAMS)

    @classmethod
    def available(cls):
        return peer_available(("eaik", "eaik.pybindings.EAIK"), cls.HINT)  # the package, then its binding

    def held(self, plan):
        return plan.joint

    def _plan(self, kin):
        name = kin.robot.name
        if kin.dof not in (6, 7):
            return None, f"EAIK's adapter takes 6-joint arms and 7-joint arms with one joint held; {name} has " \
                         f"{kin.dof} joints"
        if kin.dof == 6 and self.fixed_joint != "auto":
            return None, f"fixed_joint={self.fixed_joint} applies to 7-joint arms; {name} has 6 joints, none held"
        s = Screws.of(kin)
        if kin.dof == 6:
            plan = _Plan(s, None)
            why = _checked(kin, plan, None)
            return (plan, "") if not why else (None, f"EAIK does not decompose {name}: {why}")
        if self.fixed_joint != "auto":
            chain_pos = [list(s.joints).index(self.fixed_joint - 1)]
        else:
            chain_pos = [list(s.joints).index(j) for j in lock_candidates(kin.dof)]
        tried = []
        for k in chain_pos:
            plan = _Plan(s, k)
            whys = [_checked(kin, plan, _held_check_value(kin, plan, v)) for v in GENERIC_VALUES]
            if not any(whys):
                return plan, ""
            tried.append(f"joint {plan.joint + 1} held: {next(w for w in whys if w)}")
        return None, f"EAIK does not decompose {name} with a joint held ({'; '.join(tried)})"

    def _model(self, plan, value):
        return _robot(plan, value)

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        plan = self.require(kin)
        value = self.held_value(kin, plan, q0)
        plan, rob = self.model_at(kin, value)
        T = np.eye(4)
        T[:3, :3] = target.R
        T[:3, 3] = target.p
        ik = rob.calculate_IK
        q_start = np.array(q0, dtype=float)
        order = plan.order

        def call(deadline_ns=None):
            return ik(T)

        def finish(sol):
            Qc = np.asarray(sol.Q, dtype=float).reshape(-1, plan.dof)
            Q = np.empty_like(Qc)
            Q[:, order] = Qc
            if plan.joint is not None:  # EAIK gives the held joint its value; keep it exact
                Q[:, plan.joint] = value
            return self.answer(kin, target, q_start, Q, np.asarray(sol.is_LS, dtype=bool), tol_pos, tol_rot, record)

        return call, finish


def _held_check_value(kin, plan: _Plan, v: float) -> float:
    """A generic value of the held joint within its limits."""
    lo, hi = kin.joint_limits[plan.joint]
    return float(min(hi, max(lo, v)))
