"""IK-Geo (Elias and Wen), its Python binding ``ik_geo``: every solution of a pose by subproblems.

Settings and why:

- IK-Geo has one solver per kinematic family, each a factory ``Robot.<family>(H, P)`` taking the joint
  axes H (6, 3) and the offsets P (7, 3) at q = 0 in the base frame, with no tool rotation (it solves
  for R_06). The adapter reads both from the robot's chain (:mod:`solvers.peers._geometry`) and picks
  the family, with the points of intersecting axes made to coincide as IK-Geo's solvers assume: a
  spherical wrist (axes 4, 5, 6 meeting) with axes 1, 2 meeting (``spherical_two_intersecting``), with
  axes 2, 3 parallel (``spherical_two_parallel``) or alone (``spherical``); axes 2, 3, 4 parallel with
  axes 5, 6 meeting (``three_parallel_two_intersecting``, the UR5e) or not (``three_parallel``). These
  are IK-Geo's closed-form solvers; its search-based ones (``two_parallel``, ``two_intersecting``,
  ``gen_six_dof``) sample a 1-D or 2-D search and are not used, so an arm that needs one is not
  supported, with the reason.
- A spherical shoulder is a spherical wrist of the chain read from the tool back to the base
  (:meth:`~solvers.peers._geometry.Screws.reversed`): the Panda with q7 held is
  ``spherical_two_intersecting`` that way, solved for the inverse of the target pose.
- A 7-joint arm is solved with one joint held (``fixed_joint``, default: the first of 7, 3, 1, 2, 4, 5, 6
  that gives a closed-form family; ``fixed_value``, default the start's value), folded into the axes and
  the tool. A model per held value is built in ``prepare``, outside the clock (a few microseconds).
- The binding takes and returns rotation matrices transposed (row-major data read as column-major):
  ``get_ik`` is passed R_06^T, and ``forward_kinematics`` returns R_06^T. Found by FK: before an arm is
  accepted, IK-Geo's ``forward_kinematics`` of the model (transposed back, times the tool rotation)
  must equal MuJoCo's FK to 1e-9 at seeded random configurations.
- What is timed (:meth:`IKGeoSolver.prepare`): one ``robot.get_ik(R, t)`` on the target already in
  IK-Geo's frame and layout. Its solutions (each with IK-Geo's least-squares flag) are mapped to the
  limits, sorted and checked after the clock (:mod:`solvers.peers._solutions`).
"""

from __future__ import annotations

import numpy as np

from ..base import register
from ._geometry import FK_TOL, GENERIC_VALUES, Screws, fk_mismatch, lock_candidates, meet, on_axis, parallel
from ._solutions import HELD_PARAMS, SolutionSetPeer

FAMILIES = ("spherical_two_intersecting", "spherical_two_parallel", "three_parallel_two_intersecting", "spherical",
            "three_parallel")
"""IK-Geo's closed-form solvers, the most specific first."""


def family_of(s: Screws) -> tuple[str, Screws] | None:
    """(IK-Geo family, the chain with the points that family needs) of a 6R chain, or None."""
    h, o = s.h, s.o
    W = meet(o[3], h[3], o[4], h[4])
    if W is not None and on_axis(o[5], h[5], W):
        S = meet(o[0], h[0], o[1], h[1])
        if S is not None:
            return "spherical_two_intersecting", s.with_points([S, S, o[2], W, W, W])
        fam = "spherical_two_parallel" if parallel(h[1], h[2]) else "spherical"
        return fam, s.with_points([o[0], o[1], o[2], W, W, W])
    if parallel(h[1], h[2]) and parallel(h[1], h[3]):
        X = meet(o[4], h[4], o[5], h[5])
        if X is not None:
            return "three_parallel_two_intersecting", s.with_points([o[0], o[1], o[2], o[3], X, X])
        return "three_parallel", s
    return None


def choose(s: Screws) -> tuple[str, Screws, bool] | None:
    """(family, chain, reversed): the most specific family of the chain or of its reverse."""
    found = {}
    for rev, chain in ((False, s), (True, s.reversed())):
        got = family_of(chain)
        if got is not None:
            found.setdefault(got[0], (got[0], got[1], rev))
    for fam in FAMILIES:
        if fam in found:
            return found[fam]
    return None


class _Plan:
    """How the robot goes to IK-Geo: the full chain, the held joint (chain position, robot index), and the
    family and direction found at a generic held value."""

    def __init__(self, s: Screws, lock: int | None, family: str, rev: bool):
        self.s, self.lock, self.family, self.rev = s, lock, family, rev
        self.joint = None if lock is None else int(s.joints[lock])


class _Model:
    """IK-Geo's robot at one held value, with the maps between the robot's q and IK-Geo's angles."""

    def __init__(self, plan: _Plan, value):
        import ik_geo

        s = plan.s if plan.lock is None else plan.s.lock(plan.lock, value)
        chain = s.reversed() if plan.rev else s
        got = family_of(chain)
        if got is None or got[0] != plan.family:
            raise ValueError(f"the arm is not {plan.family} with the held joint at {value!r}")
        chain = got[1]
        H, P = chain.hp()
        self.robot = getattr(ik_geo.Robot, plan.family)(H.tolist(), P.tolist())
        self.joints = np.array(chain.joints)  # IK-Geo angle k is robot joint joints[k]
        self.R_T = chain.R_T.copy()
        self.rev = plan.rev
        self.held = plan.joint
        self.value = value

    def frame(self, p, R) -> tuple[np.ndarray, np.ndarray]:
        """The target (p, R) as IK-Geo's (R_06 transposed, t): in the reversed chain, the inverse pose."""
        if self.rev:
            R, p = R.T, -(R.T @ p)
        return np.ascontiguousarray((R @ self.R_T.T).T), np.array(p, dtype=float)

    def to_q(self, theta, dof: int) -> np.ndarray:
        q = np.empty(dof)
        q[self.joints] = theta
        if self.held is not None:
            q[self.held] = self.value
        return q

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """IK-Geo's forward_kinematics at the robot's q, in the robot's base frame."""
        Rt, t = self.robot.forward_kinematics(np.asarray(q, dtype=float)[self.joints].tolist())
        R = np.array(Rt).T @ self.R_T
        t = np.array(t)
        if self.rev:
            R, t = R.T, -(R.T @ t)
        return t, R


@register
class IKGeoSolver(SolutionSetPeer):
    """IK-Geo's closed-form get_ik: every solution of a pose (see the module docstring)."""

    name = "ik-geo"
    description = "IK-Geo: every solution by subproblems, its closed-form families (6R, or 7R with one joint held)"
    MODULES = ("ik_geo",)
    HINT = "pip install 'ikbench[peers]'"
    LIBRARY = "IK-Geo"
    PARAMS = dict(HELD_PARAMS)

    def held(self, plan):
        return plan.joint

    def _plan(self, kin):
        name = kin.robot.name
        if kin.dof not in (6, 7):
            return None, f"IK-Geo's adapter takes 6-joint arms and 7-joint arms with one joint held; {name} has " \
                         f"{kin.dof} joints"
        if kin.dof == 6 and self.fixed_joint != "auto":
            return None, f"fixed_joint={self.fixed_joint} applies to 7-joint arms; {name} has 6 joints, none held"
        s = Screws.of(kin)
        none = ("IK-Geo has no closed-form solver for {what}: it needs a spherical wrist (axes 4, 5, 6 meeting) "
                "or axes 2, 3, 4 parallel, in one direction along the chain or the other")
        if kin.dof == 6:
            got = choose(s)
            if got is None:
                return None, none.format(what=name)
            plan = _Plan(s, None, got[0], got[2])
            why = self._check(kin, plan, None)
            return (plan, "") if not why else (None, f"IK-Geo's model of {name} {why}")
        if self.fixed_joint != "auto":
            candidates = [self.fixed_joint - 1]
        else:
            candidates = list(lock_candidates(kin.dof))
        for j in candidates:
            k = list(s.joints).index(j)
            lo, hi = kin.joint_limits[j]
            fams = [choose(s.lock(k, float(min(hi, max(lo, v))))) for v in GENERIC_VALUES]
            if any(f is None for f in fams) or len({(f[0], f[2]) for f in fams}) != 1:
                continue
            plan = _Plan(s, k, fams[0][0], fams[0][2])
            why = self._check(kin, plan, float(min(hi, max(lo, GENERIC_VALUES[0]))))
            if why:
                return None, f"IK-Geo's model of {name} with joint {j + 1} held {why}"
            return plan, ""
        held = "joint {}".format(candidates[0] + 1) if len(candidates) == 1 else "any one joint"
        return None, none.format(what=f"{name} with {held} held")

    @staticmethod
    def _check(kin, plan, value) -> str:
        m = _Model(plan, value)
        err = fk_mismatch(kin, m.fk, held=None if plan.joint is None else (plan.joint, value))
        return "" if err <= FK_TOL else f"differs from MuJoCo's FK by {err:.1e}"

    def _model(self, plan, value):
        return _Model(plan, value)

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        plan = self.require(kin)
        plan, m = self.model_at(kin, self.held_value(kin, plan, q0))
        Rt, t = m.frame(target.p, target.R)
        get_ik = m.robot.get_ik
        q_start = np.array(q0, dtype=float)
        dof = kin.dof

        def call(deadline_ns=None):
            return get_ik(Rt, t)

        def finish(sols):
            Q = np.array([m.to_q(theta, dof) for theta, _ in sols]).reshape(-1, dof)
            ls = np.array([bool(flag) for _, flag in sols], dtype=bool)
            return self.answer(kin, target, q_start, Q, ls, tol_pos, tol_rot, record)

        return call, finish
