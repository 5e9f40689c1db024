"""The robot's chain as joint axes and points, the form EAIK and IK-Geo take a robot in.

Both libraries describe a 6R arm by the product of exponentials at q = 0: unit axes h_1..h_6 in the
base frame, offsets p_01, p_12, ..., p_6T between points on consecutive axes (p_01 from the base
origin to the first axis, p_6T from the last axis to the tool point), and the tool's rotation R_6T at
q = 0. Then R(q) = rot(h_1, q_1) ... rot(h_6, q_6) R_6T and
p(q) = p_01 + R_01 p_12 + R_02 p_23 + ... + R_06 p_6T.

:class:`Screws` reads that description off the robot's MuJoCo kinematics (one FK and Jacobian at
q = 0, in the chain's joint order), so the base offset, the joint zeros and the tool (the ``ee`` site)
are whatever the model says; :func:`fk_mismatch` checks a library's model of it against MuJoCo's FK.
A 7-joint arm becomes a 6R arm by holding one joint at a value (:meth:`Screws.lock`); a spherical
shoulder becomes a spherical wrist by reading the chain from the tool back to the base
(:meth:`Screws.reversed`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.chain import FIXED, HINGE

AXIS_TOL = 1e-9
"""Two unit axes are parallel when |h_a x h_b| <= AXIS_TOL."""
MEET_TOL = 1e-9
"""Two axes meet when the distance between them is at most MEET_TOL [m]."""
FK_TOL = 1e-9
"""A library's model must reproduce MuJoCo's FK to FK_TOL [m, and in each rotation matrix entry]."""


def rot(h, angle: float) -> np.ndarray:
    """The rotation matrix about the unit axis h by ``angle`` [rad] (Rodrigues)."""
    x, y, z = h
    c, s = math.cos(angle), math.sin(angle)
    v = 1.0 - c
    return np.array([[c + x * x * v, x * y * v - z * s, x * z * v + y * s],
                     [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
                     [z * x * v - y * s, z * y * v + x * s, c + z * z * v]])


def meet(o1, h1, o2, h2) -> np.ndarray | None:
    """The point where the lines o1 + t h1 and o2 + t h2 meet (to MEET_TOL), or None."""
    n = np.cross(h1, h2)
    nn = float(n @ n)
    if nn <= AXIS_TOL ** 2:
        return None
    d = o2 - o1
    a = o1 + float(np.cross(d, h2) @ n) / nn * h1
    b = o2 + float(np.cross(d, h1) @ n) / nn * h2
    return 0.5 * (a + b) if float(np.linalg.norm(a - b)) <= MEET_TOL else None


def parallel(a, b) -> bool:
    return float(np.linalg.norm(np.cross(a, b))) <= AXIS_TOL


def on_axis(o, h, x) -> bool:
    """Whether the point x lies on the line o + t h (to MEET_TOL)."""
    d = x - o
    return float(np.linalg.norm(d - float(d @ h) * h)) <= MEET_TOL


@dataclass(frozen=True)
class Screws:
    """A serial chain of hinges at q = 0 in the base frame.

    Attributes:
        h: (n, 3) unit joint axes, in chain order.
        o: (n, 3) a point on each axis [m].
        p_T: (3,) the tool point [m]; R_T: (3, 3) the tool's rotation.
        joints: (n,) the robot's joint index (its place in q) of each axis.
    """

    h: np.ndarray
    o: np.ndarray
    p_T: np.ndarray
    R_T: np.ndarray
    joints: tuple[int, ...]

    @classmethod
    def of(cls, kin) -> "Screws":
        """The chain of ``kin``'s robot; ValueError when a joint of it is not a hinge."""
        links = [link for link in kin.robot.chain().links if link.joint != FIXED]
        names = [link.name for link in links if link.joint != HINGE]
        if names:
            raise ValueError(f"every joint must be a hinge; {kin.robot.name} has a slide ({names[0]})")
        if len(kin.task_rows) != 6:
            raise ValueError(f"{kin.robot.name} has a {len(kin.task_rows)}-row task; a full pose task is needed")
        order = tuple(link.qindex for link in links)
        p, R, J = kin.fk_jacobian(np.zeros(kin.dof))
        h = J[3:, list(order)].T.copy()
        h /= np.linalg.norm(h, axis=1)[:, None]
        o = p - np.cross(J[:3, list(order)].T, h)  # the point of each axis nearest the tool point
        return cls(h, o, np.array(p, dtype=float), np.array(R, dtype=float), order)

    @property
    def n(self) -> int:
        return len(self.h)

    def lock(self, i: int, value: float) -> "Screws":
        """The chain with its i-th axis (0-based, chain order) held at ``value`` [rad]: the axes after it,
        and the tool, turned about it by ``value``."""
        Rc = rot(self.h[i], value)
        c = self.o[i]
        h = np.array([self.h[k] if k < i else Rc @ self.h[k] for k in range(self.n) if k != i])
        o = np.array([self.o[k] if k < i else c + Rc @ (self.o[k] - c) for k in range(self.n) if k != i])
        joints = tuple(j for k, j in enumerate(self.joints) if k != i)
        return Screws(h, o, c + Rc @ (self.p_T - c), Rc @ self.R_T, joints)

    def reversed(self) -> "Screws":
        """The chain read from the tool back to the base, for the inverse pose: axis k is the original
        axis n + 1 - k as seen from the tool at q = 0, negated so that it turns by the same angle.

        With T(q) = exp(xi_1 q_1) ... exp(xi_n q_n) M, T(q)^-1 = exp(xi'_n q_n) ... exp(xi'_1 q_1) M^-1 with
        xi'_j = -Ad(M^-1) xi_j: axis -R_T^T h_j through R_T^T (o_j - p_T). The tool becomes the base and
        the base the tool (p'_T = -R_T^T p_T, R'_T = R_T^T)."""
        Rt = self.R_T.T
        h = np.array([-(Rt @ self.h[k]) for k in reversed(range(self.n))])
        o = np.array([Rt @ (self.o[k] - self.p_T) for k in reversed(range(self.n))])
        return Screws(h, o, -(Rt @ self.p_T), Rt.copy(), tuple(reversed(self.joints)))

    def with_points(self, points) -> "Screws":
        """The same chain with other points on its axes (each must lie on its axis)."""
        pts = np.asarray(points, dtype=float)
        if not all(on_axis(self.o[k], self.h[k], pts[k]) for k in range(self.n)):
            raise ValueError("a point is not on its axis")
        return Screws(self.h, pts, self.p_T, self.R_T, self.joints)

    def hp(self) -> tuple[np.ndarray, np.ndarray]:
        """(H (n, 3), P (n + 1, 3)): the axes and the offsets between consecutive points, base to tool."""
        P = np.empty((self.n + 1, 3))
        P[0] = self.o[0]
        P[1:self.n] = self.o[1:] - self.o[:-1]
        P[self.n] = self.p_T - self.o[-1]
        return self.h.copy(), P

    def fk(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(p (3,), R (3, 3)) at the chain's angles ``theta`` (n,) (the product of exponentials)."""
        R = np.eye(3)
        p = np.zeros(3)
        for k in range(self.n):
            Rk = rot(self.h[k], float(theta[k]))
            p = p + R @ (self.o[k] - Rk @ self.o[k])
            R = R @ Rk
        return p + R @ self.p_T, R @ self.R_T


def fk_mismatch(kin, fk, count: int = 8, seed: int = 0, held: tuple[int, float] | None = None) -> float:
    """The largest difference [m, or in a rotation matrix entry] between ``fk(q) -> (p, R)`` and MuJoCo's
    FK over ``count`` seeded random configurations of ``kin``'s robot within the limits (with ``held`` =
    (joint, value), that joint at that value in each)."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for q in kin.robot.random_q(rng, count):
        if held is not None:
            q[held[0]] = held[1]
        p, R = fk(q)
        pm, Rm = kin.fk(q)
        worst = max(worst, float(np.max(np.abs(np.asarray(p) - pm))), float(np.max(np.abs(np.asarray(R) - Rm))))
    return worst


def lock_candidates(n: int) -> tuple[int, ...]:
    """The joints (0-based) a 7-joint arm is tried locked at, in order: the last (the Panda's q7, whose
    value the closed form and frankik take too), then the third (the usual choice for an arm with a
    spherical shoulder and wrist), then the others."""
    first = (n - 1, 2) if n > 3 else (n - 1,)
    return first + tuple(j for j in range(n) if j not in first)


GENERIC_VALUES = (0.37, -1.21)
"""The values [rad] a joint is locked at to decide whether an arm decomposes: two, so that a value
at which axes happen to line up does not decide it."""
