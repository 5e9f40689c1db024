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

Start configurations: uniform random within limits (``start="random"``, drawn from a stream
of its own) or the robot's home pose (``start="home"``).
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
SUITES = ("reachable", "near-singular", "unreachable", "trajectory") + SIM_SUITES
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
    """

    robot: str
    suite: str
    index: int
    seed: int
    targets: tuple[Pose, ...]
    q0: np.ndarray
    kind: str = ""
    q_ref: np.ndarray | None = field(default=None, compare=False)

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


def _start(robot, rng: np.random.Generator, start: str) -> np.ndarray:
    if start == "home":
        return np.array(robot.home, dtype=float)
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

def _reachable(robot, rng, srng, start):
    kin = _kin(robot)
    q = robot.random_q(rng)
    return (_pose(kin, q),), _start(robot, srng, start), "", q


def _near_singular(robot, rng, srng, start):
    kin = _kin(robot)
    consts = constants(robot)
    thr = consts["singular_threshold"]
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    # a built-in arm with joints locked is another arm: the built-in's postures do not apply to it
    postures = None if robot.locked else SINGULAR_POSTURES.get(robot.name)
    best_q, best_m, label = None, math.inf, "min-manipulability"
    choices = (postures or ()) + (("boundary", None),)
    for attempt in range(SINGULAR_TRIES):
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
        m = kin.manipulability(q)
        if m < best_m:
            best_q, best_m, best_label = q, m, label
        if m <= thr:
            break
    label = best_label
    return (_pose(kin, best_q),), _start(robot, srng, start), label, best_q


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


def _unreachable(robot, rng, srng, start):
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
    return (Pose(p, R),), _start(robot, srng, start), f"{f * 100:.0f}%", None


def _trajectory(robot, rng, srng, start):
    kin = _kin(robot)
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    keys = [robot.random_q(rng)]
    for _ in range(TRAJ_KEYFRAMES - 1):
        keys.append(np.clip(keys[-1] + rng.uniform(-TRAJ_KEY_STEP, TRAJ_KEY_STEP, robot.dof), lo, hi))
    poses = [_pose(kin, q) for q in keys]
    frames = [poses[0]]
    for a, b in zip(poses[:-1], poses[1:]):
        qa, qb = matrix_to_quat(a.R), matrix_to_quat(b.R)
        for k in range(1, TRAJ_FRAMES_PER_SEGMENT + 1):
            t = k / TRAJ_FRAMES_PER_SEGMENT
            frames.append(Pose(a.p + t * (b.p - a.p), quat_to_matrix(slerp(qa, qb, t))))
    return tuple(frames), _start(robot, srng, start), "", keys[0]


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
           "trajectory": _trajectory}


def trial(name: str, robot, index: int, seed: int, start: str = "random") -> Trial:
    """Trial ``index`` of suite ``name`` on ``robot`` for the run seed ``seed``.

    Args:
        name: a suite in ``SUITES``.
        robot: a ``robots.Robot``.
        index: the trial's index (>= 0).
        seed: the run seed.
        start: "random" or "home".
    """
    check_suite(name)
    check_start(start)
    if index < 0:
        raise InputError(f"trial index must be >= 0, got {index}")
    tseed = trial_seed(seed, robot.name, SAME_TRIALS.get(name, name), index)
    rng, srng = _streams(tseed)
    if name in _INDEXED:
        targets, q0, kind, q_ref = _INDEXED[name](robot, rng, srng, start, index)
    else:
        targets, q0, kind, q_ref = _MAKERS[name](robot, rng, srng, start)
    q0 = np.asarray(q0, dtype=float)
    q0.setflags(write=False)
    return Trial(robot.name, name, int(index), tseed, targets, q0, kind, q_ref)


def make(name: str, robot, n: int, seed: int = 0, start: str = "random") -> list[Trial]:
    """The first ``n`` trials of suite ``name`` on ``robot`` (a list; see :func:`trial`).

    Raises:
        UnknownNameError: unknown suite or start.
        InputError: n < 1.
    """
    check_suite(name)
    check_start(start)
    return [trial(name, robot, i, seed, start) for i in range(positive_int("n", n))]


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
