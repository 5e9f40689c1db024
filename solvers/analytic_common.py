"""What the closed-form arm solvers share: the arm's geometry read off its kinematics as a product
of exponentials, the checks that an arm has the structure a closed form needs, and the kernels
(:mod:`solvers._analytickernel`, compiled or interpreted).

The geometry comes from one MuJoCo FK and Jacobian at q = 0: a hinge's angular Jacobian column is
its world axis h_i, and its linear column h_i x (p - o_i) gives a point o_i on the axis. So the
base and tool offsets of the model (the ``ee`` site) and its joint zero positions are whatever the
MJCF says, not a textbook's frame convention; :func:`fk_mismatch` compares the resulting product of
exponentials with MuJoCo's FK.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.errors import InputError

from . import _analytickernel
from ._pure import interpreted

AXIS_TOL = 1e-9
"""Two unit axes are parallel (perpendicular) when |h_a x h_b| (|h_a . h_b|) is at most AXIS_TOL."""
MEET_TOL = 1e-9
"""Two axes meet when the distance between them is at most MEET_TOL [m]."""
FK_TOL = 1e-9
"""The product of exponentials must reproduce MuJoCo's FK to FK_TOL [m, rad] at random configurations."""


def kernels(backend: str = "auto"):
    """The kernel module: compiled (``"auto"`` where numba is available) or interpreted (``"python"``,
    the same source file loaded a second time with numba switched off)."""
    if backend not in ("auto", "python"):
        raise InputError(f"backend must be 'auto' or 'python', got {backend!r}")
    return _analytickernel if backend == "auto" else interpreted(_analytickernel)


def compiled() -> bool:
    """True when the closed-form kernels are compiled by numba (importable, IKBENCH_NO_NUMBA unset)."""
    return not _analytickernel.PURE


@dataclass(frozen=True)
class Screws:
    """The joints at q = 0 in the world frame: unit axes h (n, 3) through points o (n, 3) [m], and the
    end effector's position p_T (3,) [m] and rotation R_T (3, 3)."""

    h: np.ndarray
    o: np.ndarray
    p_T: np.ndarray
    R_T: np.ndarray

    @classmethod
    def of(cls, kin) -> "Screws":
        q = np.zeros(kin.dof)
        p, R, J = kin.fk_jacobian(q)
        h = J[3:].T.copy()
        norms = np.linalg.norm(h, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-9):
            raise InputError(f"{kin.robot.name}: every joint must be a hinge")
        h /= norms[:, None]
        o = p - np.cross(J[:3].T, h)  # p - (h x (p - o)) x h = the point of the axis nearest p
        return cls(h, o, p, R)


def parallel(a, b) -> bool:
    return float(np.linalg.norm(np.cross(a, b))) <= AXIS_TOL


def perpendicular(a, b) -> bool:
    return abs(float(np.dot(a, b))) <= AXIS_TOL


def meet(o1, h1, o2, h2) -> tuple[np.ndarray | None, float]:
    """(the point where two non-parallel lines o + t h meet, their distance [m]); the point is the
    midpoint of the shortest segment between them."""
    n = np.cross(h1, h2)
    nn = float(n @ n)
    if nn <= AXIS_TOL ** 2:
        return None, float("inf")
    d = o2 - o1
    t1 = float(np.cross(d, h2) @ n) / nn
    t2 = float(np.cross(d, h1) @ n) / nn
    a, b = o1 + t1 * h1, o2 + t2 * h2
    return 0.5 * (a + b), float(np.linalg.norm(a - b))


def nearest_on_axis(o, h, x) -> np.ndarray:
    """The point of the line o + t h nearest to x."""
    return o + float((x - o) @ h) * h


def pack(s: Screws, points) -> np.ndarray:
    """The kernels' geometry array (layout in :mod:`solvers._analytickernel`) with the given points
    (n, 3) on the axes."""
    n = len(s.h)
    G = np.concatenate(([float(n)], s.h.reshape(-1), np.asarray(points, dtype=float).reshape(-1), s.p_T,
                        s.R_T.reshape(-1)))
    G.setflags(write=False)
    return G


def fk_mismatch(kin, G, count: int = 8, seed: int = 0) -> float:
    """The largest difference [m or rad] between the packed product of exponentials and MuJoCo's FK
    over ``count`` seeded random configurations within the limits."""
    rng = np.random.default_rng(seed)
    K = kernels()
    worst = 0.0
    p = np.empty(3)
    R = np.empty((3, 3))
    K.ready(("fk_into",))
    for q in kin.robot.random_q(rng, count):
        K.fk_into(G, np.ascontiguousarray(q), p, R)
        pm, Rm = kin.fk(q)
        worst = max(worst, float(np.max(np.abs(p - pm))), float(np.max(np.abs(R - Rm))))
    return worst


def fk(G, q) -> tuple[np.ndarray, np.ndarray]:
    """(p (3,) [m], R (3, 3)) of the packed geometry at q (the kernels' FK)."""
    p = np.empty(3)
    R = np.empty((3, 3))
    K = kernels()
    K.ready(("fk_into",))
    K.fk_into(G, np.ascontiguousarray(q, dtype=float), p, R)
    return p, R


def spherical(s: Screws, i: int, j: int, k: int) -> tuple[np.ndarray | None, str]:
    """(the point where axes i, j, k meet, "") or (None, why not)."""
    p, dist = meet(s.o[i], s.h[i], s.o[j], s.h[j])
    if p is None or dist > MEET_TOL:
        return None, f"the axes of joints {i + 1} and {j + 1} do not meet"
    off = nearest_on_axis(s.o[k], s.h[k], p)
    if float(np.linalg.norm(off - p)) > MEET_TOL:
        return None, f"the axis of joint {k + 1} misses the point where joints {i + 1} and {j + 1} meet"
    return p, ""


def seven_joint_shoulder(kin, arm: str):
    """(Screws, shoulder point, "") of a 7-joint arm with a full pose task and a spherical shoulder
    (joints 1-3 meeting in one point), the start of the Panda's and the iiwa's closed forms; else
    (None, None, what does not match, naming ``arm``)."""
    name = kin.robot.name
    if kin.dof != 7 or len(kin.task_rows) != 6:
        return None, None, f"the {arm} closed form needs 7 joints and a full pose task; {name} has {kin.dof} joints"
    try:
        s = Screws.of(kin)
    except ValueError as e:
        return None, None, str(e)
    S, why = spherical(s, 0, 1, 2)
    if S is None:
        return None, None, f"{name}: {why} (the {arm} closed form needs a spherical shoulder)"
    return s, S, ""
