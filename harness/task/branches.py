"""Ground truth from the closed forms: which branch of the solution set a configuration lies on, how far
a solver's answer is from the solution nearest its start, and the branch changes along a path.

For the arms with a closed form (the UR5e, the Panda, the iiwa: :data:`solvers.analytic.ARMS`) the
harness computes, independently of the solver under test, every analytic solution of a target inside
the joint limits. The Panda's solutions are a family over q7 and the iiwa's over the arm angle psi, so
an answer q is placed among the solutions of its own family member: those at q's own q7 (Panda) or at
q's own arm angle (iiwa); the UR5e has at most 8 solutions in all.

**Branch labels** (0..7): every arm's solutions come from three two-way choices, the label being
4 shoulder + 2 elbow + wrist, each bit the root of its subproblem (first or second; see
:mod:`solvers._analytickernel`): UR5e shoulder q1, elbow q3, wrist q5; Panda shoulder (q1, q2, q3),
elbow q4, wrist (q5, q6); iiwa shoulder (q1, q2, q3), elbow q4, wrist (q5, q6, q7). The two roots of a
choice meet only at a singularity of that choice, so a label names the same branch at every target
and a path that keeps its label has not gone through a configuration flip. :meth:`BranchOracle.label`
reads the label at the pose q itself reaches, where q is an exact solution (to ``MATCH_TOL``): no
tolerance on a solve's error enters, and a q within a solve's tolerance of a target lies on the same
branch as the target's solution it is near (unless that solution is within the solve's error of a
singularity).

**seed_gap** [rad]: ``|s_q - q0| - min_s |s - q0|`` over the target's analytic solutions s in q's
family inside the limits, each joint of s in its representative (angle + 2 pi k) nearest q0 within
the limits, where s_q is the analytic solution that q is (:meth:`BranchOracle.nearest_gap`): the
joint distance of the answer from the start minus that of the nearest solution, measured without the
solve's own error. 0 for a solver that returns the solution nearest its start, > 0 for one that lands
on a farther branch or a farther representative of a full-turn joint.
"""

from __future__ import annotations

import math

import numpy as np

from solvers import _analytickernel as _ak
from solvers.analytic import arm_of
from solvers.analytic_common import kernels

from ..rundir.schema import LIMIT_TOL

MATCH_TOL = 1e-6
"""q matches an analytic solution of its own pose when every joint agrees to MATCH_TOL [rad], modulo 2 pi."""
LABELS = 8


def count_flips(labels) -> int:
    """Branch changes along a path: the consecutive frames, among those with a label (None: no label,
    e.g. a frame that failed), whose labels differ. ``[0, 0, 4, None, 4, 5]`` has 2."""
    flips, last = 0, None
    for b in labels:
        if b is None:
            continue
        if last is not None and b != last:
            flips += 1
        last = b
    return flips


class BranchOracle:
    """The closed-form ground truth of one robot (see the module).

    Args:
        robot: a loaded robot; the oracle applies when it is an arm with a closed form whose model
            matches it (:func:`solvers.analytic.arm_of`), else ``applies`` is False and ``why`` says why.
        kin: a kinematics object of the robot to read the geometry from (default: a new one).
    """

    def __init__(self, robot, kin=None):
        self.robot = robot
        kin = robot.kinematics() if kin is None else kin
        arm, why = arm_of(kin)
        self.applies = arm is not None
        self.why = why
        self._arm = arm
        if arm is None:
            return
        self._K = kernels("auto")
        self._K.ready(("solve_arm", "raw_solutions", "fk_into", "arm_angle"))
        self.dof = arm.dof
        self._raw = np.empty((8, arm.dof + 1))
        self._out = np.empty((8, arm.dof))
        self._info = np.empty((3, 3))
        self._cfg = np.zeros(_ak.NCFG)
        self._cfg[_ak.C_ARM] = arm.kind
        self._cfg[_ak.C_CLAMP] = 1.0
        self._p = np.empty(3)
        self._R = np.empty((3, 3))

    def family(self, q) -> float:
        """The member of the solution family q lies in: q7 [rad] for the Panda, the arm angle [rad] for
        the iiwa, nan for the UR5e (no family)."""
        kind = self._arm.kind
        if kind == _ak.ARM_PANDA:
            return float(q[6])
        if kind == _ak.ARM_IIWA:
            return float(self._K.arm_angle(self._arm.G, np.asarray(q, dtype=float)))
        return math.nan

    def _admitted(self, target_p, target_R, q0, value) -> tuple[int, np.ndarray]:
        """(count, clipped q0): the solutions inside the limits into self._out, nearest q0 first."""
        q0 = np.array(q0, dtype=float)
        self._cfg[_ak.C_VALUE] = value
        m = self._K.solve_arm(self._arm.G, target_p, target_R, q0, self._cfg, self._out, self._info)
        return m, q0

    def solutions(self, target, q0, value: float | None = None) -> tuple[np.ndarray, list[int | None]]:
        """Every analytic solution of ``target`` inside the limits, (k, dof) [rad] nearest q0 first (each
        joint in its representative nearest q0 within the limits), and their branch labels.

        Args:
            target: a Pose.
            q0: the start the solutions are ordered from (and whose value a free joint takes).
            value: the family member (:meth:`family`); default q0's.
        """
        q0 = np.asarray(q0, dtype=float)
        v = self.family(q0) if value is None else float(value)
        m, q0c = self._admitted(target.p, target.R, q0, v)
        if m <= 0:
            return np.empty((0, self.dof)), []
        S = self._out[:m].copy()
        n = self._K.raw_solutions(self._arm.G, target.p, target.R, q0c, self._arm.kind, v, self._raw)
        raw = self._raw[:n]
        labels = []
        for s in S:
            d = np.abs(_wrap(raw[:, :self.dof] - s)).max(axis=1) if n else np.empty(0)
            j = int(np.argmin(d)) if n else -1
            labels.append(int(raw[j, self.dof]) if n and d[j] <= MATCH_TOL else None)
        return S, labels

    def label(self, q) -> int | None:
        """The branch label (0..7) of configuration q, read at the pose q reaches; None when q lies
        outside the joint limits (by more than LIMIT_TOL) or is no solution of its own pose to MATCH_TOL (where the closed form
        loses accuracy at a singularity)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,) or not np.all(np.isfinite(q)):
            return None
        self._K.fk_into(self._arm.G, q, self._p, self._R)
        v = self.family(q)
        n = self._K.raw_solutions(self._arm.G, self._p, self._R, q, self._arm.kind, v, self._raw)
        if n == 0 or np.any(q < self._arm.lo - LIMIT_TOL) or np.any(q > self._arm.hi + LIMIT_TOL):
            return None
        d = np.abs(_wrap(self._raw[:n, :self.dof] - q)).max(axis=1)
        j = int(np.argmin(d))
        return int(self._raw[j, self.dof]) if d[j] <= MATCH_TOL else None

    def nearest_gap(self, target, q, q0, label: int | None = None) -> float | None:
        """seed_gap [rad]: the distance from q0 of the analytic solution of ``target`` that q is (see
        the module), minus that of the nearest analytic solution of ``target`` in q's family inside the
        limits. None when the target has no solution in q's family.

        The solution that q is: the target's exact solution on q's branch (``label``, or when not given
        :meth:`label` of q; on no branch, the target's solution nearest q), in q's representative
        modulo 2 pi; where it lies beyond a limit, by less than the solve's error (q stopped on the
        limit), it is clipped onto the limit and counts as one of the target's solutions. So the solve's
        own error, within its tolerance, does not enter, and
        seed_gap >= 0.
        """
        q = np.asarray(q, dtype=float)
        b = self.label(q) if label is None else label  # before the raw buffer is filled: label() fills it
        v = self.family(q)
        n = self._K.raw_solutions(self._arm.G, target.p, target.R, q, self._arm.kind, v, self._raw)
        if n == 0:
            return None
        raw = self._raw[:n]
        mine = raw[:, self.dof] == b if b is not None else np.zeros(n, dtype=bool)
        d = np.abs(_wrap(raw[:, :self.dof] - q)).max(axis=1)
        if not mine.any():  # no solution of the target on q's branch: the one q is nearest
            mine = d == d.min()
        j = int(np.flatnonzero(mine)[np.argmin(d[mine])])
        s = np.clip(q + _wrap(raw[j, :self.dof] - q), self._arm.lo, self._arm.hi)
        m, q0c = self._admitted(target.p, target.R, q0, v)
        own = float(np.linalg.norm(s - q0c))
        return own - (min(own, float(self._info[0, 2])) if m > 0 else own)


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles moved by whole turns into [-pi, pi)."""
    return a - 2.0 * math.pi * np.floor(a / (2.0 * math.pi) + 0.5)
