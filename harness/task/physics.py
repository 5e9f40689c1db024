"""The simulated arm: MuJoCo model and data, and how one control period advances them.

Physics knows joints, actuators and time, nothing of targets or rewards (the reach task,
:mod:`harness.task.reach`) or of episodes (the environment, :mod:`harness.task.env`).

Modes:
    kinematic: q <- clip(q + dq, limits); only ``mj_kinematics`` runs when rendering.
    dynamic: MuJoCo simulates the arm with gravity for one control period of ``mj_step``. The
        command q + dq (q the measured joint angles) is interpolated over the period, as an
        arm's joint controller interpolates its setpoints: the position actuators track the
        ramp q + dq t / T, and the controller feeds forward the bias forces (gravity and
        Coriolis) and the damping (the actuators' and the joints') at the ramp's speed dq / T (velocity feed-forward),
        so the arm follows a steady motion without lag and a solver's closed loop has no
        steady-state offset. Time is simulated time.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.errors import InputError, UnknownNameError

MODES = ("kinematic", "dynamic")
CONTROL_DT = 0.05  # [s] one control period (env step)


class ArmPhysics:
    """One robot's MuJoCo state, stepped one control period at a time.

    Args:
        robot: a ``robots.Robot``.
        mode: "kinematic" or "dynamic".
    """

    def __init__(self, robot, mode: str = "kinematic"):
        if mode not in MODES:
            raise UnknownNameError("mode", mode, MODES)
        self.robot = robot
        self.mode = mode
        self.dof = robot.dof
        self.lo, self.hi = robot.joint_limits[:, 0].copy(), robot.joint_limits[:, 1].copy()
        self._qadr = list(robot.qpos_adr)
        self._dadr = list(robot.dof_adr)
        self.model = robot.model
        self.data = mujoco.MjData(self.model)  # the simulated arm (dynamic mode) and the rendered state
        self._nsub = max(1, int(round(CONTROL_DT / self.model.opt.timestep)))
        # Actuator of each joint, for dynamic mode: every built-in arm has one position actuator per joint.
        self._act = np.full(self.dof, -1, dtype=int)
        for a in range(self.model.nu):
            if int(self.model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
                j = int(self.model.actuator_trnid[a, 0])
                if j in robot.joint_ids:
                    self._act[robot.joint_ids.index(j)] = a
        if mode == "dynamic" and np.any(self._act < 0):
            raise InputError(f"robot {robot.name!r} has joints without a position actuator; dynamic mode needs one per joint")
        # A position actuator's force is kp (ctrl - q) - kv qdot: biasprm holds (0, -kp, -kv).
        # The feed-forward cancels it and the joint's passive damping at the commanded speed.
        kv = np.where(self._act >= 0, -self.model.actuator_biasprm[np.maximum(self._act, 0), 2], 0.0)
        self._kv = kv + self.model.dof_damping[self._dadr]
        self.q = np.array(robot.home, dtype=float)
        self.sim_time = 0.0

    def reset(self, q0) -> None:
        """Put the arm at rest at ``q0`` (clipped to the limits), time 0."""
        self.q = np.clip(np.array(q0, dtype=float), self.lo, self.hi)
        self.sim_time = 0.0
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._qadr] = self.q
        if self.mode == "dynamic":
            d.ctrl[self._act] = self.q
        mujoco.mj_forward(self.model, d)

    def advance(self, dq) -> None:
        """One control period with the joint step command ``dq`` (already inside the action box)."""
        if self.mode == "kinematic":
            self.q = np.clip(self.q + dq, self.lo, self.hi)
            self.data.qpos[self._qadr] = self.q
            self.sim_time += CONTROL_DT  # the control period the step stands for, as in dynamic mode
            return
        d = self.data
        q0 = self.q
        goal = np.clip(q0 + dq, self.lo, self.hi)
        step = goal - q0
        ff = self._kv * step / (self._nsub * self.model.opt.timestep)  # cancels the damping at the ramp's speed
        for k in range(1, self._nsub + 1):
            d.ctrl[self._act] = q0 + step * (k / self._nsub)
            d.qfrc_applied[self._dadr] = d.qfrc_bias[self._dadr] + ff  # the controller's feed-forward
            mujoco.mj_step(self.model, d)
        self.sim_time += self._nsub * self.model.opt.timestep
        self.q = d.qpos[self._qadr].copy()

    def sync_kinematics(self) -> None:
        """Bring the rendered state up to date (kinematic mode moves qpos only)."""
        if self.mode == "kinematic":
            mujoco.mj_kinematics(self.model, self.data)
