"""A velocity QP whose joint and velocity limits are hard constraints, solved by DAQP.

Why DAQP (among daqp, proxsuite and osqp): the problem is a small dense QP (n <= 7 variables,
box constraints only) solved once per iteration. DAQP is a dual active-set solver written for
exactly that case: it is exact (an active-set method ends on the true optimum, not an
ADMM tolerance like OSQP's), takes simple bounds natively without a constraint matrix, needs no
setup or sparse-matrix conversion per call (proxsuite and OSQP both build a workspace), and is a
single small wheel with no dependencies beyond numpy. It is already a core dependency of ikbench.
"""

from __future__ import annotations

import math

import daqp
import numpy as np

from .base import Param, SingularStep, positive, positive_or_inf, register
from .loop import DifferentialSolver

_DAQP_OPTIMAL = (1, 2)  # 1 optimal, 2 optimal (soft constraints); see daqp's documented exit flags


@register
class QP(DifferentialSolver):
    """Velocity QP: the damped least-squares step with joint and velocity limits as hard constraints.

    Each iteration solves

        min_dq  1/2 |J dq - e|^2_{W_E} + 1/2 mu |dq|^2
        s.t.    max(lo - q, -v dt) <= dq <= min(hi - q, v dt),

    i.e. H = J^T W_E J + mu I, f = -J^T W_E e, with W_E = diag(1, 1, 1, r, r, r) (r =
    ``rot_weight``) and Sugihara's error-dependent damping mu = E + w_bar, E = 1/2 e^T W_E e
    (as ``lm``). lo, hi are the joint limits and v the joint velocity limits [rad/s]; ``dt`` [s]
    turns them into a per-step bound (``dt=inf`` drops it). Because the box contains dq = 0 and
    is convex, the shared loop's step-size scaling keeps q + dq inside the limits: the QP never
    leaves them, even with ``limits="ignore"``.

    With ``avoid_collisions`` the QP also keeps every pair of the robot's collision model
    (``kin.collision``: itself, and the scene's obstacles) apart, linearised at q: for each pair nearer than
    ``collision_detect`` with signed distance d, normal n and witness-point Jacobians J_1, J_2,

        n^T (J_2 - J_1) dq >= -gain (d - d_min)   (d > d_min),   n^T (J_2 - J_1) dq >= 0   (otherwise),

    with d_min = ``collision_margin`` and gain ``collision_gain``, the velocity-damper constraint of mink's
    ``CollisionAvoidanceLimit``. dq = 0 satisfies every row, so the QP stays feasible, and a pair already in
    collision is never driven deeper. The distance queries are the solver's own work, inside its solve.
    """

    name = "qp"
    description = "velocity QP (DAQP) with joint and velocity limits as hard constraints"
    PARAMS = {
        "dt": Param(0.25, positive_or_inf, "> 0 (inf to disable)",
                    "time step turning velocity limits into step bounds [s]"),
        "bias": Param(1e-5, positive, "> 0", "w_bar of the damping mu = E + w_bar"),
        "rot_weight": Param(1.0, positive, "> 0", "weight of the rotation rows in W_E [m^2/rad^2]"),
        "avoid_collisions": Param(False, lambda x: isinstance(x, bool), "True or False",
                                  "keep the pairs of kin.collision apart: linearised distance constraints"),
        "collision_margin": Param(0.005, lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)
                                  and math.isfinite(x) and x >= 0, ">= 0 [m]", "d_min: the distance to keep"),
        "collision_detect": Param(0.05, positive, "> 0 [m]", "pairs nearer than this are constrained"),
        "collision_gain": Param(0.85, lambda x: positive(x) and x <= 1, "in (0, 1]",
                                "fraction of the gap above d_min a step may close"),
    }

    def reset(self, kin, target, q0):
        self.bind_limits(kin)
        n = kin.dof
        m = len(kin.task_rows)
        w = np.ones(m)
        if m == 6:
            w[3:] = self.rot_weight
        self._w = w
        self._vdt = kin.velocity_limits * self.dt if math.isfinite(self.dt) else np.full(n, np.inf)
        self._A = np.zeros((0, n))
        self._bl = np.zeros(n)
        self._bu = np.zeros(n)
        self._diag = np.arange(n) * (n + 1)
        cm = kin.collision if self.avoid_collisions else None
        self._cm = cm if cm is not None and cm.active else None

    def step(self, J, e, q):
        we = self._w * e
        E = 0.5 * float(e @ we)
        H = J.T @ (self._w[:, None] * J)
        H.flat[self._diag] += E + self.bias
        f = -(J.T @ we)
        bl, bu = self._bl, self._bu
        self.limiter.step_bounds(q, bl, bu)  # lo - q <= dq <= hi - q
        np.maximum(bl, -self._vdt, out=bl)
        np.minimum(bu, self._vdt, out=bu)
        np.minimum(bl, bu, out=bl)  # q outside its limits (limits="ignore"): move back as far as allowed
        if self._cm is not None:
            A, d = self._cm.constraints(q, self.collision_detect, self.collision_margin)
            if len(d):
                lb = np.where(d > self.collision_margin, -self.collision_gain * (d - self.collision_margin), 0.0)
                x, _, flag, _ = daqp.solve(H, f, A, np.concatenate((bu, np.full(len(d), np.inf))),
                                           np.concatenate((bl, lb)))
                if flag not in _DAQP_OPTIMAL:
                    raise SingularStep(f"daqp found no optimum with the collision constraints (exit flag {flag})")
                x = np.array(x, dtype=float)
                np.maximum(x, bl, out=x)
                np.minimum(x, bu, out=x)
                return x
        x, _, flag, _ = daqp.solve(H, f, self._A, bu, bl)
        if flag not in _DAQP_OPTIMAL:
            raise SingularStep(f"daqp found no optimum (exit flag {flag})")
        # daqp meets the bounds to its feasibility tolerance (~1e-6): project onto them exactly
        # (in place: np.clip costs more than the two ufuncs on vectors this short)
        x = np.array(x, dtype=float)
        np.maximum(x, bl, out=x)
        np.minimum(x, bu, out=x)
        return x
