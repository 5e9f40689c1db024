"""The reach task: targets drawn from a suite, the pose error, the reward, termination, the observation.

The task knows targets and errors, nothing of how the arm moves (:mod:`harness.task.physics`).
Targets that move along a path are part of the task, not of the physics:

- the trajectory suite: the current frame advances each time its target is reached; the task
  is done at the last one;
- the timed paths (sim-path, sim-singular): the trial's frames are the path at
  ``paths.PATH_DT`` (20 Hz) spacing; the reference at time t is the path there (position linear,
  orientation slerp between the two frames around t), so any control rate follows the same path.
  Period k (1-based) aims at the reference at k * control_dt. The observation after period k shows
  the reference of period k + 1 (where to be at the end of the next period), and ``info`` the
  tracking error of the period just ended (its distance from period k's reference). The task is done
  after the period that ends at the path's end; it succeeded when every period's error stayed inside
  the tracking band (``track_pos``, ``track_rot``). At 20 Hz the references are the frames.

Observation: a flat ``Box`` (float64) laid out as

    [ q (dof) | ee position (3) | ee quaternion wxyz (4) | target position (3) |
      target quaternion wxyz (4) | pos_err (1) | rot_err (1) ]

Reward: -(pos_err + rot_weight * rot_err).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from robots.errors import InputError
from robots.spatial import Pose, matrix_to_quat, pose_error, quat_to_matrix, slerp

from ..values import positive_float
from . import suites


class ReachTask:
    """Reach a suite's target pose (or each frame of its path) within tolerance.

    Args:
        robot: a ``robots.Robot``.
        suite: the suite targets and start configurations are drawn from.
        tol_pos: position tolerance [m].
        tol_rot: rotation tolerance [rad] (ignored for position-only robots).
        start: "random" or "home" start configurations.
        rot_weight: w in the reward -(pos_err + w rot_err) [m/rad].
        control_dt: the control period [s] (the timed paths' references are spaced by it).
    """

    def __init__(self, robot, suite="reachable", tol_pos=1e-4, tol_rot=1e-3, start="random", rot_weight=0.1,
                 track_pos=None, track_rot=None, control_dt=None):
        from .paths import PATH_DT, TRACK_BAND

        self.dt = PATH_DT if control_dt is None else positive_float("control_dt", control_dt)
        self._ratio = self.dt / PATH_DT
        self.periods = 0  # a timed path's control periods
        self._ref = None  # (period, its reference pose)

        self.robot = robot
        self.suite = suites.check_suite(suite)
        self.timed = suites.is_timed_path(self.suite)
        self.track_pos = positive_float("track_pos", TRACK_BAND[0] if track_pos is None else track_pos)
        self.track_rot = positive_float("track_rot", TRACK_BAND[1] if track_rot is None else track_rot)
        self.tracked = True
        self.start = suites.check_start(start)
        self.tol_pos = positive_float("tol_pos", tol_pos)
        self.tol_rot = positive_float("tol_rot", tol_rot)
        self.rot_weight = float(rot_weight)
        self.kin = robot.kinematics()
        self.position_only = robot.position_only
        self.lo, self.hi = robot.joint_limits[:, 0].copy(), robot.joint_limits[:, 1].copy()
        self.targets: tuple[Pose, ...] = ()
        self.frame = 0
        self.trial = None
        self.collision = None  # a collision model to draw free targets and starts with (the env sets it)

    def observation_space(self) -> gym.spaces.Box:
        """Finite bounds: q within the limits widened by pi (the dynamic arm may press past a limit),
        positions within 3 reaches of the shoulder (unreachable targets lie within 1.5), quaternions
        in [-1, 1], errors in [0, 6 reaches] and [0, pi]."""
        consts = suites.constants(self.robot)
        c, pad = consts["center"], 3.0 * consts["reach"]
        low = np.concatenate([self.lo - np.pi, c - pad, -np.ones(4), c - pad, -np.ones(4), (0.0, 0.0)])
        high = np.concatenate([self.hi + np.pi, c + pad, np.ones(4), c + pad, np.ones(4), (2 * pad, np.pi)])
        return gym.spaces.Box(low, high, dtype=np.float64)

    @property
    def target(self) -> Pose:
        """The current target: the trajectory's current frame, or the reference of the period a timed
        path is in (``frame``, 1-based)."""
        if not self.timed or len(self.targets) < 2:
            return self.targets[self.frame]
        if self._ref is None or self._ref[0] != self.frame:
            self._ref = (self.frame, self.reference(self.frame))
        return self._ref[1]

    def reference(self, period: int) -> Pose:
        """A timed path's pose at the end of control period ``period`` (0: the start)."""
        x = min(period * self._ratio, len(self.targets) - 1.0)
        i = int(math.floor(x + 1e-9))
        u = x - i
        if u <= 1e-9 or i >= len(self.targets) - 1:
            return self.targets[min(i, len(self.targets) - 1)]
        a, b = self.targets[i], self.targets[i + 1]
        q = slerp(matrix_to_quat(a.R), matrix_to_quat(b.R), float(u))
        return Pose(a.p + u * (b.p - a.p), quat_to_matrix(q))

    @property
    def last_frame(self) -> bool:
        if self.timed and len(self.targets) > 1:
            return self.frame >= self.periods
        return self.frame == len(self.targets) - 1

    def draw(self, tseed: int, options=None) -> np.ndarray:
        """Draw the trial of seed ``tseed`` (``options`` may give ``trial``, a ``suites.Trial`` of this
        suite to run as it is, or ``target`` and ``q0``); its start q."""
        given = (options or {}).get("trial")
        if given is not None:
            if given.suite != self.suite:
                raise InputError(f"the trial is of suite {given.suite!r}, the task's is {self.suite!r}")
            self.trial = given
        else:
            self.trial = suites.trial(self.suite, self.robot, (options or {}).get("index", 0), tseed, self.start,
                                      self.collision)
        self.targets = self.trial.targets
        q0 = self.trial.q0
        if options:
            if "target" in options:
                self.targets = (options["target"],)
            if "q0" in options:
                q0 = np.asarray(options["q0"], dtype=float)
                if q0.shape != (self.robot.dof,) or not np.all(np.isfinite(q0)):
                    raise InputError(f"q0 must be {self.robot.dof} finite numbers, got {q0.tolist()}")
        self.frame = 1 if self.timed and len(self.targets) > 1 else 0
        self.periods = max(1, int(math.ceil((len(self.targets) - 1) / self._ratio - 1e-9)))
        self._ref = None
        self.tracked = True
        return q0

    def errors(self, p, R) -> tuple[float, float]:
        """(pos_err [m], rot_err [rad]) of the end-effector pose (p, R) to the current target."""
        t = self.target
        pos_err, rot_err = pose_error(t.p, t.R, p, R)
        return pos_err, 0.0 if self.position_only else rot_err

    def reached(self, pos_err, rot_err) -> bool:
        return pos_err <= self.tol_pos and (self.position_only or rot_err <= self.tol_rot)

    def observe(self, q, sim_time: float = 0.0):
        """(observation, info) at joint configuration ``q``."""
        p, R, J = self.kin.fk_jacobian(q)
        pos_err, rot_err = self.errors(p, R)
        t = self.target
        obs = np.concatenate([q, p, matrix_to_quat(R), t.p, matrix_to_quat(t.R), (pos_err, rot_err)])
        Jt = J[list(self.kin.task_rows)]
        sv = np.linalg.svd(Jt, compute_uv=False)
        info = {
            "pos_err": pos_err,
            "rot_err": rot_err,
            "manipulability": float(np.sqrt(max(0.0, np.linalg.det(Jt @ Jt.T)))),
            "sigma_min": float(sv[-1]) if sv.size else 0.0,
            "limit_margin": float(np.min(np.minimum(q - self.lo, self.hi - q))),
            "frame": self.frame,
            "sim_time": sim_time,
            "success": not self.timed and self.reached(pos_err, rot_err) and self.last_frame,
        }
        return obs, info

    def after_step(self, q, sim_time: float):
        """(observation, reward, terminated, info) after a control period: a reached frame advances
        the path; the last reached frame terminates the episode. On a timed path the frame
        advances every period, and the period after the last frame terminates it."""
        if self.timed:
            return self._after_timed_step(q, sim_time)
        obs, info = self.observe(q, sim_time)
        terminated = False
        if self.reached(info["pos_err"], info["rot_err"]):
            if self.last_frame:
                terminated = True
                info["success"] = True
            else:
                self.frame += 1
                obs, info = self.observe(q, sim_time)
        reward = -(info["pos_err"] + self.rot_weight * info["rot_err"])
        return obs, float(reward), terminated, info

    def _after_timed_step(self, q, sim_time: float):
        obs, info = self.observe(q, sim_time)  # errors to the frame this period aimed at
        inside = info["pos_err"] <= self.track_pos and (self.position_only or info["rot_err"] <= self.track_rot)
        self.tracked = self.tracked and inside
        reward = -(info["pos_err"] + self.rot_weight * info["rot_err"])
        terminated = self.last_frame
        track = info["pos_err"], info["rot_err"], info["manipulability"], info["sigma_min"]
        if not terminated:
            self.frame += 1
            obs, info = self.observe(q, sim_time)
        info["pos_err"], info["rot_err"], info["manipulability"], info["sigma_min"] = track
        info["track_frame"] = self.frame - (0 if terminated else 1)
        info["success"] = terminated and self.tracked
        return obs, float(reward), terminated, info
