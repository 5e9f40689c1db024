"""Rotations and poses: quaternions (w, x, y, z, MuJoCo's order), rotation vectors, 4x4 matrices."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``w`` [rad] with ``exp([w]x) = R``: the axis times the angle in [0, pi].

    Uses the skew part for small angles and the symmetric part near pi, where the
    skew part vanishes, so the result is accurate to machine precision everywhere.
    """
    return np.array(_log9(*np.asarray(R, dtype=float).ravel().tolist()))


def log_of_product(R_target: np.ndarray, R: np.ndarray) -> tuple[float, float, float]:
    """``so3_log(R_target @ R.T)`` as three floats, without forming the product as an array: the rotation
    error of an iteration, in the loop every iterative solver shares."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = R_target.ravel().tolist()
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = R.ravel().tolist()
    return _log9(a00 * b00 + a01 * b01 + a02 * b02, a00 * b10 + a01 * b11 + a02 * b12, a00 * b20 + a01 * b21 + a02 * b22,
                 a10 * b00 + a11 * b01 + a12 * b02, a10 * b10 + a11 * b11 + a12 * b12, a10 * b20 + a11 * b21 + a12 * b22,
                 a20 * b00 + a21 * b01 + a22 * b02, a20 * b10 + a21 * b11 + a22 * b12, a20 * b20 + a21 * b21 + a22 * b22)


def _log9(r00, r01, r02, r10, r11, r12, r20, r21, r22) -> tuple[float, float, float]:
    """:func:`so3_log` of the rotation matrix with these entries (row-major), in scalars."""
    cos = (r00 + r11 + r22 - 1.0) * 0.5
    cos = min(1.0, max(-1.0, cos))
    v0, v1, v2 = r21 - r12, r02 - r20, r10 - r01
    sin = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    angle = math.atan2(sin, cos)
    if angle < 1e-8:
        return 0.5 * v0, 0.5 * v1, 0.5 * v2  # first order: R ~ I + [w]x
    if angle < math.pi - 1e-4:
        k = angle / (2.0 * sin)
        return v0 * k, v1 * k, v2 * k
    # Near pi: sym(R) - cos I = (1 - cos) a a^T, so its largest column is a multiple of the axis a;
    # normalise it, and take the sign from the skew part (any sign is right at exactly pi).
    b00, b11, b22 = r00 - cos, r11 - cos, r22 - cos
    if b00 >= b11 and b00 >= b22:
        x, y, z = b00, 0.5 * (r01 + r10), 0.5 * (r02 + r20)
    elif b11 >= b22:
        x, y, z = 0.5 * (r01 + r10), b11, 0.5 * (r12 + r21)
    else:
        x, y, z = 0.5 * (r02 + r20), 0.5 * (r12 + r21), b22
    n = math.sqrt(x * x + y * y + z * z)
    x, y, z = x / n, y / n, z / n
    if x * v0 + y * v1 + z * v2 < 0.0:
        x, y, z = -x, -y, -z
    return x * angle, y * angle, z * angle


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` [rad] (Rodrigues' formula)."""
    w = np.asarray(w, dtype=float)
    angle = float(np.sqrt(w @ w))
    K = np.array(((0.0, -w[2], w[1]), (w[2], 0.0, -w[0]), (-w[1], w[0], 0.0)))
    if angle < 1e-12:
        return np.eye(3) + K
    K /= angle
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def rotation_angle(R: np.ndarray) -> float:
    """Angle [rad] of a rotation matrix, in [0, pi], accurate near 0 and pi."""
    w0, w1, w2 = _log9(*np.asarray(R, dtype=float).ravel().tolist())
    return math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z); the quaternion is normalised first."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array((
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    ))


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix (Shepperd's method)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = np.array((0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s))
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions (w, x, y, z), shortest arc.

    slerp(q0, q1, t) = (sin((1 - t) theta) q0 + sin(t theta) q1) / sin(theta), where theta is the
    angle between q0 and q1 as 4-vectors (half the rotation angle), computed as
    2 atan2(|q1 - q0|, |q1 + q0|), accurate for small angles unlike arccos(q0 . q1); q1 is negated
    first when q0 . q1 < 0. The rotation turns at a constant rate:
    R(t) = R0 exp(t log(R0^T R1)).
    """
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    if float(q0 @ q1) < 0:
        q1 = -q1
    theta = 2.0 * float(np.arctan2(np.linalg.norm(q1 - q0), np.linalg.norm(q1 + q0)))
    if theta < 1e-6:  # normalised lerp: its deviation from slerp is O(theta^3) < 1e-18 here
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    q = (np.sin((1 - t) * theta) * q0 + np.sin(t * theta) * q1) / np.sin(theta)
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class Pose:
    """A target or end-effector pose in the world frame.

    Attributes:
        p: position (3,) [m].
        R: rotation matrix (3, 3). Position-only robots ignore it.
    """

    p: np.ndarray
    R: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self):
        p = np.array(self.p, dtype=float).reshape(-1)
        if p.shape != (3,):
            raise InputError(f"Pose.p must have 3 elements, got shape {np.shape(self.p)}")
        R = np.eye(3) if self.R is None else np.array(self.R, dtype=float)
        if R.shape != (3, 3):
            raise InputError(f"Pose.R must be 3x3, got shape {R.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
            raise InputError(f"Pose must be finite, got p={p.tolist()}")
        if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise InputError("Pose.R is not a rotation matrix (R R^T != I or det(R) < 0)")
        p.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "R", R)

    @classmethod
    def from_quat(cls, p, quat) -> "Pose":
        """Pose from a position [m] and a quaternion (w, x, y, z)."""
        q = np.asarray(quat, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise InputError(f"quaternion must be 4 finite numbers, not all zero; got {q.tolist()}")
        return cls(p, quat_to_matrix(q))

    @classmethod
    def from_matrix(cls, T) -> "Pose":
        """Pose from a homogeneous 4x4 transform."""
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4):
            raise InputError(f"a homogeneous transform must be 4x4, got shape {T.shape}")
        return cls(T[:3, 3], T[:3, :3])

    @property
    def quat(self) -> np.ndarray:
        """The rotation as a unit quaternion (w, x, y, z), w >= 0."""
        return matrix_to_quat(self.R)

    @property
    def matrix(self) -> np.ndarray:
        """The homogeneous 4x4 transform."""
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.p
        return T

    def error(self, other: "Pose") -> tuple[float, float]:
        """(position error [m], rotation error [rad]) of ``other`` against this pose as target.

        position error = |p_target - p|, rotation error = angle(R_target R^T).
        """
        return pose_error(self.p, self.R, other.p, other.R)

    def __eq__(self, other):
        return isinstance(other, Pose) and np.array_equal(self.p, other.p) and np.array_equal(self.R, other.R)

    def __hash__(self):
        return hash((self.p.tobytes(), self.R.tobytes()))


def pose_error(p_target, R_target, p, R) -> tuple[float, float]:
    """(|p_target - p| [m], angle(R_target R^T) [rad])."""
    d0, d1, d2 = (np.asarray(p_target, dtype=float) - np.asarray(p, dtype=float)).tolist()
    w0, w1, w2 = log_of_product(np.asarray(R_target, dtype=float), np.asarray(R, dtype=float))
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2), math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
