"""Time-parametrised task-space paths for the simulation suites, sized to each arm's workspace.

A path is a sequence of poses ``PATH_DT`` (50 ms) apart: frame k is where the end effector should
be at time k * PATH_DT (the reach task follows the path between the frames at any control rate:
:mod:`harness.task.reach`). Frame 0 is the start pose, and the arm starts at a
configuration whose FK is that pose, so tracking starts with no error.

``sim-path`` (the shapes of published path-following benchmarks: TORM, CppFlow, RelaxedIK)
    circle, square, figure eight, and "writing" (a cursive line of loops, a prolate trochoid),
    in a plane through the start point (vertical and facing the base for a spatial arm, the
    arm's plane for a planar one), with the start orientation held; the square stops at each
    corner. The shape's size is
    ``PATH_SIZE`` of the reach; it is traversed with a minimum-jerk profile whose peak speed
    is ``PATH_SPEED`` reaches per second, at most ``PATH_SPEED_MAX``. A start configuration is accepted only when a
    damped least-squares tracker, run offline in small steps, follows the whole path inside the
    limits with the manipulability above half the robot's median and the joint speeds within
    half the velocity limits: the path is feasible and stays far from singularities.
``sim-singular`` (paths through the arm's known singularities)
    A straight line in task space (linear in position, slerp in orientation) between the poses
    of two configurations on either side of a singular posture ("cross") or from a configuration
    to the singular posture and back ("touch": the stretched boundary), each segment
    ``SINGULAR_SEGMENT_S`` long with a minimum-jerk profile. The crossings of the built-in arms
    are in ``CROSSINGS``; for any other robot the crossing is found numerically: a configuration
    is pushed to the reach boundary by gradient ascent of the distance from the shoulder (where
    the stretched arm is singular) and the path touches it and returns; the manipulability
    minimum along the path is reported in the trial's ``kind``.
"""

from __future__ import annotations

import math

import numpy as np

from robots.spatial import Pose, matrix_to_quat, quat_to_matrix, slerp, so3_log


PATH_DT = 0.05  # [s] the spacing of a path's frames (and the default control period)
SIM_REACH_S = 10.0  # [s] a sim-reach episode's time limit
SIM_REACH_STEPS = 200  # control periods a sim-reach episode may take at 20 Hz (SIM_REACH_S)
PATH_SHAPES = ("circle", "square", "figure-eight", "writing")
PATH_SIZE = 0.15  # a shape's extent, as a fraction of the reach
PATH_SPEED = 0.25  # peak path speed [reaches per second], at most PATH_SPEED_MAX
PATH_SPEED_MAX = 0.2  # [m/s]
PATH_TRIES = 40  # start configurations tried before the shape is made smaller
SINGULAR_SEGMENT_S = 2.0  # [s] one segment of a singular crossing
SINGULAR_DELTA = 0.35  # [rad or m] how far the ends of a crossing lie from the singular posture
SINGULAR_MARGIN = 0.5  # [rad] other singular joints stay this far from their singular values
TRACK_BAND = (5e-3, 0.05)  # [m], [rad]: a path is tracked when every period's error is inside
FLIP_SPEED = 0.9  # a joint moved at more than this fraction of its velocity limit: a jump (paths need <= 0.5)
MIN_JERK_PEAK = 1.875  # peak speed of the minimum-jerk profile, in path lengths per duration

# Singular crossings of the built-in arms: (label, joint index, singular value, "cross" or "touch").
# "shoulder" of the UR5e is the wrist centre over the base axis, found per trial (joint index None).
CROSSINGS: dict[str, tuple[tuple[str, object, float, str], ...]] = {
    "ur5e": (("wrist", 4, 0.0, "cross"), ("elbow", 2, 0.0, "touch"), ("shoulder", None, 0.0, "cross")),
    "panda": (("wrist", 5, 0.0, "touch"), ("elbow", 3, -0.0698, "touch")),  # both at a joint limit
    "iiwa7": (("wrist", 5, 0.0, "cross"), ("elbow", 3, 0.0, "cross"), ("shoulder", 1, 0.0, "cross")),
    "iiwa14": (("wrist", 5, 0.0, "cross"), ("elbow", 3, 0.0, "cross"), ("shoulder", 1, 0.0, "cross")),
    "gen3": (("wrist", 5, 0.0, "cross"), ("elbow", 3, 0.0, "cross"), ("shoulder", 1, 0.0, "cross")),
    "ur5e-rail": (("wrist", 5, 0.0, "cross"),),  # a rotation the rail's translation cannot give
    "planar2": (("stretched", 1, 0.0, "touch"),),
    "planar3": (("stretched", 1, 0.0, "touch"),),  # joint 3 is straightened with it
}


def reach_steps(control_dt: float) -> int:
    """Control periods of a sim-reach episode at period ``control_dt`` [s]: ``SIM_REACH_S`` of them."""
    return max(1, int(round(SIM_REACH_S / control_dt)))


def min_jerk(tau):
    """The minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def profile(duration: float) -> np.ndarray:
    """s at each control period of a segment of ``duration`` [s] (frame 0 excluded, the end included)."""
    n = max(2, int(math.ceil(duration / PATH_DT)))
    return min_jerk(np.arange(1, n + 1) / n)


# --- shapes ------------------------------------------------------------------------------------

def shape_points(shape: str, size: float, samples: int = 2001) -> np.ndarray:
    """(samples, 2) points of a smooth planar shape (circle, figure eight, writing) starting at (0, 0),
    extent ``size`` (the square is drawn side by side: :func:`shape_path`)."""
    u = np.linspace(0.0, 1.0, samples)
    a = 2.0 * math.pi * u
    if shape == "circle":
        r = size / 2
        xy = np.stack([r * (np.cos(a) - 1.0), r * np.sin(a)], axis=1)
    elif shape == "figure-eight":
        r = size / 2
        xy = np.stack([r * np.sin(a), r * np.sin(2 * a) / 2], axis=1)
    elif shape == "writing":
        th = 3 * a  # three loops, like a cursive "lll"
        x, y = th - 2.2 * np.sin(th), 2.2 * (1.0 - np.cos(th))
        scale = size / float(x.max())
        xy = np.stack([x * scale, y * scale], axis=1)
    else:
        raise ValueError(f"unknown shape {shape!r}")
    return xy


def _arc_resample(xy: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at path fractions ``s`` in [0, 1] of arc length."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    d = s * cum[-1]
    return np.stack([np.interp(d, cum, xy[:, 0]), np.interp(d, cum, xy[:, 1])], axis=1)


def path_plane(robot, p0, center) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (u, v) of the plane a shape is drawn in at p0."""
    if 2 not in robot.task_rows:  # a planar task: the arm's plane
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    r = np.asarray(p0, dtype=float) - center
    r[2] = 0.0
    if np.linalg.norm(r) < 1e-6:
        r = np.array([1.0, 0.0, 0.0])
    u = np.cross([0.0, 0.0, 1.0], r / np.linalg.norm(r))
    return u / np.linalg.norm(u), np.array([0.0, 0.0, 1.0])


def shape_path(robot, shape: str, p0, R0, size: float, speed: float, center) -> tuple[Pose, ...]:
    """The frames of ``shape`` drawn from p0 with orientation R0 held, at peak speed ``speed`` [m/s]."""
    u, v = path_plane(robot, p0, center)
    if shape == "square":  # drawn side by side, stopping at each corner as a robot draws one
        corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float) * size
        s = profile(MIN_JERK_PEAK * size / speed)
        pts = np.concatenate([a + s[:, None] * (b - a) for a, b in zip(corners[:-1], corners[1:])])
    else:
        xy = shape_points(shape, size)
        length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
        pts = _arc_resample(xy, profile(MIN_JERK_PEAK * length / speed))
    R0 = np.asarray(R0, dtype=float)
    frames = [Pose(np.asarray(p0, dtype=float), R0)]
    frames += [Pose(p0 + x * u + y * v, R0) for x, y in pts]
    return tuple(frames)


def line_path(a: Pose, b: Pose, duration: float) -> list[Pose]:
    """Frames from a (excluded) to b: position linear, orientation slerp, minimum-jerk in time."""
    qa, qb = matrix_to_quat(a.R), matrix_to_quat(b.R)
    return [Pose(a.p + t * (b.p - a.p), quat_to_matrix(slerp(qa, qb, float(t)))) for t in profile(duration)]


# --- feasibility: an offline tracker ----------------------------------------------------------

def follow(kin, frames, q0, lo, hi, damping: float = 1e-3, iters: int = 30):
    """Track ``frames`` from q0 with damped least squares in small steps, offline.

    Returns (joint path (len(frames), dof), largest residual position error [m], smallest
    manipulability along the path).
    """
    rows = list(kin.task_rows)
    q = np.array(q0, dtype=float)
    path = [q.copy()]
    worst, manip = 0.0, kin.manipulability(q)
    e6 = np.zeros(6)
    for f in frames[1:]:
        for _ in range(iters):
            p, R, J = kin.fk_jacobian(q)
            e6[:3] = f.p - p
            e6[3:] = 0.0 if kin.position_only else so3_log(f.R @ R.T)
            e = e6[rows]
            if float(np.max(np.abs(e))) < 1e-9:
                break
            Jt = J[rows]
            dq = Jt.T @ np.linalg.solve(Jt @ Jt.T + damping * damping * np.eye(len(rows)), e)
            q = np.clip(q + dq, lo, hi)
        p, R = kin.fk(q)
        worst = max(worst, float(np.linalg.norm(f.p - p)))
        manip = min(manip, kin.manipulability(q))
        path.append(q.copy())
    return np.array(path), worst, manip


def feasible(robot, kin, frames, q0, median_manip: float) -> bool:
    """Whether the offline tracker follows the frames inside the limits, far from singularities,
    within half the velocity limits."""
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    path, worst, manip = follow(kin, frames, q0, lo, hi)
    if worst > 1e-5 or manip < 0.5 * median_manip:
        return False
    margin = np.minimum(path - lo, hi - path)
    if float(margin.min()) < 0.05:
        return False
    speed = np.max(np.abs(np.diff(path, axis=0)), axis=0) / PATH_DT
    return bool(np.all(speed <= 0.5 * np.asarray(robot.velocity_limits)))


def sim_path(robot, kin, consts, rng, index: int):
    """(frames, q0, kind) of sim-path trial ``index``: shape index mod 4, a feasible start drawn from rng."""
    shape = PATH_SHAPES[index % len(PATH_SHAPES)]
    reach, center = consts["reach"], consts["center"]
    median = consts["singular_threshold"] * 10.0  # the threshold is a tenth of the median manipulability
    size = PATH_SIZE * reach
    for attempt in range(3 * PATH_TRIES):
        if attempt and attempt % PATH_TRIES == 0:
            size *= 0.6  # a smaller shape fits more of the workspace
        q = robot.random_q(rng)
        p0, R0 = kin.fk(q)
        dist = float(np.linalg.norm(p0 - center))
        if not 0.3 * reach <= dist <= 0.8 * reach or kin.manipulability(q) < median:
            continue
        frames = shape_path(robot, shape, p0, R0, size, min(PATH_SPEED * reach, PATH_SPEED_MAX), center)
        if feasible(robot, kin, frames, q, median):
            return frames, q, f"{shape} {size * 100:.1f} cm"
    raise RuntimeError(f"no feasible {shape} path found for {robot.name} in {3 * PATH_TRIES} tries")


# --- singular crossings -----------------------------------------------------------------------

def _wrist_radial(robot, kin, q) -> float:
    """The UR wrist centre's distance from the base axis, signed, in the arm's plane [m]."""
    import mujoco

    m, d = robot.model, kin.data
    d.qpos[list(robot.qpos_adr)] = q
    mujoco.mj_kinematics(m, d)
    base = d.xanchor[robot.joint_ids[0]]
    axis1 = d.xaxis[robot.joint_ids[0]]
    axis2 = d.xaxis[robot.joint_ids[1]]
    w = d.xanchor[robot.joint_ids[4]] - base
    rho = np.cross(axis1, axis2)
    return float(w @ (rho / np.linalg.norm(rho)))


def _shoulder_posture(robot, kin, q) -> np.ndarray | None:
    """q with the shoulder lift moved so that the wrist centre lies over the base axis (secant on q2)."""
    q = q.copy()
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    a, b = q[1], q[1] + 0.05
    q[1] = a
    fa = _wrist_radial(robot, kin, q)
    q[1] = b
    fb = _wrist_radial(robot, kin, q)
    for _ in range(40):
        if abs(fb - fa) < 1e-14:
            return None
        c = b - fb * (b - a) / (fb - fa)
        if not lo[1] + SINGULAR_DELTA + 0.05 <= c <= hi[1] - SINGULAR_DELTA - 0.05:
            return None
        a, fa = b, fb
        b = c
        q[1] = b
        fb = _wrist_radial(robot, kin, q)
        if abs(fb) < 1e-10:
            return q
    return None


def crossings(robot) -> tuple[tuple[str, object, float, str], ...]:
    """The singular crossings of a robot: the built-in arm's, or the numerical boundary touch."""
    if robot.locked:
        return (("boundary", None, 0.0, "numeric"),)
    return CROSSINGS.get(robot.name, (("boundary", None, 0.0, "numeric"),))


def _other_singular_clear(robot, q, joint) -> bool:
    for _label, j, v, _how in CROSSINGS.get(robot.name, ()):
        if j is not None and j != joint and abs(q[j] - v) < SINGULAR_MARGIN:
            return False
    return True


def sim_singular(robot, kin, consts, rng, index: int, stretch):
    """(frames, q0, kind) of sim-singular trial ``index``: crossing index mod the robot's crossings."""
    label, joint, value, how = crossings(robot)[index % len(crossings(robot))]
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    for _ in range(200):
        q = robot.random_q(rng)
        if how == "numeric":
            qa = q
            qs = stretch(kin, q, consts["center"], lo, hi)
            if np.linalg.norm(kin.fk(qs)[0] - consts["center"]) < 0.95 * consts["reach"]:
                continue
            seq = (qa, qs, qa)
        else:
            if joint is None:  # the UR shoulder: the wrist centre over the base axis
                if abs(q[2]) < SINGULAR_MARGIN or abs(q[4]) < SINGULAR_MARGIN:
                    continue
                qs = _shoulder_posture(robot, kin, q)
                if qs is None:
                    continue
                j = 1
            else:
                j = joint
                if not _other_singular_clear(robot, q, j):
                    continue
                qs = q.copy()
                qs[j] = value
                if robot.name == "planar3":
                    qs[2] = 0.0
            if not (lo[j] - 1e-12 <= qs[j] <= hi[j] + 1e-12):
                continue
            if how == "cross":
                qa, qb = qs.copy(), qs.copy()
                qa[j] -= SINGULAR_DELTA
                qb[j] += SINGULAR_DELTA
                if not (lo[j] < qa[j] and qb[j] < hi[j]):
                    continue
                seq = (qa, qb)
            else:  # touch: from the side inside the limits, to the posture and back
                side = 1.0 if qs[j] + SINGULAR_DELTA < hi[j] else -1.0
                qa = qs.copy()
                qa[j] += side * SINGULAR_DELTA
                if robot.name == "planar3":
                    qa[2] = qs[2] + side * SINGULAR_DELTA
                if not (np.all(qa >= lo) and np.all(qa <= hi)):
                    continue
                seq = (qa, qs, qa)
        poses = [Pose(*kin.fk(x)) for x in seq]
        frames = [poses[0]]
        for a, b in zip(poses[:-1], poses[1:]):
            frames += line_path(a, b, SINGULAR_SEGMENT_S)
        kind = label
        if how == "numeric":
            _path, _worst, manip = follow(kin, frames, seq[0], lo, hi)
            m = np.array([kin.manipulability(x) for x in _path])
            k = int(np.argmin(m))
            kind = f"boundary (numerical: min manipulability {m[k]:.2g} at {k * PATH_DT:.2f} s)"
        return tuple(frames), np.array(seq[0], dtype=float), kind
    raise RuntimeError(f"no {label} crossing found for {robot.name} in 200 tries")
