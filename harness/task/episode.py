"""Episodes of the reach task driven by a solver, as solvers are used in servoing, and what they measure.

**How a solver drives the arm** (:class:`Servo`), each control period, from the measured q:

- a differential method (one with ``step``) gives its joint step from the Jacobian and the error
  twist at the measured q: dq = step(J, e, q);
- any other solver (lm-fast, the analytic solvers, the peers) solves the current target
  warm-started at the measured q, one search, and asks for dq = q* - q.

The step asked for is the *demand*. The command sent is the demand scaled uniformly (keeping its
direction) into the action box, the velocity limits times the control period, as mink and pink
are used; a period whose demand was scaled is a velocity-limit hit. The time per period is the
solver's own work only (the step with its FK and Jacobian, or the solver's call), timed like any
solve.

**In real time** (``realtime=True``, ``ikbench run --realtime``, the default of the sim suites) the
command computed from the measured q(t) reaches the arm after the solver's measured compute time,
inside the period (:meth:`harness.task.env.ReachEnv.delay_next`); a solve that takes the whole period
or longer misses its deadline: its command is dropped, the arm keeps the previous one, and the
period counts in ``deadline_misses``. Without it the command acts at the start of the period, as if
the solver took no time.

**What an episode measures** (:class:`Episode`), per control period and over the episode:
tracking error (on the timed paths: the distance from the reference the period aimed at) of the
arm as it moved, and of the command (the pose of the goal sent, as a kinematic replay of the
solver's commands would be: in dynamic mode the difference is the actuators' error), the joint
speed demanded and the one the arm moved at (the largest over joints, as a fraction of that
joint's velocity limit), velocity-limit hits, jerk (third differences of the measured q), flips
(events: a run of periods in which some joint moved faster than ``paths.FLIP_SPEED`` of its
velocity limit, or, on an arm with a closed form, in which the branch of the measured q changed;
counted once per run), deadline misses, the manipulability along the way, and the compute time per
period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from robots.spatial import so3_log

from .paths import FLIP_SPEED
from .physics import CONTROL_DT


def _default_timer(call):
    from ..run.timing import timed

    return timed(call, 10**12)


class Servo:
    """One solver driving one arm, a control period at a time.

    Args:
        solver: a ``solvers.Solver``.
        kin: the solver's kinematics object.
        tol_pos, tol_rot: the tolerances handed to a full solver's solve [m], [rad].
        max_iters: the iteration cap of a full solver's solve per period.
        timer: ``timer(call) -> (value, error text, elapsed [s])`` with ``call(deadline_ns)``
            (:func:`harness.run.timing.timed` with the run's budget).
        seed: the seed handed to a full solver's solves.
    """

    def __init__(self, solver, kin, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, timer=None, seed=None):
        self.solver, self.kin = solver, kin
        self.tol_pos, self.tol_rot, self.max_iters = tol_pos, tol_rot, max_iters
        self.timer = timer or _default_timer
        self.seed = seed
        self.differential = callable(getattr(solver, "step", None))
        self.rows = list(kin.task_rows)
        self._e6 = np.zeros(6)

    def demand(self, target, q) -> tuple[np.ndarray | None, float, int, str]:
        """(joint step asked for or None, compute time [s], iterations, error text) at the measured q.

        A differential method's step is one iteration of its own solve from the measured q: its
        per-solve setup (``reset``, with the current target) runs first, inside the timed call."""
        if self.differential:
            kin, solver, e6, rows, pos_only = self.kin, self.solver, self._e6, self.rows, self.kin.position_only

            def call(deadline_ns):
                solver.reset(kin, target, q)
                p, R, J = kin.fk_jacobian(q)
                e6[:3] = target.p - p
                e6[3:] = 0.0 if pos_only else so3_log(target.R @ R.T)
                Jx = solver.jacobian_for(J, e6)
                return solver.step(Jx[rows], e6[rows], q)

            dq, err, elapsed = self.timer(call)
            iterations = 1
        else:
            if hasattr(self.solver, "prepare"):
                call, finish = self.solver.prepare(self.kin, target, q, self.tol_pos, self.tol_rot, self.max_iters,
                                                   seed=self.seed, record=False)
            else:  # any object with solve(): the whole solve is timed
                solver, kin, tp, tr = self.solver, self.kin, self.tol_pos, self.tol_rot

                def call(deadline_ns):
                    return solver.solve(kin, target, q, tp, tr)

                def finish(raw):
                    return raw
            raw, err, elapsed = self.timer(call)
            dq, iterations = None, 0
            if not err:
                try:
                    res = finish(raw)
                    dq = np.asarray(res.q, dtype=float) - q
                    iterations = int(res.iterations)
                except Exception as e:  # noqa: BLE001 (the episode records it)
                    err = f"{type(e).__name__}: {e}"
        if not err and dq is not None:
            dq = np.asarray(dq, dtype=float).reshape(-1)
            if dq.shape != q.shape or not np.all(np.isfinite(dq)):
                err = "the solver asked for a non-finite or mis-shaped joint step"
        return (None if err else dq), elapsed, iterations, err


@dataclass
class Episode:
    """What one episode measured. Joint speeds are fractions of each joint's velocity limit."""

    steps: int = 0
    success: bool = False
    status: str = ""
    error: str = ""
    reward: float = 0.0
    pos_err: float = math.nan  # sim-reach: at the end; timed paths: the largest tracking error
    rot_err: float = math.nan
    frames_reached: int = 0
    iterations: int = 0
    time_s: float = 0.0  # compute, summed over periods
    t: list = field(default_factory=list)  # per period: time at its end [s]
    track_pos: list = field(default_factory=list)  # per period: position error after it [m]
    track_rot: list = field(default_factory=list)
    qd_demand: list = field(default_factory=list)  # per period: largest |dq_j| / (vmax_j dt) asked for
    qd: list = field(default_factory=list)  # per period: largest |dq_j| / (vmax_j dt) moved
    clipped: list = field(default_factory=list)  # per period: the command was scaled into the limits
    step_norm: list = field(default_factory=list)  # per period: |command| [rad]
    demand_norm: list = field(default_factory=list)  # per period: |demand| [rad]
    jump: list = field(default_factory=list)  # per period: largest |demand_j| [rad or m]
    manipulability: list = field(default_factory=list)  # per period: at the measured q after it
    step_time: list = field(default_factory=list)  # per period: compute [s]
    qs: list = field(default_factory=list)  # measured q: the start, then after every period
    cmd_pos: list = field(default_factory=list)  # per period: position error of the command's goal [m]
    cmd_rot: list = field(default_factory=list)
    missed: list = field(default_factory=list)  # per period: its command missed the deadline
    limit_violation: float = 0.0
    timed_path: bool = False
    dt: float = CONTROL_DT  # [s] the control period
    contacts: list = field(default_factory=list)  # per period: the collision check of the measured q after it

    @property
    def sim_time_s(self) -> float:
        return self.steps * self.dt

    @property
    def deadline_misses(self) -> int:
        return int(sum(self.missed))

    def flip_periods(self, labels=None) -> list[bool]:
        """Per period: part of a flip, some joint moved faster than ``FLIP_SPEED`` of its velocity limit
        (|dq_j| > FLIP_SPEED qd_max_j dt), or (with ``labels``, the closed-form branch of the start and of
        each period's measured q, None where there is none) the branch changed from the last labelled
        configuration."""
        out = [v > FLIP_SPEED for v in self.qd]
        if labels is not None:
            last = labels[0] if labels else None
            for k, b in enumerate(labels[1:len(out) + 1]):
                if b is None:
                    continue
                if last is not None and b != last:
                    out[k] = True
                last = b
        return out

    def flips(self, labels=None) -> int:
        """Flip events: runs of consecutive :meth:`flip_periods`, each counted once."""
        periods = self.flip_periods(labels)
        return int(sum(1 for k, f in enumerate(periods) if f and (k == 0 or not periods[k - 1])))

    def metrics(self, labels=None) -> dict:
        """The episode's columns of trials.csv (see docs/columns.md); ``labels`` as for :meth:`flip_periods`."""
        st = np.asarray(self.step_time, dtype=float)
        tp = np.asarray(self.track_pos, dtype=float)
        cp = np.asarray(self.cmd_pos, dtype=float)
        timed = self.timed_path
        out = {
            "sim_time_s": self.sim_time_s, "steps": self.steps,
            "track_err_max": float(tp.max()) if timed and tp.size else None,
            "track_err_rms": float(np.sqrt(np.mean(tp * tp))) if timed and tp.size else None,
            "qd_demand_peak": float(max(self.qd_demand)) if self.qd_demand else None,
            "qd_peak": float(max(self.qd)) if self.qd else None,
            "vel_limit_hits": int(sum(self.clipped)),
            "jerk_rms": self.jerk_rms(),
            "flips": self.flips(labels) if timed else None,
            "step_time_p50_s": float(np.median(st)) if st.size else None,
            "step_time_p99_s": float(np.percentile(st, 99)) if st.size else None,
            "deadline_misses": self.deadline_misses,
            "track_err_cmd_max": float(cp.max()) if timed and cp.size else None,
            "track_err_cmd_rms": float(np.sqrt(np.mean(cp * cp))) if timed and cp.size else None,
        }
        return out

    def jerk_rms(self) -> float | None:
        """RMS over joints and periods of the third difference of the measured q over dt^3 [rad/s^3]."""
        if len(self.qs) < 4:
            return None
        j = np.diff(np.asarray(self.qs, dtype=float), n=3, axis=0) / self.dt ** 3
        return float(np.sqrt(np.mean(j * j)))


def _violation(q, lo, hi) -> float:
    return float(max(0.0, np.max(lo - q), np.max(q - hi)))


def run_episode(env, solver, seed=None, options=None, max_step=None, *, servo=None, detail=False, realtime=False):
    """Drive one episode of ``env`` with ``solver`` (see the module docstring for how).

    Args:
        env: a ``ReachEnv`` (or a wrapper of one: Gymnasium's TimeLimit still truncates).
        solver: a ``solvers.Solver``.
        seed, options: for ``env.reset``.
        max_step: a cap on |command| per period [rad], besides the velocity limits.
        servo: a :class:`Servo` to drive with (the run's timer and budget); made from ``solver``
            with the env's tolerances when None.
        detail: return the :class:`Episode` instead of the summary dict.
        realtime: apply each command after the solver's measured compute time, and drop one that
            takes the whole period (a missed deadline: the arm keeps the previous command).

    Returns:
        dict with steps, success, pos_err [m], rot_err [rad], sim_time [s] (dynamic mode),
        reward (the episode's total) and frames (targets reached); or the Episode.
    """
    top = env
    env = getattr(env, "unwrapped", env)
    obs, info = top.reset(seed=seed, options=options)
    kin = env.kin
    servo = servo or Servo(solver, kin, env.tol_pos, env.tol_rot)
    high = env.action_space.high
    dt = getattr(env, "dt", CONTROL_DT)
    vmax_dt = np.asarray(env.robot.velocity_limits, dtype=float) * dt
    lo, hi = env._lo, env._hi
    ep = Episode(timed_path=env.task.timed, dt=dt)
    q = env.q.copy()
    goal = q.copy()  # the command in force: hold the start
    ep.qs.append(q.copy())
    ep.manipulability.append(info["manipulability"])
    ep.limit_violation = _violation(q, lo, hi)
    while True:
        q = env.q.copy()
        dq, elapsed, iters, err = servo.demand(env.target, q)
        ep.time_s += elapsed
        ep.iterations += iters
        if err:
            singular = err.startswith(("SingularStep", "LinAlgError"))
            ep.status, ep.error = ("singular" if singular else "error"), err
            break
        ep.step_time.append(elapsed)
        ep.demand_norm.append(float(np.linalg.norm(dq)))
        ep.jump.append(float(np.max(np.abs(dq))) if dq.size else 0.0)
        ep.qd_demand.append(float(np.max(np.abs(dq) / vmax_dt)) if dq.size else 0.0)
        cmd = dq
        if max_step is not None:
            n = float(np.linalg.norm(cmd))
            if n > max_step:
                cmd = cmd * (max_step / n)
        ratio = float(np.max(np.abs(cmd) / high)) if cmd.size else 0.0
        clipped = ratio > 1.0 + 1e-12
        if clipped:
            cmd = cmd / ratio
        ep.clipped.append(clipped)
        ep.step_norm.append(float(np.linalg.norm(cmd)))
        cmd = np.clip(cmd, -high, high)
        missed = realtime and elapsed >= dt
        if not missed:
            goal = np.clip(q + cmd, lo, hi)
        pe, re = env.task.errors(*kin.fk(goal))  # the command's error: where it sends the arm this period
        ep.cmd_pos.append(float(pe))
        ep.cmd_rot.append(float(re))
        ep.missed.append(missed)
        if realtime:
            env.delay_next(elapsed)
        obs, reward, terminated, truncated, info = top.step(cmd)
        qn = env.q.copy()
        ep.reward += reward
        ep.steps += 1
        ep.t.append(ep.steps * dt)
        ep.track_pos.append(float(info["pos_err"]))
        ep.track_rot.append(float(info["rot_err"]))
        ep.manipulability.append(float(info["manipulability"]))
        ep.qd.append(float(np.max(np.abs(qn - q) / vmax_dt)) if q.size else 0.0)
        ep.qs.append(qn)
        ep.limit_violation = max(ep.limit_violation, _violation(qn, lo, hi))
        if "contact" in info:
            ep.contacts.append(info["contact"])
        if info.get("unstable"):
            ep.status, ep.error = "unstable", f"the simulation became unstable: {info['unstable']}"
            break
        if terminated or truncated:
            break
    ep.success = bool(info.get("success", False)) and not ep.error
    if ep.timed_path:
        ep.pos_err = max(ep.track_pos) if ep.track_pos else math.nan
        ep.rot_err = max(ep.track_rot) if ep.track_rot else math.nan
        if not ep.status:
            ep.status = "tracked" if ep.success else "off_band"
    else:
        ep.pos_err, ep.rot_err = float(info["pos_err"]), float(info["rot_err"])
        if not ep.status:
            ep.status = "converged" if ep.success else "max_steps"
    # targets reached (a point or the trajectory suite), or frames tracked in the band (a timed path)
    ep.frames_reached = env.frame + 1 if ep.success else env.frame
    if detail:
        return ep
    return {"steps": ep.steps, "success": ep.success, "pos_err": ep.pos_err, "rot_err": ep.rot_err,
            "sim_time": env.sim_time, "reward": ep.reward, "frames": ep.frames_reached}
