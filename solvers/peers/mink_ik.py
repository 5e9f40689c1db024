"""mink's differential IK on the MJCF itself: FrameTask + ConfigurationLimit, a QP per step (daqp).

Settings and why:

- ``mink.Configuration`` on the robot's own MjModel (the MJCF, no URDF), with a MjData of
  its own; built once per robot object and cached. The task is ``FrameTask`` on the
  end-effector site (position and orientation cost 1; orientation cost 0 for position-only
  robots), ``gain`` 1 (dead-beat), no ``lm_damping``; the limit ``ConfigurationLimit`` with
  mink's default gain 0.95, so the QP keeps every step inside the joint limits.
- Each iteration: ``solve_ik(dt=1)`` (the QP's velocity is the whole step) with the QP
  solver daqp, then ``integrate_inplace``; until the pose is within the benchmark's
  tolerances (read from the configuration's own MjData, the same MuJoCo FK the harness
  uses) or ``max_iters`` steps.
- ``damping`` [unitless, added to the QP Hessian J^T J as damping * I]: mink's default
  1e-12 leaves the Hessian of a 7-joint arm under a 6-row task singular, and daqp then
  reports no solution (9 of 60 random reachable panda solves here). A sweep over powers of
  ten on 200 random reachable solves each of panda and ur5e (random start, seed 0,
  tolerance 1e-4 m / 1e-3 rad, 200 iterations) converged on: 1e-12 QP failures; 1e-10
  83 / 46; 1e-8 81 / 47; 1e-6 85 / 57; 1e-4 88 / 58; 1e-3 91 / 91; 1e-2 95 / 99; 1e-1
  71 / 72 (panda / ur5e). 1e-2, the best of the sweep, is the default: a benchmark should
  show a peer at its best setting. (The undamped Gauss-Newton step of a dead-beat task
  with dt=1 jumps into joint limits, where the limited QP then stalls; damping shortens
  the jump. It is the same regularisation as DLS with lambda = 0.1.) A failed QP ends the
  solve with status "error".
- ``avoid_collisions``: mink's own ``CollisionAvoidanceLimit`` joins the limits, on the pairs of the
  robot's collision model (``kin.collision``: its self pairs and the scene's obstacles), with mink's gain
  0.85, ``collision_margin`` its minimum distance and ``collision_detect`` its detection distance; the
  configuration is then built on the collision model's MjModel (the robot's joints and site, plus the
  geoms), once per collision model. Its distance queries run inside the timed loop, as mink's user runs
  them.
- What is timed (:meth:`MinkIK.prepare`): setting the start, ``set_target`` and the QP loop
  (:func:`solvers.peers._common.integrate_qp`, the user's code around mink). The FrameTask and
  the limit are built once per robot, the target's ``SE3`` before the call, the answer's MuJoCo FK
  errors after it.
"""

from __future__ import annotations

import weakref

import mujoco
import numpy as np


from ..base import Param, positive, register
from ._common import PeerSolver, integrate_qp, result, unbounded_reason


class _Model:
    def __init__(self, robot, collision=None, margin=0.005, detect=0.05):
        import mink

        self.mink = mink
        model = robot.model if collision is None else collision.model
        self.configuration = mink.Configuration(model)
        self.limit = mink.ConfigurationLimit(model)
        self.limits = [self.limit]
        if collision is not None:
            pairs = [([int(a)], [int(b)]) for a, b in list(collision.self_pairs) + list(collision.env_pairs)]
            self.limits.append(mink.CollisionAvoidanceLimit(model, pairs, minimum_distance_from_collisions=margin,
                                                            collision_detection_distance=detect))
        self.qsel = np.asarray(robot.qpos_adr)
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, robot.ee_site)
        self.ee = robot.ee_site
        self.task = mink.FrameTask(self.ee, "site", position_cost=1.0,
                                   orientation_cost=0.0 if robot.position_only else 1.0, gain=1.0, lm_damping=0.0)
        self.failures = (mink.NoSolutionFound, mink.NotWithinConfigurationLimits)


@register
class MinkIK(PeerSolver):
    """mink.solve_ik with FrameTask and ConfigurationLimit, daqp (see the module docstring)."""

    name = "mink"
    description = "mink: differential IK as a QP per step (daqp) on the MJCF, limits as constraints"
    MODULES = ("mink", "daqp")
    PARAMS = {
        "damping": Param(1e-2, positive, "> 0", "Levenberg-Marquardt damping of the QP's Hessian"),
        "avoid_collisions": Param(False, lambda x: isinstance(x, bool), "True or False",
                                  "add mink's CollisionAvoidanceLimit on the pairs of kin.collision"),
        "collision_margin": Param(0.005, positive, "> 0 [m]", "mink's minimum_distance_from_collisions"),
        "collision_detect": Param(0.05, positive, "> 0 [m]", "mink's collision_detection_distance"),
    }

    def _build(self, robot):
        return _Model(robot)

    NEEDS_URDF = False

    def supports(self, kin):
        if kin.model.nq != kin.dof:
            return False, "mink integrates every qpos of the model; this model has joints beyond the robot's"
        why = unbounded_reason(kin, "mink")
        if why:
            return False, why
        return True, ""

    def _collision_model_for(self, kin):
        """The mink model on the collision model of ``kin`` (with its scene), built once per collision model."""
        cm = kin.collision
        cache = self.__dict__.setdefault("_by_collision", weakref.WeakKeyDictionary())
        m = cache.get(cm)
        if m is None:
            self.model_for(kin)  # imports mink (or says how to install it)
            m = cache[cm] = _Model(kin.robot, cm, self.collision_margin, self.collision_detect)
        return m

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        use = self.avoid_collisions and kin.collision.active
        m = self._collision_model_for(kin) if use else self.model_for(kin)
        mink = m.mink
        conf = m.configuration
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        q = np.clip(np.asarray(q0, dtype=float), lo, hi)
        qpos, qsel = conf.data.qpos, m.qsel
        position_only = kin.position_only
        task = m.task
        T = np.eye(4)
        T[:3, :3] = target.R
        T[:3, 3] = target.p
        goal = mink.SE3.from_matrix(T)
        tasks, limits = [task], m.limits
        xpos, xmat = conf.data.site_xpos[m.site], conf.data.site_xmat[m.site]
        solve_ik, damping, failures = mink.solve_ik, self.damping, m.failures

        def call(deadline_ns=None):
            """The user's loop around mink: start at q0, then a QP step and its integration until the site is
            within tolerance."""
            qpos[qsel] = q
            conf.update()
            task.set_target(goal)
            it, stopped, message, hist = integrate_qp(
                lambda: (xpos, xmat.reshape(3, 3)),
                lambda: solve_ik(conf, tasks, 1.0, "daqp", damping=damping, limits=limits),
                lambda v: conf.integrate_inplace(v, 1.0),
                failures, "mink", target, position_only, tol_pos, tol_rot, max_iters, record, deadline_ns)
            return qpos[qsel].copy(), it, stopped, message, hist

        def finish(raw):
            q_out, it, stopped, message, hist = raw
            return result(kin, target, q_out, tol_pos, tol_rot, it, stopped=stopped, history=hist, message=message)

        return call, finish
