"""frankik: the Franka Panda's closed form at a given q7 (He and Liu's solver, in C++), ``ik_full``.

Settings and why:

- Panda only. frankik's ``fk`` gives the pose of the Franka Hand's tool point (the flange turned by
  -pi/4 about z and 0.1034 m along it), but its ``ik`` and ``ik_full`` take the flange's pose. The
  Panda's ``ee`` site here is the flange, so the target goes to ``ik_full`` as it is. Found by FK, and
  checked per robot before it is accepted (:meth:`FrankIK.supports`): ``ik_full`` of MuJoCo's pose at
  seeded random configurations must give back a solution whose MuJoCo FK is that pose to 1e-9; a model
  whose ``ee`` is elsewhere (another tool, another arm) is not supported, with the reason.
- ``ik_full(O_T_EE, q_actual, q7, is_fr3=False)``: up to 4 solutions at q7 (default: the start's q7,
  as the closed form's; ``q7`` sets it), NaN rows for none; ``q_actual`` is the start. frankik
  returns one elbow root of the two (so up to 4 of the 8), and for |q2| below about 4.5e-3 gives
  q2 = 0, missing the pose by up to 2.3 mm: the solution-set columns (``wrong``, ``missing``) show both.
- What is timed (:meth:`FrankIK.prepare`): the ``ik_full`` call on the 4x4 target. The rows are
  mapped to the limits, sorted and checked after the clock (:mod:`solvers.peers._solutions`).
"""

from __future__ import annotations

import math

import numpy as np

from ..base import Param, register
from ._solutions import SolutionSetPeer, _angle_or_none

CHECK_TOL = 1e-9  # [m], [rad]: ik_full must reproduce MuJoCo's pose to this, as its flange pose
CHECKS = 8  # seeded configurations of that check


class _Plan:
    joint = 6  # q7


@register
class FrankIK(SolutionSetPeer):
    """frankik.ik_full on the Panda: up to 4 solutions at q7 (see the module docstring)."""

    name = "frankik"
    description = "frankik: the Panda's closed form at q7 (ik_full, up to 4 solutions), Panda only"
    MODULES = ("frankik",)
    HINT = "pip install 'ikbench[peers]'"
    LIBRARY = "frankik"
    PARAMS = {
        "q7": Param(None, _angle_or_none, "None (the start's q7) or a finite angle [rad]", "the value of joint 7"),
    }

    def held(self, plan):
        return plan.joint

    def held_value(self, kin, plan, q0):
        if self.q7 is not None:
            return float(self.q7)
        lo, hi = kin.joint_limits[6]
        return float(min(hi, max(lo, float(q0[6]))))

    def _plan(self, kin):
        import frankik

        name = kin.robot.name
        if kin.dof != 7 or len(kin.task_rows) != 6:
            return None, f"frankik solves the Franka Panda only; {name} has {kin.dof} joints"
        from ..loop import pose_errors
        from robots import Pose

        rng = np.random.default_rng(0)
        worst = 0.0
        for q in kin.robot.random_q(rng, CHECKS):
            p, R = kin.fk(q)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, p
            rows = np.asarray(frankik.ik_full(T, q, float(q[6]), False), dtype=float)
            errs = [max(pose_errors(kin, Pose(p, R), r)) for r in rows if np.all(np.isfinite(r))]
            worst = max(worst, min(errs) if errs else math.inf)
        if worst > CHECK_TOL:
            what = "gives no solution" if math.isinf(worst) else f"misses it by {worst:.1e}"
            return None, (f"frankik solves the Franka Panda's flange pose; ik_full of {name}'s ee pose at its own "
                          f"configurations {what} (not a Panda with its ee at the flange)")
        return _Plan(), ""

    def _model(self, plan, value):
        return None

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        plan = self.require(kin)
        import frankik

        q7 = self.held_value(kin, plan, q0)
        T = np.eye(4)
        T[:3, :3] = target.R
        T[:3, 3] = target.p
        q_start = np.array(q0, dtype=float)
        ik_full = frankik.ik_full

        def call(deadline_ns=None):
            return ik_full(T, q_start, q7, False)

        def finish(rows):
            Q = np.asarray(rows, dtype=float).reshape(-1, 7)
            Q = Q[np.all(np.isfinite(Q), axis=1)]
            return self.answer(kin, target, q_start, Q, np.zeros(len(Q), dtype=bool), tol_pos, tol_rot, record)

        return call, finish
