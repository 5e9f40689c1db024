"""Rotations and poses: quaternion and 4x4 round trips, so3 log/exp, pose error, slerp.

MuJoCo's own quaternion routines (mju_quat2Mat, mju_mat2Quat) are the independent reference.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import robots
from robots import Pose, matrix_to_quat, pose_error, quat_to_matrix, rotation_angle, slerp, so3_exp, so3_log

RNG_SEED = 20260101


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def random_quats(n: int, seed: int = RNG_SEED) -> np.ndarray:
    """n unit quaternions with w >= 0, uniform over rotations."""
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def mujoco_quat_to_matrix(q) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


# Angles that exercise every branch of so3_log: exactly 0, below and above the 1e-8 small-angle
# switch, ordinary angles, both sides of the pi - 1e-4 switch to the symmetric part, exactly pi.
ANGLES = [0.0, 1e-14, 1e-10, 9e-9, 1.1e-8, 1e-6, 1e-3, 0.3, 1.0, 2.0, 3.0,
          np.pi - 2e-4, np.pi - 1.01e-4, np.pi - 0.99e-4, np.pi - 1e-6, np.pi - 1e-9, np.pi - 1e-13, np.pi]
AXES = [unit(a) for a in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 2, 3), (-0.3, 0.1, -2.0), (1e-9, 1.0, -1e-9))]


def test_quat_to_matrix_agrees_with_mujoco():
    """quat_to_matrix equals mju_quat2Mat to 1e-15 and gives proper rotations."""
    for q in random_quats(500):
        R = quat_to_matrix(q)
        np.testing.assert_allclose(R, mujoco_quat_to_matrix(q), rtol=0, atol=1e-15)
        np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=4e-15)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_quat_to_matrix_normalises_its_input():
    """A scaled quaternion gives the same rotation as the unit one."""
    q = random_quats(1)[0]
    np.testing.assert_allclose(quat_to_matrix(3.7 * q), quat_to_matrix(q), rtol=0, atol=1e-15)


def test_matrix_to_quat_round_trip():
    """matrix_to_quat(quat_to_matrix(q)) = q (w >= 0) to 1e-15, including the w ~ 0 half-turns."""
    qs = list(random_quats(500))
    qs += [unit(q) for q in ((0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1), (0, 1, 1, 0), (1e-12, 0.6, 0, 0.8), (1, 0, 0, 0))]
    for q in qs:
        got = matrix_to_quat(quat_to_matrix(q))
        assert got[0] >= 0
        assert abs(np.linalg.norm(got) - 1) < 1e-15
        if q[0] < 1e-9:  # a half-turn: q and -q are the same rotation with w = 0
            assert min(np.abs(got - q).max(), np.abs(got + q).max()) < 1e-15
        else:
            np.testing.assert_allclose(got, q, rtol=0, atol=1e-15)


def test_matrix_to_quat_agrees_with_mujoco():
    """matrix_to_quat equals mju_mat2Quat up to sign for random rotations."""
    for q in random_quats(200, seed=7):
        R = quat_to_matrix(q)
        ref = np.zeros(4)
        mujoco.mju_mat2Quat(ref, R.reshape(-1))
        got = matrix_to_quat(R)
        assert min(np.abs(got - ref).max(), np.abs(got + ref).max()) < 1e-14


def test_pose_quaternion_and_matrix_round_trips():
    """Pose.from_quat(p, q).quat = q and Pose.from_matrix(T).matrix = T, with p and R kept."""
    rng = np.random.default_rng(RNG_SEED)
    for q in random_quats(100):
        p = rng.uniform(-2, 2, 3)
        pose = Pose.from_quat(p, q)
        np.testing.assert_array_equal(pose.p, p)
        np.testing.assert_allclose(pose.quat, q, rtol=0, atol=1e-15)
        T = pose.matrix
        assert T.shape == (4, 4)
        np.testing.assert_array_equal(T[3], (0, 0, 0, 1))
        back = Pose.from_matrix(T)
        np.testing.assert_array_equal(back.matrix, T)
        assert back == pose and hash(back) == hash(pose)


def test_pose_is_immutable_and_copies_its_inputs():
    """A Pose copies p and R and freezes them; changing the caller's arrays does not move it."""
    p = np.array([1.0, 2.0, 3.0])
    R = np.eye(3)
    pose = Pose(p, R)
    p[0] = 9.0
    R[0, 0] = -1.0
    np.testing.assert_array_equal(pose.p, (1, 2, 3))
    np.testing.assert_array_equal(pose.R, np.eye(3))
    with pytest.raises(ValueError, match="read-only"):
        pose.p[0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        pose.R[0, 0] = 0.0
    np.testing.assert_array_equal(Pose([0, 0, 1]).R, np.eye(3))


@pytest.mark.parametrize("args,message", [
    (([1, 2], None), "Pose.p must have 3 elements, got shape (2,)"),
    (([0, 0, 0], np.eye(4)), "Pose.R must be 3x3, got shape (4, 4)"),
    (([0, np.nan, 0], None), "Pose must be finite, got p=[0.0, nan, 0.0]"),
    (([0, 0, 0], np.diag([1.0, 1.0, np.inf])), "Pose must be finite, got p=[0.0, 0.0, 0.0]"),
    (([0, 0, 0], 2 * np.eye(3)), "Pose.R is not a rotation matrix (R R^T != I or det(R) < 0)"),
    (([0, 0, 0], np.diag([1.0, 1.0, -1.0])), "Pose.R is not a rotation matrix (R R^T != I or det(R) < 0)"),
])
def test_pose_rejects_bad_input_with_its_message(args, message):
    """Wrong shapes, NaN/inf and non-rotations raise InputError (a ValueError) with the exact text."""
    with pytest.raises(robots.InputError) as e:
        Pose(*args)
    assert str(e.value) == message
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize("quat,message", [
    ((0, 0, 0, 0), "quaternion must be 4 finite numbers, not all zero; got [0.0, 0.0, 0.0, 0.0]"),
    ((1, 0, 0), "quaternion must be 4 finite numbers, not all zero; got [1.0, 0.0, 0.0]"),
    ((1, 0, np.nan, 0), "quaternion must be 4 finite numbers, not all zero; got [1.0, 0.0, nan, 0.0]"),
])
def test_pose_from_quat_rejects_bad_quaternions(quat, message):
    """A zero, short or NaN quaternion raises InputError with the exact text."""
    with pytest.raises(robots.InputError) as e:
        Pose.from_quat([0, 0, 0], quat)
    assert str(e.value) == message


def test_pose_from_matrix_rejects_a_3x4():
    """A non-4x4 transform raises InputError naming its shape."""
    with pytest.raises(robots.InputError) as e:
        Pose.from_matrix(np.zeros((3, 4)))
    assert str(e.value) == "a homogeneous transform must be 4x4, got shape (3, 4)"


@pytest.mark.parametrize("angle", ANGLES)
def test_so3_log_exp_round_trip(angle):
    """so3_log(so3_exp(a theta)) = a theta (and exp(log R) = R) to 1e-12, from theta = 0 to pi."""
    for a in AXES:
        w = a * angle
        R = so3_exp(w)
        np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=4e-15)
        got = so3_log(R)
        np.testing.assert_allclose(so3_exp(got), R, rtol=0, atol=1e-12)
        assert abs(np.linalg.norm(got) - angle) < 1e-12
        assert abs(rotation_angle(R) - angle) < 1e-12
        if angle < np.pi - 1e-9:  # at pi, w and -w are the same rotation
            np.testing.assert_allclose(got, w, rtol=0, atol=1e-12)


def test_so3_log_of_random_rotations_near_pi():
    """Random axes at 1e-16 .. 1e-2 rad short of a half-turn: the angle and the rotation are exact to 1e-12."""
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(500):
        a = unit(rng.normal(size=3))
        angle = np.pi - 10 ** rng.uniform(-16, -2)
        R = so3_exp(a * angle)
        w = so3_log(R)
        assert abs(np.linalg.norm(w) - angle) < 1e-12
        np.testing.assert_allclose(so3_exp(w), R, rtol=0, atol=1e-12)


def test_so3_exp_agrees_with_mujoco_axis_angle():
    """so3_exp(a theta) is the rotation of MuJoCo's mju_axisAngle2Quat(a, theta)."""
    for a in AXES:
        for angle in (1e-7, 0.5, 2.5, np.pi):
            q = np.zeros(4)
            mujoco.mju_axisAngle2Quat(q, a, angle)
            np.testing.assert_allclose(so3_exp(a * angle), mujoco_quat_to_matrix(q), rtol=0, atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 0.7, 3.0, np.pi - 1e-7, np.pi])
def test_pose_error_is_distance_and_rotation_angle(angle):
    """pose error = (|p_t - p|, angle(R_t R^T)) for a known offset and turn about a random axis."""
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        R = quat_to_matrix(rng.normal(size=4))
        a = unit(rng.normal(size=3))
        d = rng.normal(size=3)
        target = Pose(rng.uniform(-1, 1, 3), so3_exp(a * angle) @ R)
        actual = Pose(target.p - d, R)
        pos, rot = target.error(actual)
        assert pos == pytest.approx(np.linalg.norm(d), rel=1e-14)
        assert rot == pytest.approx(angle, abs=1e-12)
        assert (pos, rot) == pose_error(target.p, target.R, actual.p, actual.R)
        assert target.error(target) == (0.0, 0.0)


def test_pose_error_is_symmetric_in_rotation():
    """angle(R_t R^T) = angle(R R_t^T): swapping target and pose gives the same errors."""
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(50):
        a = Pose(rng.normal(size=3), quat_to_matrix(rng.normal(size=4)))
        b = Pose(rng.normal(size=3), quat_to_matrix(rng.normal(size=4)))
        pa, ra = a.error(b)
        pb, rb = b.error(a)
        assert pa == pytest.approx(pb, rel=1e-15) and ra == pytest.approx(rb, abs=1e-12)


def slerp_reference(q0, q1, t) -> np.ndarray:
    """The constant-rate rotation from R0 to R1: R0 exp(t log(R0^T R1))."""
    R0, R1 = quat_to_matrix(q0), quat_to_matrix(q1)
    return R0 @ so3_exp(t * so3_log(R0.T @ R1))


@pytest.mark.parametrize("angle", [1e-9, 1e-6, 1e-3, 0.03, 0.07, 0.5, 2.0, np.pi - 1e-3])
def test_slerp_endpoints_and_interior_points(angle):
    """slerp is q0 at t=0, q1 at t=1 (as rotations), and R0 exp(t log(R0^T R1)) at t=1/4, 1/2, 3/4."""
    rng = np.random.default_rng(RNG_SEED + 2)
    for q0 in random_quats(30, seed=int(angle * 1e6) + 1):
        a = unit(rng.normal(size=3))
        q1 = matrix_to_quat(quat_to_matrix(q0) @ so3_exp(a * angle))
        if rng.random() < 0.5:
            q1 = -q1  # the same rotation from the other hemisphere: slerp takes the short arc anyway
        np.testing.assert_allclose(slerp(q0, q1, 0.0), q0, rtol=0, atol=1e-15)
        assert min(np.abs(slerp(q0, q1, 1.0) - q1).max(), np.abs(slerp(q0, q1, 1.0) + q1).max()) < 1e-15
        for t in (0.25, 0.5, 0.75):
            q = slerp(q0, q1, t)
            assert abs(np.linalg.norm(q) - 1.0) < 1e-15
            assert rotation_angle(quat_to_matrix(q) @ slerp_reference(q0, q1, t).T) < 1e-12
        mid = quat_to_matrix(slerp(q0, q1, 0.5))
        assert rotation_angle(quat_to_matrix(q0).T @ mid) == pytest.approx(angle / 2, abs=1e-12)


def test_slerp_of_identical_quaternions_is_that_quaternion():
    """slerp(q, q, t) = q for every t (no division by sin 0)."""
    for q in random_quats(10):
        for t in (0.0, 0.3, 1.0):
            np.testing.assert_allclose(slerp(q, q, t), q, rtol=0, atol=1e-15)
