"""The simulated arm: MuJoCo model and data, and how one control period advances them.

Physics knows joints, actuators and time, nothing of targets or rewards (the reach task,
:mod:`harness.task.reach`) or of episodes (the environment, :mod:`harness.task.env`).

**The command.** Each control period of length T (``control_dt``, 1 / ``--control-hz``) the
controller sends a goal, the measured q plus the joint step asked for, clipped to the limits. The
arm's joint controller turns goals into a setpoint stream, as an arm's interpolator does: a new goal
arrives ``latency`` seconds into the period (0 without the real-time loop; the solver's measured
compute time with it) and the setpoint ramps from where it is to the goal in T, at the speed
(goal - setpoint) / T. Until the goal arrives the previous ramp goes on (it ends at the previous
goal and holds there). A goal that arrives after its period (a missed deadline) never does: the arm
keeps the previous command.

Modes:
    kinematic: q follows the setpoint exactly (clipped to the limits); only ``mj_kinematics`` runs
        when rendering.
    dynamic: MuJoCo simulates the arm with gravity, with the model's own integrator, timestep and
        force limits, tracking the setpoint with
        - the model's position servos where it has one on every joint: ``position`` actuators, or
          ``general`` ones with an affine bias (force = gain ctrl + b0 + b1 L + b2 L', gain > 0,
          b1 < 0: kp = -b1 gear^2, kv = -b2 gear^2 on the joint). The controller feeds forward the
          bias forces (gravity, Coriolis) and the damping (the servo's and the joint's) at the ramp's
          speed through the servo's own setpoint, so the actuator's ``forcerange`` (and ``ctrlrange``)
          bound the whole command;
        - else ikbench's servo: the model's actuators replaced by a position servo on every joint, critically
          damped at w = 2 pi :data:`OWN_SERVO_HZ` for the joint's effective inertia m = 1 / (M^-1)_jj at
          home (kp = w^2 m, kv = 2 w m), bounded by the joints' ``actuatorfrcrange`` where the model gives
          one, with the same feed-forward, on MuJoCo's ``implicitfast`` integrator (the servo's damping
          implicit: a light wrist link without armature stays stable).
          :attr:`ArmPhysics.notes` says which, and why.
    Instability (MuJoCo's "Nan, Inf or huge value in QACC" warning, a non-finite state, or |qacc| above
    :data:`HUGE_QACC`) stops the period: :attr:`ArmPhysics.unstable` holds the one-line reason and q the
    last finite measured configuration.
Time is simulated time.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from robots.errors import InputError, UnknownNameError

MODES = ("kinematic", "dynamic")
DEFAULT_CONTROL_HZ = 20.0
CONTROL_DT = 1.0 / DEFAULT_CONTROL_HZ  # [s] the default control period (env step)
HUGE_QACC = 1e6  # [rad/s^2 or m/s^2] an acceleration no servoed arm reaches: the simulation is unstable
OWN_SERVO_HZ = 25.0  # [Hz] ikbench's own servo: critically damped at this natural frequency
MIN_INERTIA = 1e-6  # [kg m^2 or kg] the least effective inertia a joint's own servo is tuned for
BIAS_RTOL = 1e-9  # a bias gain this much of the servo gain counts as none


def control_dt(control_hz) -> float:
    """The control period [s] of a control rate [Hz] (positive and finite); InputError otherwise."""
    try:
        hz = float(control_hz)
    except (TypeError, ValueError):
        raise InputError(f"control_hz must be a positive number [Hz], got {control_hz!r}") from None
    if isinstance(control_hz, bool) or not math.isfinite(hz) or hz <= 0:
        raise InputError(f"control_hz must be a positive number [Hz], got {control_hz!r}")
    return 1.0 / hz


def model_servos(robot, model=None) -> tuple[dict | None, str]:
    """The position servo of ``model`` (default the robot's) on each of the robot's joints: ({actuator ids,
    gain, b0, b1, b2, gear}, "") when every joint has one, else (None, why not)."""
    m = robot.model if model is None else model
    found: dict[int, int] = {}
    other: dict[int, str] = {}
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        j = int(m.actuator_trnid[a, 0])
        if j not in robot.joint_ids:
            continue
        i = robot.joint_ids.index(j)
        gain, b = float(m.actuator_gainprm[a, 0]), m.actuator_biasprm[a]
        fixed = int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        affine = int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        dyn = int(m.actuator_dyntype[a]) in (int(mujoco.mjtDyn.mjDYN_NONE), int(mujoco.mjtDyn.mjDYN_FILTER),
                                             int(mujoco.mjtDyn.mjDYN_FILTEREXACT))
        if fixed and affine and dyn and gain > 0 and b[1] < -BIAS_RTOL * gain and b[2] <= 0 \
                and float(m.actuator_gear[a, 0]) != 0:
            found.setdefault(i, a)
        else:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
            kind = ("a motor" if not affine else "a velocity servo" if b[1] == 0 else "not a position servo")
            other.setdefault(i, f"actuator {name!r} is {kind}")
    missing = [i for i in range(robot.dof) if i not in found]
    if missing:
        parts = [f"{robot.joint_names[i]} ({other.get(i, 'no actuator')})" for i in missing[:3]]
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        return None, f"no position servo on joint{'s' if len(missing) > 1 else ''} {', '.join(parts)}{more}"
    acts = np.array([found[i] for i in range(robot.dof)], dtype=int)
    return {"act": acts, "gain": m.actuator_gainprm[acts, 0].copy(), "b0": m.actuator_biasprm[acts, 0].copy(),
            "b1": m.actuator_biasprm[acts, 1].copy(), "b2": m.actuator_biasprm[acts, 2].copy(),
            "gear": m.actuator_gear[acts, 0].copy()}, ""


class ArmPhysics:
    """One robot's MuJoCo state, stepped one control period at a time.

    Args:
        robot: a ``robots.Robot``.
        mode: "kinematic" or "dynamic".
        control_dt: the control period [s].

    Attributes:
        servo: "model" (its position servos) or "ikbench" (ikbench's own), dynamic mode only ("" else).
        notes: what dynamic mode uses and why (one sentence each).
        unstable: "" or why the simulation became unstable in the last period.
        goal: the goal of the command in force [rad or m].
    """

    def __init__(self, robot, mode: str = "kinematic", control_dt: float = CONTROL_DT):
        if mode not in MODES:
            raise UnknownNameError("mode", mode, MODES)
        self.robot = robot
        self.mode = mode
        self.dt = float(control_dt)
        self.dof = robot.dof
        self.lo, self.hi = robot.joint_limits[:, 0].copy(), robot.joint_limits[:, 1].copy()
        self._qadr = list(robot.qpos_adr)
        self._dadr = list(robot.dof_adr)
        self.model = robot.model
        self.data = mujoco.MjData(self.model)  # the simulated arm (dynamic mode) and the rendered state
        self.h = float(self.model.opt.timestep)
        self._damping = self.model.dof_damping[self._dadr].copy()
        self.servo, self.notes = "", []
        self._srv = None
        if mode == "dynamic":
            self._srv, why = model_servos(robot)
            if self._srv is not None:
                self.servo = "model"
                g = self._srv["gear"]
                kp, kv = -self._srv["b1"] * g * g, -self._srv["b2"] * g * g
                self.notes.append(f"dynamic mode: the model's position servos (kp {_span(kp)}, kv {_span(kv)}), its "
                                  f"{_integrator(self.model)} integrator at {self.h * 1e3:g} ms"
                                  + (", its force limits" if np.any(self.model.actuator_forcelimited[self._srv['act']])
                                     else ""))
            else:
                self.servo = "ikbench"
                self.model = _own_servo_model(robot)
                self.data = mujoco.MjData(self.model)
                self._srv, _ = model_servos(robot, self.model)
                self.notes.append(f"dynamic mode: {why}; ikbench's own servo drives every joint (critically "
                                  f"damped at {OWN_SERVO_HZ:g} Hz, on the implicitfast integrator) in place of the "
                                  f"model's actuators")
        self.q = np.array(robot.home, dtype=float)
        self.sim_time = 0.0
        self.unstable = ""
        self.goal = self.q.copy()
        self._ramp = (self.q.copy(), self.q.copy(), 0.0)  # (from, to, time left of it [s])

    def reset(self, q0) -> None:
        """Put the arm at rest at ``q0`` (clipped to the limits), time 0, the setpoint at q0."""
        self.q = np.clip(np.array(q0, dtype=float), self.lo, self.hi)
        self.sim_time = 0.0
        self.unstable = ""
        self.goal = self.q.copy()
        self._ramp = (self.q.copy(), self.q.copy(), 0.0)
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._qadr] = self.q
        mujoco.mj_forward(self.model, d)
        if self.mode == "dynamic":
            self._servo_ctrl(self.q, np.zeros(self.dof))

    def setpoint(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(setpoint, its speed) ``t`` seconds into the current period's remaining ramp."""
        a, b, left = self._ramp
        if left <= 0.0:
            return b, np.zeros(self.dof)
        u = min(1.0, (self.dt - left + t) / self.dt)
        return a + (b - a) * u, ((b - a) / self.dt if u < 1.0 else np.zeros(self.dof))

    def advance(self, dq, latency: float = 0.0) -> None:
        """One control period; the command q + ``dq`` (``dq`` already inside the action box) arrives
        ``latency`` [s] into it, and not at all when ``dq`` is None or ``latency`` >= the period (the arm
        keeps the previous command)."""
        q0 = self.q
        arrives = dq is not None and latency < self.dt
        goal = np.clip(q0 + np.asarray(dq, dtype=float), self.lo, self.hi) if arrives else None
        t_new = max(0.0, float(latency)) if arrives else self.dt
        segments = [(0.0, t_new), (t_new, self.dt)] if t_new > 0.0 else [(0.0, self.dt)]
        self.unstable = ""
        for k, (t0, t1) in enumerate(segments):
            if arrives and t0 == t_new:  # the goal arrives: a new ramp from the setpoint there
                start, _v = self.setpoint(t0)
                self._ramp = (start.copy(), goal, self.dt + t0)
                self.goal = goal
            if t1 > t0 and not self._run(t0, t1):
                break
        a, b, left = self._ramp
        self._ramp = (a, b, left - self.dt)
        self.sim_time += self.dt
        if self.mode == "kinematic":
            self.q = np.clip(self.setpoint(0.0)[0], self.lo, self.hi)
            self.data.qpos[self._qadr] = self.q

    def _run(self, t0: float, t1: float) -> bool:
        """Simulate from t0 to t1 into the period; False when it became unstable."""
        if self.mode == "kinematic":
            return True
        m, d = self.model, self.data
        n = max(1, math.ceil((t1 - t0) / self.h - 1e-9))
        h = (t1 - t0) / n
        saved = m.opt.timestep
        m.opt.timestep = h
        bad = int(mujoco.mjtWarning.mjWARN_BADQACC)
        try:
            for k in range(1, n + 1):
                s, v = self.setpoint(t0 + k * h)
                self._servo_ctrl(s, v)
                before = d.warning[bad].number
                q_prev = d.qpos[self._qadr].copy()
                mujoco.mj_step(m, d)
                why = self._instability(before)
                if why:
                    self.unstable = f"{why} at t = {self.sim_time + t0 + k * h:.3f} s"
                    self.q = q_prev if np.all(np.isfinite(q_prev)) else self.q
                    return False
        finally:
            m.opt.timestep = saved
        self.q = d.qpos[self._qadr].copy()
        return True

    def _instability(self, warnings_before: int) -> str:
        d = self.data
        if d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number > warnings_before:
            return "MuJoCo: Nan, Inf or huge value in QACC; the simulation is unstable"
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.qacc))):
            return "a non-finite joint position, velocity or acceleration"
        worst = float(np.max(np.abs(d.qacc))) if d.qacc.size else 0.0
        if worst > HUGE_QACC:
            j = int(np.argmax(np.abs(d.qacc)))
            return f"joint acceleration {worst:.3g} (DOF {j}) above {HUGE_QACC:g}"
        return ""

    def _servo_ctrl(self, s, v) -> None:
        """The model's servos' ctrl that gives kp (s - q) + kv (v - q') + the feed-forward (see the module)."""
        srv, d = self._srv, self.data
        g = srv["gear"]
        ff = d.qfrc_bias[self._dadr] + self._damping * v
        d.ctrl[srv["act"]] = (-srv["b1"] * g * s - srv["b2"] * g * v + ff / g - srv["b0"]) / srv["gain"]

    def sync_kinematics(self) -> None:
        """Bring the rendered state up to date (kinematic mode moves qpos only)."""
        if self.mode == "kinematic":
            mujoco.mj_kinematics(self.model, self.data)


def _own_servo_model(robot) -> mujoco.MjModel:
    """The robot's model with its actuators (and their sensors) replaced by ikbench's position servo on every
    joint, on the implicitfast integrator."""
    m0 = robot.model
    d0 = mujoco.MjData(m0)
    d0.qpos[list(robot.qpos_adr)] = robot.home
    mujoco.mj_forward(m0, d0)
    M = np.zeros((m0.nv, m0.nv))
    mujoco.mj_fullM(m0, d0, M)
    dadr = list(robot.dof_adr)
    inertia = np.maximum(1.0 / np.diag(np.linalg.inv(M))[dadr], MIN_INERTIA)
    w = 2.0 * math.pi * OWN_SERVO_HZ
    kp, kv = w * w * inertia, 2.0 * w * inertia
    spec = robot.spec()
    for s in list(spec.sensors):
        if int(s.objtype) == int(mujoco.mjtObj.mjOBJ_ACTUATOR):
            spec.delete(s)
    for a in list(spec.actuators):
        spec.delete(a)
    for i, j in enumerate(robot.joint_ids):
        name = robot.joint_names[i]
        extra = {}
        if m0.jnt_actfrclimited[j]:
            extra = {"forcelimited": True, "forcerange": [float(x) for x in m0.jnt_actfrcrange[j]]}
        spec.add_actuator(name=f"ikbench_servo_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[kp[i]] + [0.0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0.0, -kp[i], -kv[i]] + [0.0] * 7, **extra)
    for k in spec.keys:
        k.ctrl = np.zeros(robot.dof)
        k.act = np.zeros(0)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return spec.compile()


def _span(x) -> str:
    lo, hi = float(np.min(x)), float(np.max(x))
    return f"{lo:.4g}" if lo == hi else f"{lo:.4g}-{hi:.4g}"


def _integrator(m) -> str:
    return {int(mujoco.mjtIntegrator.mjINT_EULER): "Euler", int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
            int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
            int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}.get(int(m.opt.integrator), "its")
