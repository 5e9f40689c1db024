"""The reach task as a Gymnasium environment: ``ikbench/Reach-v0``.

The environment joins the simulated arm (:class:`harness.task.physics.ArmPhysics`: how a control
period moves it, in ``kinematic`` or ``dynamic`` mode) and the reach task
(:class:`harness.task.reach.ReachTask`: targets, errors, reward, termination, observation),
as dm_control keeps Physics, Task and Environment apart.

Action: a joint step dq (dof,) [rad] per control period (``control_hz``, default 20 Hz), a ``Box``
bounded by the robot's velocity limits times the control period. Actions outside the box are
clipped; one that is not dof real finite numbers (NaN, an infinity, a complex number) is refused
with InputError. :meth:`ReachEnv.delay_next` makes the next action arrive later in its period (a
controller's compute time), or miss it (the arm keeps the previous command). docs/env.md describes
the action, the observation, the reward and termination.

An unstable simulation (dynamic mode: MuJoCo's QACC warning, a non-finite state, a huge acceleration)
terminates the episode, with the reason in ``info["unstable"]``.

The episode terminates when pos_err <= tol_pos and rot_err <= tol_rot (rotation ignored for
position-only robots) at the last target. ``gymnasium.make("ikbench/Reach-v0")`` truncates it
at ``max_episode_steps`` (400 by default) through Gymnasium's TimeLimit, as Gymnasium's own
MuJoCo environments do, so ``spec.max_episode_steps`` tells wrappers the horizon; ``max_steps``
(400 by default, None for none) truncates it in the environment itself, for use without ``make``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robots.errors import InputError, UnknownNameError  # noqa: E402
from robots.spatial import Pose  # noqa: E402

from . import suites  # noqa: E402
from ..values import positive_int  # noqa: E402
from .gl import headless_gl  # noqa: E402
from .physics import CONTROL_DT, DEFAULT_CONTROL_HZ, MODES, ArmPhysics, control_dt  # noqa: E402
from .reach import ReachTask  # noqa: E402

MAX_EPISODE_STEPS = 400  # registered with the env: Gymnasium's TimeLimit truncates there

__all__ = ["CONTROL_DT", "MAX_EPISODE_STEPS", "MODES", "ReachEnv"]


RESET_OPTIONS = ("trial", "index", "target", "q0")


def _short(a) -> str:
    text = np.array2string(np.asarray(a).reshape(-1)[:8], threshold=8)
    return text if np.asarray(a).size <= 8 else text + " ..."


def check_reset_options(options) -> None:
    """InputError unless ``options`` of ``reset`` is None or a dict of RESET_OPTIONS of the right types."""
    if options is None:
        return
    if not isinstance(options, dict):
        raise InputError(f"reset options must be a dict (keys: {', '.join(RESET_OPTIONS)}), got {options!r}")
    for key, v in options.items():
        if key not in RESET_OPTIONS:
            raise UnknownNameError("reset option", key, RESET_OPTIONS)
        if key == "trial" and not isinstance(v, suites.Trial):
            raise InputError(f"reset option trial must be a harness.task.suites.Trial, got {v!r}")
        if key == "index" and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0):
            raise InputError(f"reset option index must be an integer >= 0, got {v!r}")
        if key == "target" and not isinstance(v, Pose):
            raise InputError(f"reset option target must be a robots.Pose, got {v!r}")
        if key == "q0":
            try:
                np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"reset option q0 must be numbers (one per joint), got {v!r}") from None


class ReachEnv(gym.Env):
    """Reach a target pose with a MuJoCo-simulated arm by joint steps.

    Args:
        robot: a built-in robot name, a model file's path with an optional ``:ee`` site or link
            (``"arm.urdf:tool0"``), or a ``robots.Robot``.
        suite: the suite the targets and start configurations are drawn from.
        mode: "kinematic" or "dynamic".
        tol_pos: position tolerance [m].
        tol_rot: rotation tolerance [rad].
        max_steps: steps before the environment truncates the episode itself (None: never; then
            only Gymnasium's TimeLimit, which ``gymnasium.make`` adds, truncates).
        start: "random" or "home" start configurations.
        rot_weight: w in the reward -(pos_err + w rot_err) [m/rad].
        render_mode: None or "rgb_array".
        width, height: image size [px] for rendering.
        ee_site: the end-effector site (or URDF link) of a robot given by path, instead of ``:ee``.
        track_pos, track_rot: the tracking band of the timed paths (sim-path, sim-singular) [m], [rad]
            (default ``harness.task.paths.TRACK_BAND``).
        control_hz: the control rate [Hz]: one step is one period of 1 / control_hz.
        scene: obstacles around the arm: "table" or "shelf" (:mod:`harness.task.scenes`), for any suite;
            a scene suite (scene-table, scene-shelf) brings its own.
        collisions: check the arm against itself and the scene (``self.collision``, the robot's collision
            model): the targets and starts are drawn free of collisions, and ``info`` of every step has
            ``in_collision``, ``min_distance`` [m] and ``penetration`` [m]. The physics computes no contact
            forces: an arm driven into the table passes through it, and the episode measures how deep.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / CONTROL_DT))}

    def __init__(self, robot="panda", suite="reachable", mode="kinematic", tol_pos=1e-4, tol_rot=1e-3,
                 max_steps=MAX_EPISODE_STEPS, start="random", rot_weight=0.1, render_mode=None, width=480, height=360,
                 ee_site=None, track_pos=None, track_rot=None, control_hz=DEFAULT_CONTROL_HZ, scene=None,
                 collisions=True):
        self._own_robot = isinstance(robot, (str, os.PathLike))  # made here, so closed with the env
        if self._own_robot:
            from ..run.specs import parse_robot

            robot = parse_robot(os.fspath(robot), ee=ee_site).load()
        elif ee_site is not None:
            raise InputError("ee_site is for a robot given by name or path, not a loaded robots.Robot")
        self.robot = robot
        self.dt = control_dt(control_hz)
        self.control_hz = 1.0 / self.dt
        self.metadata = {**self.metadata, "render_fps": max(1, int(round(self.control_hz)))}
        self.task = ReachTask(self.robot, suite, tol_pos, tol_rot, start, rot_weight, track_pos, track_rot, self.dt)
        if mode not in MODES:
            raise UnknownNameError("mode", mode, MODES)
        self.max_steps = None if max_steps is None else positive_int("max_steps", max_steps)
        if render_mode not in (None, "rgb_array"):
            raise UnknownNameError("render_mode", render_mode, ["rgb_array"])
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.physics = ArmPhysics(self.robot, mode, self.dt)
        r = self.robot
        self.mode, self.suite, self.start = mode, self.task.suite, self.task.start
        self.tol_pos, self.tol_rot = self.task.tol_pos, self.task.tol_rot
        self.kin = self.task.kin
        self.dof = r.dof
        self.position_only = r.position_only
        self._lo, self._hi = self.physics.lo, self.physics.hi
        self.model, self.data = self.physics.model, self.physics.data
        step_bound = np.asarray(r.velocity_limits, dtype=float) * self.dt
        self.action_space = gym.spaces.Box(-step_bound, step_bound, dtype=np.float64)
        self.observation_space = self.task.observation_space()
        self._renderer = None
        self.steps = 0
        self._latency = 0.0
        from . import scenes

        name = scene if scene is not None else suites.scene_of(self.suite)
        if name is not None and scene is not None and suites.scene_of(self.suite) not in (None, scene):
            raise InputError(f"suite {self.suite!r} runs in its own scene, not {scene!r}")
        self.scene = None if name is None else scenes.scene(name, r)
        cm = r.collision_model(self.scene) if collisions else None
        self.collision = cm if cm is not None and cm.active else None
        self.task.collision = self.collision

    # --- state, as the physics and the task hold it -----------------------------------------
    @property
    def q(self) -> np.ndarray:
        return self.physics.q

    @property
    def sim_time(self) -> float:
        return self.physics.sim_time

    @property
    def target(self) -> Pose:
        return self.task.target

    @property
    def targets(self) -> tuple[Pose, ...]:
        return self.task.targets

    @property
    def frame(self) -> int:
        return self.task.frame

    @property
    def trial(self):
        return self.task.trial

    # --- Gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """Draw the target(s) and the start configuration from the suite with ``seed``.

        ``options`` may give ``trial`` (a ``suites.Trial`` of the env's suite, run as it is),
        ``index`` (the trial index the draw is for: the path shape or crossing of the sim suites),
        or ``target`` (a Pose) and ``q0`` (dof,) to override the draw.

        Raises:
            InputError: ``options`` is not a dict, names a key that is none of these, or gives one of
                the wrong type (UnknownNameError for a key).
        """
        check_reset_options(options)
        super().reset(seed=seed)
        q0 = self.task.draw(int(self.np_random.integers(0, 2**62)), options)
        self.physics.reset(q0)
        self.steps = 0
        self._latency = 0.0
        return self.task.observe(self.physics.q, self.physics.sim_time)

    def delay_next(self, latency: float) -> None:
        """Make the next step's action arrive ``latency`` [s] into its period (the arm keeps the previous
        command until then); at or past the period it misses the period, and the arm keeps the previous
        command throughout (a missed deadline). One step only: the one after it arrives at once again."""
        latency = float(latency)
        if not latency >= 0.0:
            raise InputError(f"latency must be >= 0 s, got {latency!r}")
        self._latency = latency

    def step(self, action):
        """One control period with the joint step ``action`` (dof,) [rad or m]: clipped into the action box.

        Raises:
            InputError: the action is not ``dof`` real finite numbers (NaN and infinities alike: an infinite
                step is no step to clip, and a complex one has no meaning).
        """
        a = np.asarray(action)
        if np.iscomplexobj(a) or a.dtype.kind not in "biuf":
            raise InputError(f"action must be {self.dof} real numbers, got {a.dtype} values {_short(a)}")
        if a.size != self.dof:
            raise InputError(f"action must be {self.dof} numbers (one per joint), got shape {a.shape}")
        a = a.astype(float).reshape(self.dof)
        if not np.all(np.isfinite(a)):
            raise InputError(f"action must be finite, got {a.tolist()}")
        dq = np.clip(a, self.action_space.low, self.action_space.high)
        latency, self._latency = self._latency, 0.0
        missed = latency >= self.dt
        self.physics.advance(None if missed else dq, latency)
        self.steps += 1
        obs, reward, terminated, info = self.task.after_step(self.physics.q, self.physics.sim_time)
        info["deadline_missed"] = missed
        if self.physics.unstable:
            info["unstable"] = self.physics.unstable
            info["success"] = False
            terminated = True
        elif self.collision is not None:
            c = self.collision.check(self.physics.q)
            info["in_collision"], info["min_distance"], info["penetration"] = not c.ok, c.min_distance, c.depth
            info["contact"] = c
        truncated = not terminated and self.max_steps is not None and self.steps >= self.max_steps
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            headless_gl()
            self._renderer = mujoco.Renderer(self.model, height=self.height, width=self.width)
            self._camera = mujoco.MjvCamera()
            consts = suites.constants(self.robot)
            self._camera.lookat[:] = consts["center"]
            self._camera.distance = 3.2 * consts["reach"]
            self._camera.azimuth = 135.0
            self._camera.elevation = -90.0 if self.robot.task_rows == (0, 1) else -25.0
        self.physics.sync_kinematics()
        self._renderer.update_scene(self.data, camera=self._camera)
        scn = self._renderer.scene
        if self.targets and scn.ngeom < scn.maxgeom:
            g = scn.geoms[scn.ngeom]
            size = max(0.02, 0.03 * suites.constants(self.robot)["reach"])
            mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_SPHERE), np.array([size, size, size]),
                                np.asarray(self.target.p, dtype=float), np.eye(3).reshape(-1),
                                np.array([0.1, 0.9, 0.2, 0.8], dtype=np.float32))
            g.emission = 0.6  # visible whatever the lighting
            scn.ngeom += 1
        if self.scene is not None:  # the obstacles (the physics model does not hold them)
            from robots.spatial import quat_to_matrix

            for sg in self.scene.geoms:
                if scn.ngeom >= scn.maxgeom:
                    break
                size = np.zeros(3)
                size[:len(sg.size)] = sg.size
                mujoco.mjv_initGeom(scn.geoms[scn.ngeom], int(mujoco.mjtGeom.mjGEOM_BOX), size, np.asarray(sg.pos, float),
                                    quat_to_matrix(np.asarray(sg.quat, float)).reshape(-1), np.asarray(sg.rgba, np.float32))
                scn.ngeom += 1
        return self._renderer.render()

    def close(self):
        """Free the renderer, and what the suites and the collision models cached on a robot the env loaded
        itself (reference cycles that held MuJoCo's buffers until a late garbage collection: 130 to 225 MiB
        over 1,200 make, reset, close)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._own_robot:
            suites.forget(self.robot)
            self.robot.forget_collision_models()
            self.collision = self.task.collision = None
