"""Rotations and poses: quaternions (w, x, y, z, MuJoCo's order), rotation vectors, 4x4 matrices."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``w`` [rad] with ``exp([w]x) = R``: the axis times the angle in [0, pi].

    Uses the skew part for small angles and the symmetric part near pi, where the
    skew part vanishes, so the result is accurate to machine precision everywhere.
    """
    cos = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5
    cos = min(1.0, max(-1.0, cos))
    v = np.array((R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]))
    sin = 0.5 * float(np.sqrt(v @ v))
    angle = float(np.arctan2(sin, cos))
    if angle < 1e-8:
        return 0.5 * v  # first order: R ~ I + [w]x
    if angle < np.pi - 1e-4:
        return v * (angle / (2.0 * sin))
    # Near pi: sym(R) - cos I = (1 - cos) a a^T, so its largest column is a multiple of the axis a;
    # normalise it, and take the sign from the skew part (any sign is right at exactly pi).
    B = (R + R.T) * 0.5 - cos * np.eye(3)
    i = int(np.argmax(np.diag(B)))
    axis = B[:, i] / np.linalg.norm(B[:, i])
    if axis @ v < 0:
        axis = -axis
    return axis * angle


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
    return float(np.sqrt(np.sum(so3_log(R) ** 2)))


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
    d = np.asarray(p_target) - np.asarray(p)
    return float(np.sqrt(d @ d)), rotation_angle(np.asarray(R_target) @ np.asarray(R).T)
