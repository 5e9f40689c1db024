"""The iteration loop the iterative solvers share, and the differential solver built on it.

:class:`Progress` is one solve's bookkeeping: the error twist at each iterate, the convergence
test, the history, the iteration cap and the deadline. :class:`DifferentialSolver` runs it with a
``step(J, e, q)``; CCD (:mod:`solvers.ccd`) and the QP peers' loop
(:func:`solvers.peers._common.integrate_qp`) run it with their own moves.
"""

from __future__ import annotations

import math
import time

import numpy as np

from robots.spatial import Pose, log_of_product, pose_error

from .base import IKResult, Param, SingularStep, Solver, positive_or_inf
from .limits import Limits, limits_param, resolve


def error_twist(p_target, R_target, p, R, out: np.ndarray, position_only: bool = False) -> np.ndarray:
    """Fill ``out`` (6,) with the error twist: position p_t - p [m], rotation log(R_t R^T) [rad]
    (zero for a position-only task)."""
    np.subtract(p_target, p, out=out[:3])
    if position_only:
        out[3:] = 0.0
    else:
        out[3:] = log_of_product(R_target, R)
    return out


def pose_errors(kin, target: Pose, q) -> tuple[float, float]:
    """Position error [m] and rotation error [rad] of q against the target, by MuJoCo FK
    (:func:`robots.spatial.pose_error`; the rotation error is 0 for position-only robots)."""
    p, R = kin.fk(q)
    pos, rot = pose_error(target.p, target.R, p, R)
    return pos, 0.0 if kin.position_only else rot


NORMS = ("sum", "dot")


class Progress:
    """One iterative solve's bookkeeping, from the first iterate to the IKResult.

    Per iterate, :meth:`measure` at the pose (p, R) fills the error twist ``e6`` (6,), ``pos_err`` and
    ``rot_err`` and the history row, and tells whether the solve ends there: converged (pos_err <= tol_pos
    and rot_err <= tol_rot, the rotation ignored for position-only robots), the iteration cap reached
    (status "max_iters"), or the deadline passed (status "timeout"). Otherwise the caller moves and calls
    :meth:`stepped` with |dq|, or :meth:`stop` with the status that ends the solve; :meth:`result` is the
    IKResult.

    ``norm`` is how the error norms are summed: ``"sum"`` as v0^2 + v1^2 + v2^2 in that order (as
    :func:`robots.spatial.rotation_angle` does), ``"dot"`` by numpy's dot, whose BLAS kernel fuses
    multiply-adds and so may differ from it in the last bit. The differential loop measures with
    ``"sum"``, CCD and the QP peers' loop with ``"dot"``.
    """

    __slots__ = ("pt", "Rt", "position_only", "tol_pos", "tol_rot", "max_iters", "deadline_ns", "dot", "e6",
                 "_ep", "_er", "hist", "it", "status", "message", "pos_err", "rot_err", "raw", "qs")

    def __init__(self, target: Pose, position_only: bool, tol_pos: float, tol_rot: float, max_iters: int,
                 record: bool, deadline_ns: int | None, norm: str = "sum", dof: int = 0):
        if norm not in NORMS:
            raise ValueError(f"norm {norm!r} not in {NORMS}")
        self.pt, self.Rt = target.p, target.R
        self.position_only = position_only
        self.tol_pos, self.tol_rot = tol_pos, tol_rot
        self.max_iters = max_iters
        self.deadline_ns = deadline_ns
        self.dot = norm == "dot"
        self.e6 = np.zeros(6)
        self._ep, self._er = self.e6[:3], self.e6[3:]
        self.hist = np.zeros((max_iters + 1, 3)) if record else None
        self.qs = np.empty((max_iters + 1, dof)) if record and dof else None  # the iterates, when given
        self.raw = 0.0  # the largest step asked for, before any cap
        self.it = 0
        self.status, self.message = "max_iters", ""
        self.pos_err = self.rot_err = math.inf

    def measure(self, p, R, q=None) -> bool:
        """Measure the iterate q at pose (p, R); True when the solve ends at it."""
        if self.qs is not None and q is not None:
            self.qs[self.it] = q
        e = error_twist(self.pt, self.Rt, p, R, self.e6, self.position_only)
        if self.dot:
            ep, er = self._ep, self._er
            pos = math.sqrt(float(ep @ ep))
            rot = 0.0 if self.position_only else math.sqrt(float(er @ er))
        else:
            pos = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            rot = 0.0 if self.position_only else math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
        self.pos_err, self.rot_err = pos, rot
        it = self.it
        if self.hist is not None:
            self.hist[it, 0] = pos
            self.hist[it, 1] = rot
        if pos <= self.tol_pos and rot <= self.tol_rot:
            self.status = "converged"
            return True
        if it >= self.max_iters:
            return True
        if self.deadline_ns is not None and time.perf_counter_ns() > self.deadline_ns:
            self.status, self.message = "timeout", "per-solve time budget exceeded"
            return True
        return False

    def stepped(self, n: float, raw: float | None = None) -> None:
        """A step of norm n was taken from the iterate just measured; the method asked for one of norm
        ``raw`` before any cap (default n)."""
        if self.hist is not None:
            self.hist[self.it, 2] = n
        r = n if raw is None else raw
        if r > self.raw:
            self.raw = r
        self.it += 1

    def stop(self, status: str, message: str) -> None:
        """The solve ends at the iterate just measured, with this status."""
        self.status, self.message = status, message

    def history(self) -> np.ndarray | None:
        """(iterations + 1, 3) pos_err, rot_err, |dq| per iterate; None when not recorded."""
        return None if self.hist is None else self.hist[: self.it + 1].copy()

    def result(self, q: np.ndarray) -> IKResult:
        return IKResult(q=q.copy(), success=self.status == "converged", iterations=self.it, pos_err=self.pos_err,
                        rot_err=self.rot_err, status=self.status, history=self.history(), message=self.message,
                        max_dq_raw=self.raw,
                        iterates=None if self.qs is None else self.qs[: self.it + 1].copy())


class DifferentialSolver(Solver):
    """A method that maps the Jacobian and the error twist to a joint step.

    The shared loop, per iteration: FK and Jacobian at q; the error twist e (6,) restricted
    to the task rows; convergence test (pos_err <= tol_pos AND rot_err <= tol_rot, rotation
    ignored for position-only robots); dq = step(J, e, q); a non-finite dq ends the solve with
    status "error" keeping the last finite q; then :meth:`move`: dq is scaled to |dq| <= max_step,
    q += dq, then clamped to the joint limits (``limits="clamp"``) or not (``limits="ignore"``);
    ``limits="wrap"`` first moves a hinge whose range spans a full turn back into range by whole
    turns (q and q +- 2 pi are the same pose), then clamps (see :mod:`solvers.limits`).
    """

    family = "differential"
    PARAMS = {
        "max_step": Param(1.0, positive_or_inf, "> 0 (inf to disable)", "largest |dq| per iteration [rad]"),
        "limits": limits_param("clamp", "joint-limit handling"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        self.limit_mode = resolve(self.limits)
        self.limiter = None  # the limit mode bound to the robot being solved for (bind_limits)
        self._limits_kin = None

    def bind_limits(self, kin) -> Limits:
        """``limiter``: the limit mode bound to the robot of ``kin`` (bound again only for another kin)."""
        if self.limiter is None or self._limits_kin is not kin:
            self.limiter = self.limit_mode.bind(kin)
            self._limits_kin = kin
        return self.limiter

    def reset(self, kin, target: Pose, q0: np.ndarray) -> None:
        """Per-solve setup (buffers sized to the robot); called before the loop. A step that needs
        ``limiter`` binds it here (:meth:`bind_limits`): callers may drive ``step`` without the loop."""

    def step(self, J: np.ndarray, e: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Joint step dq (dof,) from the task Jacobian J (m, dof) and task error e (m,)."""
        raise NotImplementedError

    def jacobian_for(self, J6: np.ndarray, e6: np.ndarray) -> np.ndarray:
        """The Jacobian the step uses; the alternative Jacobian overrides this."""
        return J6

    def move(self, q: np.ndarray, dq: np.ndarray, out: np.ndarray) -> tuple[np.ndarray, float, float]:
        """The loop's move from q by dq: dq scaled to |dq| <= max_step, out = q + dq within the limits
        (``out`` may be ``q``). Returns (the step taken, its norm, the norm asked for); a non-finite dq
        is returned as it is, with its norm, and ``out`` is left alone."""
        raw = n = math.sqrt(float(dq @ dq))
        if not math.isfinite(n):
            return dq, n, raw
        if n > self.max_step:
            dq = dq * (self.max_step / n)
            n = self.max_step
        np.add(q, dq, out=out)
        self.limiter.apply(out)
        return dq, n, raw

    def solve(self, kin, target: Pose, q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
              max_iters: int = 200, *, seed: int | None = None, record: bool = True,
              deadline_ns: int | None = None) -> IKResult:
        rows = list(kin.task_rows)
        full = len(rows) == 6
        q = np.array(q0, dtype=float)
        self.bind_limits(kin).clip_start(q)
        run = Progress(target, kin.position_only, tol_pos, tol_rot, max_iters, record, deadline_ns, dof=q.size)
        e6 = run.e6
        self.reset(kin, target, q)
        while True:
            p, R, J6 = kin.fk_jacobian(q)
            if run.measure(p, R, q):
                break
            J = self.jacobian_for(J6, e6)
            if full:
                Jt, et = J, e6
            else:
                Jt, et = J[rows], e6[rows]
            try:
                dq = self.step(Jt, et, q)
            except SingularStep as exc:
                run.stop("singular", str(exc))
                break
            except np.linalg.LinAlgError as exc:
                run.stop("singular", f"linear solve failed: {exc}")
                break
            dq, n, raw = self.move(q, dq, q)
            if not math.isfinite(n):
                run.stop("error", "step produced a non-finite dq; kept the last finite q")
                break
            run.stepped(n, raw)
        return run.result(q)
