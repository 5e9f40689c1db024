"""Solution-set metrics: how the solutions a multi-solution solver returns compare with the true solution
set from the closed form, as IKFast's own test reports them.

A solver that returns several solutions (``result.solutions``) says what they have in common
(:meth:`solvers.base.Solver.solution_family`): every solution of the pose (the UR5e), those at one
value of a joint (q7 of the Panda, or of the iiwa when a peer holds joint 7), or those at one arm
angle (the iiwa, the project's closed form). The truth is every closed-form solution of the target in
that family inside the joint limits, each joint in its representative nearest the start
(:class:`SolutionTruth`): the UR5e's, the Panda's at q7, the iiwa's at its arm angle and, since the
iiwa with q7 held has the Panda's structure (a spherical shoulder, axes 5 and 6 meeting), the iiwa's
at q7 by the Panda's closed form on the iiwa's own axes. The family's value is read off the answer
``result.q``, which every such solver sets to a solution (or leaves at the start, with the held joint
at its value, when there is none).

Per trial (:func:`solution_metrics`):

- ``solutions``: the number returned;
- ``wrong``: returned solutions that miss the pose (MuJoCo FK beyond the run's tolerance) or the joint
  limits (by more than the run's LIMIT_TOL, the success rule's);
- ``missing``: true solutions within the limits that no returned solution matches: every joint to
  MATCH_TOL, modulo 2 pi on the joints whose range spans a full turn (two representatives of such a
  joint are one solution). Empty where there is no truth (an arm without a closed form, a family the
  closed form does not parametrise, a sampled family).
"""

from __future__ import annotations

import math

import numpy as np

from solvers import _analytickernel as _ak
from solvers.analytic import arm_of
from solvers.analytic_common import kernels
from solvers.limits import full_turn_hinges


MATCH_TOL = 1e-6
"""A returned solution matches a true one when every joint agrees to MATCH_TOL [rad] (modulo 2 pi on
full-turn joints)."""


class SolutionTruth:
    """The closed-form solution sets of one robot (see the module).

    Args:
        robot: a loaded robot.
        kin: a kinematics object of it to read the geometry from (the harness's own).
    """

    def __init__(self, robot, kin):
        self.robot = robot
        self.kin = kin
        self.dof = robot.dof
        self._K = kernels("auto")
        self._K.ready(("solutions", "arm_angle"))
        arm, _ = arm_of(kin)
        self._arm = arm
        self._q7 = None  # (geometry with the limits, kind) of the Panda-type closed form at q7
        if arm is not None and arm.kind == _ak.ARM_PANDA:
            self._q7 = (arm.G, _ak.ARM_PANDA)
        elif arm is not None and arm.kind == _ak.ARM_IIWA:
            from solvers import analytic_panda

            G, _ = analytic_panda.geometry(kin)
            if G is not None:
                full = np.concatenate((G, arm.lo, arm.hi))
                full.setflags(write=False)
                self._q7 = (full, _ak.ARM_PANDA)
        self.turns = full_turn_hinges(kin)
        self._out = np.empty((8, self.dof))
        self._lo, self._hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]

    def truth(self, target, family, q) -> np.ndarray | None:
        """Every true solution (k, dof) inside the limits of ``target`` in the family ``family`` (a
        :meth:`~solvers.base.Solver.solution_family` value) through the answer q, nearest q first; None where
        the closed form does not give that family."""
        if family is None or self._arm is None:
            return None
        kind = family[0]
        arm = self._arm
        q = np.clip(np.asarray(q, dtype=float), self._lo, self._hi)
        cfg = np.zeros(_ak.NCFG)
        cfg[_ak.C_CLAMP] = 1.0
        if kind == "pose" and arm.kind == _ak.ARM_UR:
            G, cfg[_ak.C_ARM] = arm.G, _ak.ARM_UR
        elif kind == "joint" and family[1] == self.dof - 1 and self._q7 is not None:
            G, cfg[_ak.C_ARM] = self._q7
            cfg[_ak.C_VALUE] = q[self.dof - 1]
        elif kind == "arm_angle" and arm.kind == _ak.ARM_IIWA:
            G, cfg[_ak.C_ARM] = arm.G, _ak.ARM_IIWA
            cfg[_ak.C_VALUE] = self._K.arm_angle(arm.G, q)
        else:
            return None
        m = self._K.solutions(G, target.p, target.R, q, cfg, self._out)
        return self._out[:max(0, m)].copy()

    def gap(self, A, b) -> np.ndarray:
        """max over joints of |A - b| per row of A (k, dof), modulo 2 pi on the full-turn joints."""
        d = np.abs(np.asarray(A, dtype=float) - np.asarray(b, dtype=float))
        if self.turns is not None and len(d):
            t = d[:, self.turns]
            d[:, self.turns] = np.abs(t - 2.0 * math.pi * np.floor(t / (2.0 * math.pi) + 0.5))
        return d.max(axis=1) if len(d) else np.zeros(0)


def solution_metrics(truth: SolutionTruth, checker, target, res, family, tol_pos: float, tol_rot: float) -> dict:
    """``solutions``, ``wrong`` and ``missing`` of a result (see the module); ``missing`` None without a truth."""
    S = res.solutions if res.solutions is not None else np.zeros((0, truth.dof))
    S = np.asarray(S, dtype=float).reshape(-1, truth.dof)
    good = []
    for s in S:
        ok = not checker.invalid(s)
        if ok:
            chk = checker.check(target, s, manipulability=False)
            ok = chk.pose_ok(tol_pos, tol_rot) and chk.within_limits
        good.append(ok)
    wrong = int(len(S) - sum(good))
    T = truth.truth(target, family, res.q)
    missing = None
    if T is not None:
        G = S[np.array(good, dtype=bool)] if len(S) else S
        missing = int(sum(1 for t in T if not len(G) or truth.gap(G, t).min() > MATCH_TOL))
    return {"solutions": int(len(S)), "wrong": wrong, "missing": missing}
