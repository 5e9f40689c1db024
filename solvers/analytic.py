"""Closed-form inverse kinematics: the 2-link planar arm (the cosine rule), and every solution of a
pose for the UR5e (:mod:`solvers.analytic_ur`), the Panda at a given q7
(:mod:`solvers.analytic_panda`) and the iiwa at a given arm angle (:mod:`solvers.analytic_iiwa`)."""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass

import numpy as np

from robots.errors import InputError

from . import _analytickernel as _ak
from . import analytic_iiwa, analytic_panda, analytic_ur
from .analytic_common import kernels
from .base import IKResult, Param, Solver, one_of, register
from .limits import FULL_TURN, limits_param, resolve
from .loop import pose_errors

BOUNDARY_RTOL = 1e-9
"""A target within BOUNDARY_RTOL * (L1 + L2) [m] of the reach circle r = L1 + L2 (or of the inner
circle r = |L1 - L2|) counts as on the boundary: one solution."""

ELBOWS = ("closest", "positive", "negative")


@dataclass(frozen=True)
class PlanarGeometry:
    """A 2-link planar arm read off its kinematics.

    The link directions in the plane are phi1 = s1 q1 + c1 (base joint to elbow joint) and
    phi2 = phi1 + s2 q2 + c2 (elbow joint to end effector), s_i = +-1 the sign of the joint axis
    along world z.

    Attributes:
        base: (2,) world x, y of the base joint [m].
        L1, L2: link lengths [m].
        s1, s2: axis signs; c1, c2: angle offsets [rad].
    """

    base: np.ndarray
    L1: float
    L2: float
    s1: float
    s2: float
    c1: float
    c2: float

    @classmethod
    def of(cls, kin) -> "PlanarGeometry":
        """Geometry from one FK and Jacobian at home: (E - o_i)_perp = J_lin,i x a_i for each hinge."""
        q = np.asarray(kin.home, dtype=float)
        p, _, J = kin.fk_jacobian(q)
        a1, a2 = J[3:, 0], J[3:, 1]
        v1 = np.cross(J[:3, 0], a1)
        v2 = np.cross(J[:3, 1], a2)
        o1, o2 = p - v1, p - v2
        L1 = float(np.hypot(*(o2 - o1)[:2]))
        L2 = float(np.hypot(*v2[:2]))
        s1, s2 = float(np.sign(a1[2])), float(np.sign(a2[2]))
        phi1 = math.atan2(o2[1] - o1[1], o2[0] - o1[0])
        phi2 = math.atan2(v2[1], v2[0])
        return cls(o1[:2].copy(), L1, L2, s1, s2, phi1 - s1 * q[0], (phi2 - phi1) - s2 * q[1])


ARMS = {"ur5e": analytic_ur, "panda": analytic_panda, "iiwa7": analytic_iiwa, "iiwa14": analytic_iiwa}
"""The arms with a closed form, by robot name: the module whose ``geometry(kin)`` checks and packs it."""


def planar2_supported(kin) -> tuple[bool, str]:
    """(True, "") for a 2-joint arm with both hinges about world z and an x-y position task."""
    if kin.dof != 2 or tuple(kin.task_rows) != (0, 1):
        return False, (f"closed form only for 2-link planar arms (2 joints, x-y task) and for "
                       f"{', '.join(ARMS)}; {kin.robot.name} has {kin.dof} joints and task rows "
                       f"{tuple(kin.task_rows)}")
    J = kin.jacobian(kin.home)
    if not (np.allclose(np.abs(J[5]), 1.0, atol=1e-9) and np.allclose(J[3:5], 0.0, atol=1e-9)):
        return False, f"closed form only for 2-link planar arms; the joints of {kin.robot.name} are not both about z"
    return True, ""


@dataclass(frozen=True)
class Arm:
    """A robot with a closed form: its name in :data:`ARMS`, its packed geometry G with the joint
    limits lo, hi (dof,) [rad] appended (see :mod:`solvers._analytickernel`), and the kernels' code
    of the arm."""

    name: str
    G: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    dof: int
    kind: int


_ARMS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_KINDS = {"ur5e": _ak.ARM_UR, "panda": _ak.ARM_PANDA, "iiwa7": _ak.ARM_IIWA, "iiwa14": _ak.ARM_IIWA}


def arm_of(kin) -> tuple[Arm | None, str]:
    """(the arm, "") when ``kin``'s robot is named in :data:`ARMS` and its geometry matches that
    closed form; else (None, why not). Read once per kinematics object."""
    got = _ARMS.get(kin)
    if got is None:
        name = kin.robot.name
        if name not in ARMS:
            return None, f"no closed form for {name}"  # not kept: the planar arms' solve looks here first
        else:
            G, why = ARMS[name].geometry(kin)
            if G is None:
                got = (None, why)
            else:
                lo = np.array(kin.joint_limits[:, 0], dtype=float)
                hi = np.array(kin.joint_limits[:, 1], dtype=float)
                full = np.concatenate((G, lo, hi))
                for a in (lo, hi, full):
                    a.setflags(write=False)
                got = (Arm(name, full, lo, hi, kin.dof, _KINDS[name]), "")
        _ARMS[kin] = got
    return got


_COUNTS = tuple(f"{m} solution(s)" for m in range(65))
_F64 = np.dtype(np.float64)
_UNIT_STRIDE = (8,)  # a contiguous float64 vector


def _dead_ref():
    return None


def _angle_or_none(x) -> bool:
    return x is None or (isinstance(x, (int, float, np.floating)) and not isinstance(x, bool) and math.isfinite(x))


def _count(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 0


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    a = math.fmod(a + math.pi, FULL_TURN)
    if a <= 0.0:
        a += FULL_TURN
    return a - math.pi


@register
class Analytic(Solver):
    """Closed-form inverse kinematics: the 2-link planar arm, and every solution of a pose for the
    UR5e, the Panda (q7 given) and the iiwa (arm angle given).

    **2-link planar arm**, by the cosine rule (the lecture notes' derivation). With the target (X, Y)
    relative to the base joint and r^2 = X^2 + Y^2:

        theta2_int = acos((L1^2 + L2^2 - X^2 - Y^2) / (2 L1 L2))    (the interior angle at the elbow),
        q2 = +-(pi - theta2_int)                                  (the two elbows),
        theta_T = atan2(Y, X)                                      (the notes' acos(X / r), with its quadrant),
        alpha = acos((L1^2 + r^2 - L2^2) / (2 L1 r)),
        q1 = theta_T -+ alpha                                      (minus for the positive elbow),

    corrected for the arm's joint offsets and axis signs (:class:`PlanarGeometry`). There are 2
    solutions inside the annulus |L1 - L2| < r < L1 + L2, 1 on its boundary (to
    BOUNDARY_RTOL), 0 outside; an out-of-reach target gets status "unreachable" with the arm
    stretched toward it (folded toward it inside the inner circle). ``elbow`` picks which
    solution :meth:`solve` returns: the one closest to q0 (default) or the positive/negative q2
    elbow. With ``limits="clamp"`` (default) solutions outside the joint limits are dropped
    (a joint that spans a full turn is first shifted by 2 pi into range); when none is left the
    status is "unreachable".

    **Arms** (:data:`ARMS`; :meth:`supports` checks the model's geometry): ``ur5e`` up to 8
    solutions of a pose (:mod:`solvers.analytic_ur`); ``panda`` up to 8 with joint 7 at ``q7``
    (default: the start's q7), or with ``q7_samples`` > 0 the family found at that many values of q7
    over its range (:mod:`solvers.analytic_panda`); ``iiwa7`` and ``iiwa14`` up to 8 at arm angle ``psi``
    (default: the start's arm angle, :func:`solvers.analytic_iiwa.arm_angle`), or with
    ``psi_samples`` > 0 the family over that many arm angles in [-pi, pi)
    (:mod:`solvers.analytic_iiwa`). Each joint of a solution is given in the representative
    (angle + 2 pi k) nearest to the start; with ``limits="clamp"`` the one within the limits, and
    a solution with no such representative is dropped (so solutions that differ by whole turns are
    one). ``result.solutions`` (k, dof) holds them, nearest to the start (in joint distance) first,
    and ``result.q`` is the first; ``elbow`` does not apply. Statuses:

    * "converged": at least one solution; the message gives the count, and notes a singular pose,
      where a joint is free (a continuum of solutions) and keeps its start value;
    * "unreachable": no solution ("target out of reach", for the Panda "... with q7 = x rad"), or
      none within the limits ("n solution(s), none within the joint limits"); on the arms there is then no
      answer (``answered`` False: q is the start, the errors NaN), on the planar arms q is the arm
      stretched (or folded) toward the target;
    * "singular": the nearest solution misses the tolerances (the closed form lost accuracy at a
      singularity); q is that solution;
    * "timeout": the deadline had passed before the solve.

    Errors are measured with the kernels' product-of-exponentials FK, which :meth:`supports`
    checked against MuJoCo's. The kernels are compiled with numba where available (``backend``
    "auto" or "numba"), else, or with ``backend="python"``, interpreted from the same source.
    """

    name = "analytic"
    kernels = ("analytic",)
    description = ("closed forms: 2-link planar arm (cosine rule); every solution of a pose for ur5e, panda "
                   "(q7 given or swept), iiwa7 and iiwa14 (arm angle given or swept)")
    family = "analytic"
    PARAMS = {
        "elbow": Param("closest", one_of(*ELBOWS), " or ".join(ELBOWS),
                       "planar arm: which of the two solutions to return"),
        "limits": limits_param("clamp", "drop solutions outside the limits", modes=("clamp", "ignore")),
        "q7": Param(None, _angle_or_none, "None (the start's q7) or a finite angle [rad]",
                    "panda: the value of joint 7"),
        "q7_samples": Param(0, _count, "an integer >= 0",
                            "panda: solve at this many values of q7 over its range (0: q7 alone)"),
        "psi": Param(None, _angle_or_none, "None (the start's arm angle) or a finite angle [rad]",
                     "iiwa7, iiwa14: the arm angle"),
        "psi_samples": Param(0, _count, "an integer >= 0",
                             "iiwa7, iiwa14: solve at this many arm angles over [-pi, pi) (0: psi alone)"),
        "backend": Param("auto", one_of("auto", "numba", "python"), "auto or numba or python",
                         "arms: compiled kernels (auto: numba when available) or the interpreted fallback"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        self.limit_mode = resolve(self.limits)
        if self.backend == "numba" and _ak.PURE:
            raise InputError("solver 'analytic': backend 'numba' requested but numba is not available "
                             "(pip install numba, and unset IKBENCH_NO_NUMBA)")
        self._K = kernels("python" if self.backend == "python" else "auto")
        self._ready = (False, False)  # solve's and solutions' kernels compiled (or loaded) on first use
        self._clamp = self.limits == "clamp"
        self._cfgs: dict[int, np.ndarray] = {}
        self._rows: dict[int, int] = {}  # rows of the solution buffer, per arm: 8 per sampled value
        self._last_arm = (_dead_ref, None)

    def supports(self, kin):
        if kin.robot.name in ARMS:
            arm, why = arm_of(kin)
            return arm is not None, why
        return planar2_supported(kin)

    def solution_family(self, kin):
        """("pose",) on the UR5e, ("joint", 6) on the Panda (solutions at q7), ("arm_angle",) on the iiwa,
        ("sampled",) for a sweep; None on the planar arm, whose solve returns one answer (see
        :meth:`solvers.base.Solver.solution_family`)."""
        name = kin.robot.name
        if name == "panda":
            return ("sampled",) if self.q7_samples else ("joint", 6)
        if name in ("iiwa7", "iiwa14"):
            return ("sampled",) if self.psi_samples else ("arm_angle",)
        return ("pose",) if name in ARMS else None  # the planar arm's solve returns one answer

    def solutions(self, kin, target, q0=None) -> np.ndarray:
        """Every closed-form solution of ``target``, (k, dof) [rad], in one call: what a user who wants
        the whole solution set calls (:meth:`solve` wraps the same kernel in an IKResult with statuses
        and errors).

        Arms: the solutions :meth:`solve` returns from q0 (default: home), nearest q0 first, within the
        limits unless ``limits="ignore"``; none (k = 0) for an unreachable target. Planar arm: 0, 1 or 2
        solutions, each joint in (-pi, pi], for the target's x, y, before the limits."""
        arm = self._arm_for(kin)
        if arm is None:
            sols, _ = self._solve_geometry(PlanarGeometry.of(kin), target.p, None)
            return np.array(sols, dtype=float).reshape(len(sols), kin.dof)
        if not self._ready[1]:
            self._K.ready(("solutions",))
            self._ready = (self._ready[0], True)
        cfg = self._cfg(arm)
        out = np.empty((self._rows[arm.kind], arm.dof))
        if q0 is None:
            q0 = kin.home
        elif type(q0) is not np.ndarray or q0.dtype is not _F64 or q0.strides != _UNIT_STRIDE:
            q0 = np.array(q0, dtype=float)  # the kernel takes a contiguous float64 q0, which it only reads
        m = self._K.solutions(arm.G, target.p, target.R, q0, cfg, out)
        if m < 0:
            raise InputError(f"q0 must be finite, got {np.asarray(q0).tolist()}")
        return out[:m]

    def _arm_for(self, kin) -> Arm | None:
        """The closed form of an arm named in :data:`ARMS` (InputError when its geometry does not match);
        None for the planar arms. The last kinematics asked about is remembered."""
        last = self._last_arm
        if last[0]() is kin:
            return last[1]
        if kin.robot.name not in ARMS:
            return None
        arm, why = arm_of(kin)
        if arm is None:
            raise InputError(f"solver 'analytic' does not apply to {kin.robot.name}: {why}")
        self._last_arm = (weakref.ref(kin), arm)
        return arm

    def _solve_geometry(self, g: PlanarGeometry, p, q0) -> tuple[list[np.ndarray], np.ndarray]:
        """(solutions, the nearest configuration when there is none)."""
        X, Y = float(p[0] - g.base[0]), float(p[1] - g.base[1])
        L1, L2 = g.L1, g.L2
        r = math.hypot(X, Y)
        tol = BOUNDARY_RTOL * (L1 + L2)
        thT = math.atan2(Y, X)

        def joint(phi1: float, rel: float) -> np.ndarray:
            return np.array((_wrap((phi1 - g.c1) * g.s1), _wrap((rel - g.c2) * g.s2)))

        outer, inner = L1 + L2, abs(L1 - L2)
        if r > outer + tol:
            return [], joint(thT, 0.0)
        if r < inner - tol:
            return [], joint(thT if L1 >= L2 else thT + math.pi, math.pi)
        if r <= tol:  # L1 = L2 and the target at the base: a circle of solutions; keep q1
            q1 = 0.0 if q0 is None else float(q0[0])
            return [np.array((q1, _wrap((math.pi - g.c2) * g.s2)))], None
        if abs(r - outer) <= tol:
            return [joint(thT, 0.0)], None
        if abs(r - inner) <= tol:
            return [joint(thT if L1 >= L2 else thT + math.pi, math.pi)], None
        c2 = (L1 * L1 + L2 * L2 - X * X - Y * Y) / (2.0 * L1 * L2)
        theta2_int = math.acos(min(1.0, max(-1.0, c2)))
        beta = math.pi - theta2_int
        ca = (L1 * L1 + r * r - L2 * L2) / (2.0 * L1 * r)
        alpha = math.acos(min(1.0, max(-1.0, ca)))
        return [joint(thT - alpha, beta), joint(thT + alpha, -beta)], None

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        arm = self._arm_for(kin)
        if arm is not None:
            return self._solve_arm(arm, kin, target, q0, tol_pos, tol_rot, record, deadline_ns)
        q0 = np.array(q0, dtype=float)
        limits = self.limit_mode.bind(kin)
        limits.clip_start(q0)
        e0 = pose_errors(kin, target, q0)
        if deadline_ns is not None and time.perf_counter_ns() > deadline_ns:
            return self._result(q0, 0, e0, None, "timeout", "per-solve time budget exceeded", record, tol_pos, tol_rot)
        sols, nearest = self._solve_geometry(PlanarGeometry.of(kin), target.p, q0)
        count = len(sols)
        kept = limits.admit(sols)
        if not kept:
            q = nearest if nearest is not None else min(sols, key=lambda s: float(np.sum((s - q0) ** 2)))
            q = limits.clipped(q)
            why = "target out of reach" if count == 0 else f"{count} solution(s), none within the joint limits"
            e = pose_errors(kin, target, q)
            return self._result(q, 1, e0, e, "unreachable", why, record, tol_pos, tol_rot, q0)
        if self.elbow == "closest" or len(kept) == 1:
            q = min(kept, key=lambda s: float(np.sum((s - q0) ** 2)))
        else:
            want = 1.0 if self.elbow == "positive" else -1.0
            q = max(kept, key=lambda s: want * s[1])
        e = pose_errors(kin, target, q)
        if e[0] <= tol_pos and e[1] <= tol_rot:
            return self._result(q, 1, e0, e, "converged", f"{count} solution(s)", record, tol_pos, tol_rot, q0)
        return self._result(q, 1, e0, e, "unreachable", f"{count} solution(s) in x, y, but the target is off the "
                            "arm's plane", record, tol_pos, tol_rot, q0)

    def _cfg(self, arm: Arm) -> np.ndarray:
        cfg = self._cfgs.get(arm.kind)
        if cfg is None:
            cfg = np.zeros(_ak.NCFG)
            cfg[_ak.C_ARM] = arm.kind
            cfg[_ak.C_CLAMP] = 1.0 if self._clamp else 0.0
            value, samples = {_ak.ARM_PANDA: (self.q7, self.q7_samples),
                              _ak.ARM_IIWA: (self.psi, self.psi_samples)}.get(arm.kind, (None, 0))
            cfg[_ak.C_VALUE] = math.nan if value is None else float(value)
            cfg[_ak.C_SAMPLES] = samples
            cfg.setflags(write=False)
            self._cfgs[arm.kind] = cfg
            self._rows[arm.kind] = 8 * max(1, samples)
        return cfg

    def _solve_arm(self, arm: Arm, kin, target, q0, tol_pos, tol_rot, record, deadline_ns) -> IKResult:
        # one compiled call of a few microseconds: the wrapper keeps to what the call needs
        q0 = q0.copy() if type(q0) is np.ndarray and q0.dtype is _F64 else np.array(q0, dtype=float)
        if q0.shape != (arm.dof,):
            raise InputError(f"q0 must have shape ({arm.dof},), got {q0.shape}")
        if deadline_ns is not None and time.perf_counter_ns() > deadline_ns:
            if self._clamp:
                np.clip(q0, arm.lo, arm.hi, out=q0)
            e0 = pose_errors(kin, target, q0)
            return self._result(q0, 0, e0, None, "timeout", "per-solve time budget exceeded", record, tol_pos, tol_rot)
        if not self._ready[0]:
            self._K.ready(("solve_arm",))
            self._ready = (True, self._ready[1])
        cfg = self._cfgs.get(arm.kind)
        if cfg is None:
            cfg = self._cfg(arm)
        out = np.empty((self._rows[arm.kind], arm.dof))
        info = np.empty((3, 3))
        m = self._K.solve_arm(arm.G, target.p, target.R, q0, cfg, out, info)  # clips q0 in place
        if m < 0:
            raise InputError(f"q0 must be finite, got {q0.tolist()}")
        (pe0, re0, _), (pe, re, _), (nraw, flags, value) = info.tolist()
        hist = info[:2] if record else None
        if m == 0:
            where = self._where(arm, value, int(cfg[_ak.C_SAMPLES]))
            why = (f"target out of reach{where}" if nraw == 0
                   else f"{int(nraw)} solution(s){where}, none within the joint limits")
            return IKResult.of(q0, False, 1, math.nan, math.nan, "unreachable", hist, 0, why, None, False)
        sols = out[:m]
        why = _COUNTS[m] if m < len(_COUNTS) else f"{m} solution(s)"
        if int(flags) & _ak.F_FREE:
            why += "; singular: a free joint kept its start value"
        if pe <= tol_pos and re <= tol_rot:
            return IKResult.of(sols[0].copy(), True, 1, pe, re, "converged", hist, 0, why, sols)
        return IKResult.of(sols[0].copy(), False, 1, pe, re, "singular", hist, 0,
                           why + "; the nearest misses the tolerances", sols)

    @staticmethod
    def _where(arm: Arm, value: float, samples: int) -> str:
        if arm.kind == _ak.ARM_PANDA:
            return f" with q7 = {value:.6g} rad" if samples == 0 else f" at {samples} values of q7"
        if arm.kind == _ak.ARM_IIWA:
            return f" at arm angle {value:.6g} rad" if samples == 0 else f" at {samples} arm angles"
        return ""

    @staticmethod
    def _result(q, iterations, e0, e, status, message, record, tol_pos, tol_rot, q0=None, solutions=None):
        hist = None
        if record:
            hist = np.zeros((iterations + 1, 3))
            hist[0, :2] = e0
            if iterations:
                hist[0, 2] = float(np.linalg.norm(q - q0))
                hist[1, :2] = e
        pe, re = e if e is not None else e0
        return IKResult(q=np.array(q, dtype=float), success=status == "converged", iterations=iterations,
                        pos_err=pe, rot_err=re, status=status, history=hist, message=message,
                        solutions=solutions)
