"""Target suites: seeded, reproducible sets of IK problems, identical for every solver.

A suite turns (robot, trial index, run seed) into a :class:`Trial`: the target pose (or the
frames of a target path), the start configuration and the trial's own seed. Each trial is
drawn from its own seed alone (:func:`trial_seed`), so a trial can be generated anywhere
(any worker, any order, after a resume) and is the same every time.

Suites:
    reachable: the target is the FK of a uniform random configuration within the limits.
    near-singular: targets at configurations whose manipulability is below a per-robot
        threshold: the arm's known singular postures (outstretched elbow or planar arm, aligned
        wrist axes) and "boundary" targets, configurations pushed by gradient ascent
        to the reach boundary, where the fully stretched arm is singular.
    unreachable: positions 5-50 % beyond the reach (the largest distance from the shoulder
        point any configuration attains), in a random direction of the task's plane or space.
    trajectory: a path through keyframes (linear in position, slerp in orientation) sampled
        into frames that are tracked one after another with warm starts.

Simulation suites, run as episodes of the reach task (:mod:`harness.task.env`), the arm moved
by MuJoCo one control period at a time (:mod:`harness.task.paths` makes their paths):
    sim-reach: a reachable target (as in ``reachable``) from the start configuration, reached
        in closed loop within ``paths.SIM_REACH_S`` (10 s of control periods).
    sim-path: a circle, square, figure eight or writing path (trial index mod 4) sized to the
        workspace and timed, from a configuration on its first pose.
    sim-singular: a timed path through one of the arm's singularities (trial index mod the
        arm's crossings), from a configuration on its first pose.
    sim-servo: sim-path's episodes (the same trials) at ``SERVO_HZ`` (500 Hz), always in real time: which solvers
        can servo an arm at a real controller's rate (a solve longer than 2 ms misses its deadline).

Scene suites, point suites among obstacles attached to the arm and scaled to its reach
(:mod:`harness.task.scenes`):
    scene-table: a table under the arm and a wall beside it; the target is the FK of a configuration
        free of collisions within ``SCENE_NEAR`` reaches of an obstacle.
    scene-shelf: a shelf of bins in front of the arm; the target a point inside a bin (trial index mod
        the bins) with the tool axis pointing into it, solved collision-free by lm-fast (``SHELF_SEARCHES``
        searches from seeded starts);
        every ``NEAR_LIMIT_EVERY``-th trial a solution with a joint within ``NEAR_LIMIT`` of its range
        from a limit.

Start configurations: uniform random within limits (``start="random"``, drawn from a stream
of its own) or the robot's home pose (``start="home"``).

Collision-free draws: given a collision model (``collision=``, :class:`robots.collision.CollisionModel`;
the run gives the robot's unless ``--allow-collisions``), every configuration a target is made from, and
every random start, is drawn again while it is in collision (of the arm with itself, or with the scene's
obstacles), so that every target has a valid answer; ``Trial.rejected`` counts the draws rejected. The
``unreachable`` targets are positions beyond the reach and stay so. Without a collision model the draws
are exactly those of a run before collisions were checked. The sim suites' paths are drawn as before.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from robots.errors import InputError, UnknownNameError
from robots.spatial import Pose, matrix_to_quat, quat_to_matrix, slerp

from ..values import positive_int

SIM_SUITES = ("sim-reach", "sim-path", "sim-singular", "sim-servo")
SERVO_HZ = 500.0  # [Hz] sim-servo's control rate, a real arm controller's (the Panda's FCI runs at 1 kHz)
SUITE_RATES = {"sim-servo": SERVO_HZ}  # sim suites with a control rate of their own
REALTIME_SUITES = ("sim-servo",)  # sim suites always run in real time
SAME_TRIALS = {"sim-servo": "sim-path"}  # a suite whose trials (seeds, paths, starts) are another's
SCENE_SUITES = ("scene-table", "scene-shelf")  # point suites among obstacles (harness.task.scenes)
SUITES = ("reachable", "near-singular", "unreachable", "trajectory") + SIM_SUITES + SCENE_SUITES
DEFAULT_SUITES = ("reachable", "near-singular", "unreachable")
STARTS = ("random", "home")

UNREACHABLE_MARGIN = (0.05, 0.50)  # target distance = (1 + U(lo, hi)) * reach
TRAJ_KEYFRAMES = 4  # keyframes per path
TRAJ_FRAMES_PER_SEGMENT = 10  # frames per keyframe segment (the first keyframe is frame 0)
TRAJ_KEY_STEP = 0.6  # largest joint change between consecutive keyframes [rad]
SINGULAR_NOISE = 0.02  # joint noise around a singular posture [rad]
SINGULAR_THRESHOLD_FRACTION = 0.1  # threshold = this fraction of the median manipulability
SINGULAR_TRIES = 30
BOUNDARY_STEPS = 60  # gradient steps that take a "boundary" near-singular target to the reach
MAX_DRAWS = 2000  # draws of a collision-free configuration before the last one is kept as it is
SCENE_NEAR = 0.1  # scene-table: the configuration within this many reaches of an obstacle
NEAR_LIMIT = 0.1  # scene-shelf: "near a limit" within this fraction of the joint's range
NEAR_LIMIT_EVERY = 4  # scene-shelf: trials 3, 7, 11, ... are near a limit
SHELF_TRIES = 60  # scene-shelf: target poses drawn before the trial settles for its best
SHELF_SOLVES = 6  # scene-shelf: seeded solves per pose looking for a solution near a limit
SHELF_SEARCHES = 20  # scene-shelf: lm-fast's searches (of 100 iterations) per solve

# Known singular postures of the built-in arms: label -> {joint index: value [rad]}.
# Joints not named stay uniform random. "stretched" postures lie at the reach boundary.
SINGULAR_POSTURES: dict[str, tuple[tuple[str, dict[int, float]], ...]] = {
    "planar2": (("stretched", {1: 0.0}),),  # folded (q2 = pi) lies beyond the joint limit of 3.05
    "planar3": (("stretched", {1: 0.0, 2: 0.0}),),
    "ur5e": (("elbow-stretched", {2: 0.0}), ("wrist-aligned", {4: 0.0})),
    "panda": (("elbow-stretched", {3: -0.0698}), ("wrist-aligned", {5: 0.0})),
    "iiwa7": (("elbow-stretched", {3: 0.0}), ("wrist-aligned", {5: 0.0})),
    "iiwa14": (("elbow-stretched", {3: 0.0}), ("wrist-aligned", {5: 0.0})),
}


@dataclass(frozen=True)
class Trial:
    """One IK problem of a suite.

    Attributes:
        robot: the robot's name.
        suite: the suite's name.
        index: the trial's index within the suite (0-based).
        seed: the trial's own seed; solvers get it as ``solve(..., seed=seed)``.
        targets: the target poses: one for a point suite, every frame for ``trajectory``.
        q0: the start configuration (dof,) [rad].
        kind: how the target was made (e.g. "elbow-stretched" in near-singular, "" otherwise).
        q_ref: the configuration the target was made from (dof,), or None (unreachable).
        rejected: draws rejected as in collision for this trial (its target's configuration and its start).
    """

    robot: str
    suite: str
    index: int
    seed: int
    targets: tuple[Pose, ...]
    q0: np.ndarray
    kind: str = ""
    q_ref: np.ndarray | None = field(default=None, compare=False)
    rejected: int = field(default=0, compare=False)  # draws rejected as in collision (target and start)

    @property
    def target(self) -> Pose:
        """The (first) target pose."""
        return self.targets[0]


def check_suite(name: str) -> str:
    """The suite name, or UnknownNameError listing the valid ones."""
    if name not in SUITES:
        raise UnknownNameError("suite", name, SUITES)
    return name


def check_start(start: str) -> str:
    if start not in STARTS:
        raise UnknownNameError("start", start, STARTS)
    return start


def _name_key(name: str) -> int:
    return zlib.crc32(name.encode("utf-8"))


def trial_seed(seed: int, robot: str, suite: str, index: int) -> int:
    """The seed of one trial [0, 2**63): a function of the run seed, robot, suite and index only.

    Solvers play no part in it, so every solver gets the same trials.
    """
    ss = np.random.SeedSequence([int(seed), _name_key(robot), _name_key(suite), int(index)])
    return int(ss.generate_state(2, dtype=np.uint32) @ np.array([1 << 31, 1], dtype=np.uint64)) & ((1 << 63) - 1)


def _streams(tseed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Two independent generators from a trial seed: targets, start configuration."""
    a, b = np.random.SeedSequence(tseed).spawn(2)
    return np.random.default_rng(a), np.random.default_rng(b)


def _robot_name(robot) -> str:
    return robot.name


def _kin(robot):
    """A kinematics object of the robot for target generation, cached per robot object."""
    k = getattr(robot, "_ikbench_suite_kin", None)
    if k is None:
        k = robot.kinematics()
        try:
            robot._ikbench_suite_kin = k
        except AttributeError:  # a robot type with slots: no cache
            pass
    return k


def forget(robot) -> None:
    """Drop what this module cached on ``robot`` (its kinematics object refers back to the robot: a cycle that
    only the garbage collector frees, late, and it holds MuJoCo's buffers, which it does not count)."""
    for attr in ("_ikbench_suite_kin", "_ikbench_suite_constants"):
        try:
            delattr(robot, attr)
        except AttributeError:
            pass


def _pose(kin, q) -> Pose:
    p, R = kin.fk(q)
    return Pose(p, R)


class Draws:
    """Configurations drawn free of collisions (see the module): ``free(draw)`` calls ``draw()`` until its
    configuration is free (at most ``MAX_DRAWS`` times; then the last is kept) and counts the rejections.
    Without a collision model (or one of a robot without collision geometry) every draw is taken."""

    def __init__(self, collision=None):
        self.collision = collision if collision is not None and collision.active else None
        self.rejected = 0

    def __bool__(self) -> bool:
        return self.collision is not None

    def collides(self, q) -> bool:
        return self.collision is not None and self.collision.collides(q)

    def free(self, draw):
        q = draw()
        if self.collision is None:
            return q
        for _ in range(MAX_DRAWS - 1):
            if not self.collision.collides(q):
                return q
            self.rejected += 1
            q = draw()
        return q


def _start(robot, rng: np.random.Generator, start: str, draws: Draws | None = None) -> np.ndarray:
    if start == "home":
        return np.array(robot.home, dtype=float)
    if draws:
        return draws.free(lambda: robot.random_q(rng))
    return robot.random_q(rng)


def manipulability(kin, q) -> float:
    """Yoshikawa's manipulability sqrt(det(J J^T)) over the robot's task rows."""
    return kin.manipulability(q)


# --- per-robot constants, computed once and cached by the robot's model file ------------------

def _reach_center(robot) -> np.ndarray:
    """The shoulder point: the projection of joint 2's anchor on joint 1's axis, at home.

    It is fixed under joint 1, so distances from it bound the reach for every configuration.
    For a one-joint robot, the joint's anchor.
    """
    import mujoco

    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[list(robot.qpos_adr)] = robot.home
    mujoco.mj_kinematics(m, d)
    j1 = robot.joint_ids[0]
    a1, x1 = d.xanchor[j1].copy(), d.xaxis[j1].copy()
    if robot.dof < 2:
        return a1
    a2 = d.xanchor[robot.joint_ids[1]].copy()
    return a1 + x1 * float((a2 - a1) @ x1)


def _compute_constants(robot) -> dict:
    """Reach (center, radius [m]) and the near-singular manipulability threshold of a robot."""
    rng = np.random.default_rng(20240601)
    chain = robot.chain()
    kin = robot.kinematics()
    c = _reach_center(robot)
    Q = robot.random_q(rng, 2000)
    P, _ = chain.fk_batch(Q)
    dist = np.linalg.norm(P - c, axis=1)
    # Refine the farthest samples by projected gradient ascent on |p - c|^2: the sampled
    # maximum alone underestimates the reach.
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    best = float(dist.max())
    for q in Q[np.argsort(dist)[-6:]]:
        q = q.copy()
        step = 0.1
        for _ in range(150):
            p, _R, J = kin.fk_jacobian(q)
            g = J[:3].T @ (p - c)
            n = float(np.linalg.norm(g))
            if n < 1e-12:
                break
            q = np.clip(q + step * g / n, lo, hi)
            step = max(step * 0.97, 1e-3)
        best = max(best, float(np.linalg.norm(kin.fk(q)[0] - c)))
    rows = list(robot.task_rows)
    Js = chain.jacobian_batch(Q[:1000])[:, rows, :]
    manip = np.sqrt(np.clip(np.linalg.det(Js @ np.swapaxes(Js, 1, 2)), 0.0, None))
    return {"center": c, "reach": best * (1.0 + 1e-3),
            "singular_threshold": SINGULAR_THRESHOLD_FRACTION * float(np.median(manip))}


def constants(robot) -> dict:
    """Cached per-robot constants: ``center`` (3,) [m], ``reach`` [m], ``singular_threshold``."""
    cache = getattr(robot, "_ikbench_suite_constants", None)
    if cache is None:
        cache = _compute_constants(robot)
        try:
            robot._ikbench_suite_constants = cache
        except AttributeError:
            pass
    return cache


# --- the suites -----------------------------------------------------------------------------

def _reachable(robot, rng, srng, start, draws=None):
    kin = _kin(robot)
    q = draws.free(lambda: robot.random_q(rng)) if draws else robot.random_q(rng)
    return (_pose(kin, q),), _start(robot, srng, start, draws), "", q


def _near_singular(robot, rng, srng, start, draws=None):
    kin = _kin(robot)
    consts = constants(robot)
    thr = consts["singular_threshold"]
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    # a built-in arm with joints locked is another arm: the built-in's postures do not apply to it
    postures = None if robot.locked else SINGULAR_POSTURES.get(robot.name)
    best_q, best_m, label = None, math.inf, "min-manipulability"
    choices = (postures or ()) + (("boundary", None),)
    best_label = label
    for attempt in range(SINGULAR_TRIES if not draws else MAX_DRAWS):
        if draws and attempt >= SINGULAR_TRIES and best_q is not None:
            break  # the tries are spent and a free candidate was found
        q = robot.random_q(rng)
        label, joints = choices[int(rng.integers(len(choices)))]
        if joints is None:
            q = _stretch(kin, q, consts["center"], lo, hi)
            if np.linalg.norm(kin.fk(q)[0] - consts["center"]) < 0.95 * consts["reach"]:
                label = "critical-point"  # the ascent stalled at another critical point of the distance
        else:
            noise = SINGULAR_NOISE / (1 + attempt)
            for j, v in joints.items():
                q[j] = v + rng.uniform(-noise, noise)
            q = np.clip(q, lo, hi)
        if draws and draws.collides(q):
            draws.rejected += 1
            continue
        m = kin.manipulability(q)
        if m < best_m:
            best_q, best_m, best_label = q, m, label
        if m <= thr:
            break
    if best_q is None:  # no free candidate in MAX_DRAWS: the last one, as it is
        best_q = q
    label = best_label
    return (_pose(kin, best_q),), _start(robot, srng, start, draws), label, best_q


def _stretch(kin, q, center, lo, hi, steps: int = BOUNDARY_STEPS) -> np.ndarray:
    """Push q toward the reach boundary: projected gradient ascent on |p - center|^2 from q."""
    q = q.copy()
    step = 0.2
    for _ in range(steps):
        p, _R, J = kin.fk_jacobian(q)
        g = J[:3].T @ (p - center)
        n = float(np.sqrt(g @ g))
        if n < 1e-12:
            break
        q = np.clip(q + step * g / n, lo, hi)
        step = max(0.93 * step, 2e-3)
    return q


def _unreachable(robot, rng, srng, start, draws=None):
    kin = _kin(robot)
    consts = constants(robot)
    pos_rows = [r for r in robot.task_rows if r < 3]
    d = np.zeros(3)
    while True:
        d[pos_rows] = rng.standard_normal(len(pos_rows))
        n = float(np.linalg.norm(d))
        if n > 1e-6:
            break
    d /= n
    f = rng.uniform(*UNREACHABLE_MARGIN)
    p = consts["center"] + d * consts["reach"] * (1.0 + f)
    if len(pos_rows) < 3:  # planar: stay in the arm's plane
        p_home, _ = kin.fk(robot.home)
        for r in range(3):
            if r not in pos_rows:
                p[r] = p_home[r]
    _, R = kin.fk(robot.random_q(rng))
    return (Pose(p, R),), _start(robot, srng, start, draws), f"{f * 100:.0f}%", None


def _trajectory(robot, rng, srng, start, draws=None):
    kin = _kin(robot)
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    if draws:
        keys = [draws.free(lambda: robot.random_q(rng))]
        for _ in range(TRAJ_KEYFRAMES - 1):
            prev = keys[-1]
            keys.append(draws.free(lambda: np.clip(prev + rng.uniform(-TRAJ_KEY_STEP, TRAJ_KEY_STEP, robot.dof),
                                                   lo, hi)))
    else:
        keys = [robot.random_q(rng)]
    for _ in range(TRAJ_KEYFRAMES - 1 if not draws else 0):
        keys.append(np.clip(keys[-1] + rng.uniform(-TRAJ_KEY_STEP, TRAJ_KEY_STEP, robot.dof), lo, hi))
    poses = [_pose(kin, q) for q in keys]
    frames = [poses[0]]
    for a, b in zip(poses[:-1], poses[1:]):
        qa, qb = matrix_to_quat(a.R), matrix_to_quat(b.R)
        for k in range(1, TRAJ_FRAMES_PER_SEGMENT + 1):
            t = k / TRAJ_FRAMES_PER_SEGMENT
            frames.append(Pose(a.p + t * (b.p - a.p), quat_to_matrix(slerp(qa, qb, t))))
    return tuple(frames), _start(robot, srng, start, draws), "", keys[0]


def _scene_table(robot, rng, srng, start, draws=None):
    """A free configuration within SCENE_NEAR reaches of the table or the wall (see the module)."""
    kin = _kin(robot)
    cm = draws.collision if draws else None
    near = SCENE_NEAR * constants(robot)["reach"]
    q = robot.random_q(rng)
    best, best_d = q, np.inf
    for _ in range(MAX_DRAWS):
        if cm is None:
            break
        if not cm.collides(q):
            d = cm.scene_distance(q)
            if d < best_d:
                best, best_d = q, d
            if d <= near:
                break
        draws.rejected += 1
        q = robot.random_q(rng)
    else:
        q = best
    kind = f"near the {cm.nearest_obstacle(q)[0]}" if cm is not None else ""
    return (_pose(kin, q),), _start(robot, srng, start, draws), kind, q


def _limit_margin(robot, q) -> tuple[float, int]:
    """(the smallest distance of a joint from a limit as a fraction of its range, that joint)."""
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    f = np.minimum(q - lo, hi - q) / (hi - lo)
    f[np.asarray(robot.continuous, dtype=bool)] = np.inf  # a continuous joint has no limit to be near
    j = int(np.argmin(f))
    return float(f[j]), j


def _shelf_solver():
    import solvers

    return solvers.make("lm-fast", collision_free=True).for_searches(SHELF_SEARCHES, 100)


def _scene_shelf(robot, rng, srng, start, draws=None, index=0):
    """A pose inside bin (index mod bins), the tool pointing in, solved free of collisions (see the module)."""
    from . import scenes

    sc = scenes.scene("shelf", robot)
    cached = getattr(robot, "_ikbench_shelf", None)
    if cached is None:  # a kinematics of its own (its collision model is the shelf's) and the solver
        cached = (robot.kinematics(), _shelf_solver())
        try:
            robot._ikbench_shelf = cached
        except AttributeError:
            pass
    kin, solver = cached
    kin.collision = draws.collision if draws else robot.collision_model(sc).copy()
    b = index % len(sc.bins)
    lo_b, hi_b = sc.bins[b]
    margin = 0.15 * (hi_b - lo_b)
    near_limit = index % NEAR_LIMIT_EVERY == NEAR_LIMIT_EVERY - 1
    planar = tuple(robot.task_rows) == (0, 1)
    best = None  # (score, q, label): the most suitable solution found
    for _ in range(SHELF_TRIES):
        p = rng.uniform(lo_b + margin, hi_b - margin)
        if planar:
            p[2] = kin.fk(robot.home)[0][2]
        z = np.asarray(sc.approach, float)
        x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        ang = rng.uniform(-np.pi, np.pi)
        x = np.cos(ang) * x + np.sin(ang) * np.cross(z, x)
        R = np.column_stack((x, np.cross(z, x), z))
        found = []
        for k in range(SHELF_SOLVES if near_limit else 1):
            res = solver.solve(kin, Pose(p, R), robot.random_q(rng), 1e-4, 1e-3, 100 * SHELF_SEARCHES,
                               seed=int(rng.integers(0, 2**62)))
            if res.success and not (draws and draws.collides(res.q)):
                found.append(np.array(res.q, dtype=float))
        if draws:
            draws.rejected += 0 if found else 1
        for q in found:
            f, j = _limit_margin(robot, q)
            score = f if near_limit else 0.0
            label = f"bin {b}" + (f", near a limit ({robot.joint_names[j]} at {100 * f:.0f}% of its range)"
                                  if near_limit and f <= NEAR_LIMIT else "")
            if best is None or score < best[0]:
                best = (score, q, label)
        if best is not None and (not near_limit or best[0] <= NEAR_LIMIT):
            break
    if best is None:  # no collision-free solution inside this bin: a free configuration as in scene-table
        targets, q0, kind, q = _scene_table(robot, rng, srng, start, draws)
        return targets, q0, f"bin {b} unreachable here; {kind}".rstrip("; "), q
    q = best[1]
    return (_pose(_kin(robot), q),), _start(robot, srng, start, draws), best[2], q


def _sim_path(robot, rng, srng, start, index):
    from . import paths

    frames, q0, kind = paths.sim_path(robot, _kin(robot), constants(robot), rng, index)
    return frames, q0, kind, q0


def _sim_singular(robot, rng, srng, start, index):
    from . import paths

    frames, q0, kind = paths.sim_singular(robot, _kin(robot), constants(robot), rng, index, _stretch)
    return frames, q0, kind, q0


_INDEXED = {"sim-path": _sim_path, "sim-singular": _sim_singular, "sim-servo": _sim_path}  # take the trial index
_MAKERS = {"sim-reach": _reachable, "reachable": _reachable, "near-singular": _near_singular, "unreachable": _unreachable,
           "trajectory": _trajectory, "scene-table": _scene_table}


def scene_of(name: str) -> str | None:
    """The scene a suite runs in ("table", "shelf"), or None."""
    return name[len("scene-"):] if name in SCENE_SUITES else None


def collision_model(name: str, robot):
    """The collision model suite ``name`` draws and checks with: the robot's own, with the suite's scene."""
    sc = scene_of(name)
    if sc is None:
        return robot.collision_model()
    from . import scenes

    return robot.collision_model(scenes.scene(sc, robot))


def trial(name: str, robot, index: int, seed: int, start: str = "random", collision=None) -> Trial:
    """Trial ``index`` of suite ``name`` on ``robot`` for the run seed ``seed``.

    Args:
        name: a suite in ``SUITES``.
        robot: a ``robots.Robot``.
        index: the trial's index (>= 0).
        seed: the run seed.
        start: "random" or "home".
        collision: a collision model to draw free configurations with (see the module), or None for
            the draws of a run without collision checks. A scene suite always draws with its scene's
            (:func:`collision_model`): its targets are placed among the obstacles.
    """
    check_suite(name)
    check_start(start)
    if index < 0:
        raise InputError(f"trial index must be >= 0, got {index}")
    tseed = trial_seed(seed, robot.name, SAME_TRIALS.get(name, name), index)
    rng, srng = _streams(tseed)
    if name in SCENE_SUITES and collision is None:
        collision = collision_model(name, robot)
    draws = Draws(collision)
    if name in _INDEXED:
        targets, q0, kind, q_ref = _INDEXED[name](robot, rng, srng, start, index)
    elif name == "scene-shelf":
        targets, q0, kind, q_ref = _scene_shelf(robot, rng, srng, start, draws, index)
    else:
        targets, q0, kind, q_ref = _MAKERS[name](robot, rng, srng, start, draws)
    q0 = np.asarray(q0, dtype=float)
    q0.setflags(write=False)
    return Trial(robot.name, name, int(index), tseed, targets, q0, kind, q_ref, draws.rejected)


def make(name: str, robot, n: int, seed: int = 0, start: str = "random", collision=None) -> list[Trial]:
    """The first ``n`` trials of suite ``name`` on ``robot`` (a list; see :func:`trial`).

    Raises:
        UnknownNameError: unknown suite or start.
        InputError: n < 1.
    """
    check_suite(name)
    check_start(start)
    return [trial(name, robot, i, seed, start, collision) for i in range(positive_int("n", n))]


def is_scene(name: str) -> bool:
    """Whether suite ``name`` places its targets among a scene's obstacles."""
    return name in SCENE_SUITES


def is_sim(name: str) -> bool:
    """Whether suite ``name`` runs as episodes of the simulated reach task."""
    return name in SIM_SUITES


def is_timed_path(name: str) -> bool:
    """Whether suite ``name``'s targets move with time (a reference per control period)."""
    return name in ("sim-path", "sim-singular", "sim-servo")


def control_hz(name: str, default: float) -> float:
    """The control rate [Hz] of sim suite ``name``: its own (``SUITE_RATES``), else ``default``."""
    return SUITE_RATES.get(name, float(default))


def realtime(name: str, default: bool) -> bool:
    """Whether sim suite ``name`` runs in real time: always for ``REALTIME_SUITES``, else ``default``."""
    return name in REALTIME_SUITES or bool(default)


def n_solves(name: str) -> int:
    """Solves per trial: the number of frames for ``trajectory``, else 1 (a sim episode makes one per
    control period, as many as it takes: its ``steps``)."""
    if name == "trajectory":
        return 1 + (TRAJ_KEYFRAMES - 1) * TRAJ_FRAMES_PER_SEGMENT
    return 1
