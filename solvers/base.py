"""The solver interface, the result type, parameter validation and the registry.

A solver is a small class. Differential methods (:class:`DifferentialSolver`) write only
``step(J, e, q) -> dq``; the one loop here owns the error twist, the step-size limit, joint
limits, convergence, history and the iteration cap.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

import numpy as np

from robots.errors import InputError, UnknownNameError
from robots.spatial import Pose, so3_log

STATUSES = ("converged", "max_iters", "singular", "unreachable", "error", "timeout")
LIMIT_MODES = ("clamp", "ignore", "wrap")
FULL_TURN = 2.0 * math.pi


@dataclass(frozen=True)
class IKResult:
    """The outcome of one solve. Frozen and flat: every field maps to a CSV column.

    Attributes:
        q: the returned configuration (dof,) [rad]; always finite.
        success: the solver's own verdict (the harness re-checks it with MuJoCo FK).
        iterations: iterations taken (joint steps applied).
        pos_err: final position error [m].
        rot_err: final rotation error [rad]; 0 for position-only robots.
        status: one of ``STATUSES``.
        history: (iterations + 1, 3) per-iteration pos_err [m], rot_err [rad], |dq| [rad]
            (|dq| of the step taken after that error was measured; 0 on the last row); or None.
        restarts: restarts used (0 for a single run).
        message: a human-readable note (error text, why it stopped).
    """

    q: np.ndarray
    success: bool
    iterations: int
    pos_err: float
    rot_err: float
    status: str
    history: np.ndarray | None = None
    restarts: int = 0
    message: str = ""

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r} not in {STATUSES}")

    @property
    def max_dq_norm(self) -> float:
        """The largest joint step |dq| [rad] taken in the solve (0 without history)."""
        if self.history is None or len(self.history) == 0:
            return 0.0
        return float(np.max(self.history[:, 2]))


@dataclass(frozen=True)
class BatchResult:
    """The outcomes of B solves as arrays, one row per target; ``batch[i]`` is the i-th IKResult.

    Attributes:
        q: (B, dof) returned configurations [rad].
        success: (B,) the solver's own verdicts (the harness re-checks them with MuJoCo FK).
        iterations, restarts: (B,) int.
        pos_err, rot_err: (B,) final errors [m], [rad].
        status: (B,) entries of ``STATUSES``.
        time_s: wall time of the whole batch [s].
    """

    q: np.ndarray
    success: np.ndarray
    iterations: np.ndarray
    pos_err: np.ndarray
    rot_err: np.ndarray
    status: np.ndarray
    restarts: np.ndarray
    time_s: float = 0.0

    def __len__(self) -> int:
        return len(self.success)

    def __getitem__(self, i: int) -> IKResult:
        return IKResult(q=self.q[i].copy(), success=bool(self.success[i]), iterations=int(self.iterations[i]),
                        pos_err=float(self.pos_err[i]), rot_err=float(self.rot_err[i]), status=str(self.status[i]),
                        restarts=int(self.restarts[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    @classmethod
    def from_results(cls, results, time_s: float = 0.0, dof: int | None = None) -> "BatchResult":
        """Stack a list of IKResult (``dof`` shapes q when the list is empty)."""
        q = (np.array([r.q for r in results], dtype=float) if results
             else np.zeros((0, 0 if dof is None else dof)))
        return cls(q=q,
                   success=np.array([r.success for r in results], dtype=bool),
                   iterations=np.array([r.iterations for r in results], dtype=np.int64),
                   pos_err=np.array([r.pos_err for r in results], dtype=float),
                   rot_err=np.array([r.rot_err for r in results], dtype=float),
                   status=np.array([r.status for r in results], dtype=object),
                   restarts=np.array([r.restarts for r in results], dtype=np.int64), time_s=time_s)


def stack_targets(targets) -> tuple[np.ndarray, np.ndarray]:
    """Targets as new arrays (P (B, 3) [m], R (B, 3, 3)) from a sequence of Pose or a (P, R) pair of arrays."""
    if isinstance(targets, tuple) and len(targets) == 2 and not isinstance(targets[0], Pose):
        P = np.array(targets[0], dtype=float, order="C")  # copies: callers' arrays are never touched
        R = np.array(targets[1], dtype=float, order="C")
    else:
        targets = list(targets)
        if not all(isinstance(t, Pose) for t in targets):
            raise InputError("targets must be a sequence of robots.Pose or a (P (B, 3), R (B, 3, 3)) pair")
        P = np.array([t.p for t in targets], dtype=float).reshape(len(targets), 3)
        R = np.array([t.R for t in targets], dtype=float).reshape(len(targets), 3, 3)
    if P.ndim != 2 or P.shape[1] != 3 or R.shape != (P.shape[0], 3, 3):
        raise InputError(f"targets must be P (B, 3) and R (B, 3, 3), got {P.shape} and {R.shape}")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(R))):
        raise InputError("targets must be finite")
    return P, R


class SingularStep(Exception):
    """Raised by a ``step`` when the Jacobian is singular and the method cannot go on."""


@dataclass(frozen=True)
class Param:
    """A solver parameter: default, a validity check, and the valid range in words."""

    default: Any
    check: Callable[[Any], bool]
    valid: str
    doc: str = ""


def positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def nonnegative(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0


def positive_or_inf(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and not math.isnan(x) and x > 0


def positive_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x > 0


def one_of(*choices):
    return lambda x: x in choices


REGISTRY: dict[str, type["Solver"]] = {}


def register(cls: type["Solver"]) -> type["Solver"]:
    """Class decorator: add a solver class to the registry under ``cls.name``."""
    if cls.name in REGISTRY:
        raise RuntimeError(f"solver {cls.name!r} registered twice")
    REGISTRY[cls.name] = cls
    return cls


class Solver:
    """Base of every IK solver.

    Subclasses set ``name``, ``description``, ``family`` and ``PARAMS``, and implement
    :meth:`solve` (or, for differential methods, ``step``).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    family: ClassVar[str] = ""
    PARAMS: ClassVar[dict[str, Param]] = {}
    peer: ClassVar[bool] = False

    def __init__(self, **params):
        spec = self.param_spec()
        unknown = set(params) - set(spec)
        if unknown:
            bad = sorted(unknown)[0]
            raise UnknownNameError(f"parameter of solver {self.name!r}:", bad, spec)
        values = {}
        for key, p in spec.items():
            v = params.get(key, p.default)
            if key in params and not p.check(v):
                raise InputError(f"solver {self.name!r}: {key}={v!r} is invalid; valid: {p.valid}")
            values[key] = v
        self.params = values
        for key, v in values.items():
            setattr(self, key, v)
        self.validate()

    @classmethod
    def param_spec(cls) -> dict[str, Param]:
        spec: dict[str, Param] = {}
        for klass in reversed(cls.__mro__):
            spec.update(getattr(klass, "PARAMS", {}) or {})
        return spec

    def validate(self) -> None:
        """Cross-parameter checks; raise InputError. Called once at construction."""

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """(True, "") when the solver can run here; else (False, how to make it available)."""
        return True, ""

    def supports(self, kin) -> tuple[bool, str]:
        """(True, "") when the solver applies to this robot; else (False, why not)."""
        return True, ""

    def solve(self, kin, target: Pose, q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
              max_iters: int = 200, *, seed: int | None = None, record: bool = True,
              deadline_ns: int | None = None) -> IKResult:
        raise NotImplementedError

    def solve_batch(self, kin, targets, Q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
                    max_iters: int = 200, *, seed: int | None = None,
                    deadline_ns: int | None = None) -> BatchResult:
        """B solves: targets (B Poses, or a (P (B, 3), R (B, 3, 3)) pair) from Q0 (B, dof).

        Solve b is ``solve(kin, targets[b], Q0[b], ..., seed=seed + b, record=False)``, or
        ``seed=seed[b]`` when ``seed`` is a sequence of B integers (one per target, as the harness
        passes each trial's own seed); compiled solvers override this with one call over every core.
        """
        P, R = stack_targets(targets)
        Q0 = np.asarray(Q0, dtype=float)
        B = P.shape[0]
        if Q0.ndim != 2 or Q0.shape[0] != B:
            raise InputError(f"Q0 must have shape ({B}, dof), got {Q0.shape}")
        if seed is None or isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [None if seed is None else int(seed) + b for b in range(B)]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != B:
                raise InputError(f"seed must be an integer, None or {B} integers, got {len(seeds)}")
        t0 = time.perf_counter_ns()
        results = [self.solve(kin, Pose(P[b], R[b]), Q0[b], tol_pos, tol_rot, max_iters,
                              seed=seeds[b], record=False, deadline_ns=deadline_ns)
                   for b in range(B)]
        return BatchResult.from_results(results, (time.perf_counter_ns() - t0) * 1e-9, Q0.shape[1])

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"


def error_twist(p_target, R_target, p, R, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (6,) with the error twist: position p_t - p [m], rotation log(R_t R^T) [rad]."""
    out[:3] = p_target - p
    out[3:] = so3_log(R_target @ R.T)
    return out


def full_turn_hinges(kin) -> np.ndarray | None:
    """Indices of the hinges whose range spans at least a full turn (2 pi, to 1e-9 [rad]); None if none."""
    lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
    idx = [l.qindex for l in kin.robot.chain().links
           if l.joint == "hinge" and hi[l.qindex] - lo[l.qindex] >= FULL_TURN - 1e-9]
    return np.array(idx, dtype=np.intp) if idx else None


def wrap_turns(q: np.ndarray, lo: np.ndarray, hi: np.ndarray, turns: np.ndarray) -> None:
    """In place: each hinge in ``turns`` that lies outside its range moves back by whole turns of 2 pi."""
    qt = q[turns]
    over = np.ceil(np.maximum(qt - hi[turns], 0.0) / FULL_TURN)
    under = np.ceil(np.maximum(lo[turns] - qt, 0.0) / FULL_TURN)
    q[turns] = qt + (under - over) * FULL_TURN


class DifferentialSolver(Solver):
    """A method that maps the Jacobian and the error twist to a joint step.

    The shared loop, per iteration: FK and Jacobian at q; the error twist e (6,) restricted
    to the task rows; convergence test (pos_err <= tol_pos AND rot_err <= tol_rot, rotation
    ignored for position-only robots); dq = step(J, e, q); a non-finite dq ends the solve with
    status "error" keeping the last finite q; dq is scaled to |dq| <= max_step; q += dq, then
    clamped to the joint limits (``limits="clamp"``) or not (``limits="ignore"``); ``limits="wrap"``
    first moves a hinge whose range spans a full turn back into range by whole turns (q and
    q +- 2 pi are the same pose), then clamps.
    """

    family = "differential"
    PARAMS = {
        "max_step": Param(1.0, positive_or_inf, "> 0 (inf to disable)", "largest |dq| per iteration [rad]"),
        "limits": Param("clamp", one_of(*LIMIT_MODES), " or ".join(LIMIT_MODES), "joint-limit handling"),
    }

    def reset(self, kin, target: Pose, q0: np.ndarray) -> None:
        """Per-solve setup (buffers sized to the robot); called before the loop."""

    def step(self, J: np.ndarray, e: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Joint step dq (dof,) from the task Jacobian J (m, dof) and task error e (m,)."""
        raise NotImplementedError

    def jacobian_for(self, J6: np.ndarray, e6: np.ndarray) -> np.ndarray:
        """The Jacobian the step uses; the alternative Jacobian overrides this."""
        return J6

    def solve(self, kin, target: Pose, q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
              max_iters: int = 200, *, seed: int | None = None, record: bool = True,
              deadline_ns: int | None = None) -> IKResult:
        rows = list(kin.task_rows)
        full = len(rows) == 6
        position_only = kin.position_only
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        clamp = self.limits != "ignore"
        turns = full_turn_hinges(kin) if self.limits == "wrap" else None
        q = np.array(q0, dtype=float)
        if clamp:
            np.clip(q, lo, hi, out=q)
        pt, Rt = target.p, target.R
        e6 = np.zeros(6)
        hist = np.zeros((max_iters + 1, 3)) if record else None
        self.reset(kin, target, q)
        max_step = self.max_step
        status, message, it = "max_iters", "", 0
        pos_err = rot_err = math.inf
        while True:
            p, R, J6 = kin.fk_jacobian(q)
            e6[:3] = pt - p
            if position_only:
                e6[3:] = 0.0
                rot_err = 0.0
            else:
                e6[3:] = so3_log(Rt @ R.T)
                rot_err = math.sqrt(e6[3] * e6[3] + e6[4] * e6[4] + e6[5] * e6[5])
            pos_err = math.sqrt(e6[0] * e6[0] + e6[1] * e6[1] + e6[2] * e6[2])
            if record:
                hist[it, 0] = pos_err
                hist[it, 1] = rot_err
            if pos_err <= tol_pos and rot_err <= tol_rot:
                status = "converged"
                break
            if it >= max_iters:
                break
            if deadline_ns is not None and time.perf_counter_ns() > deadline_ns:
                status, message = "timeout", "per-solve time budget exceeded"
                break
            J = self.jacobian_for(J6, e6)
            if full:
                Jt, et = J, e6
            else:
                Jt, et = J[rows], e6[rows]
            try:
                dq = self.step(Jt, et, q)
            except SingularStep as exc:
                status, message = "singular", str(exc)
                break
            except np.linalg.LinAlgError as exc:
                status, message = "singular", f"linear solve failed: {exc}"
                break
            n = float(np.sqrt(dq @ dq))
            if not math.isfinite(n):
                status, message = "error", "step produced a non-finite dq; kept the last finite q"
                break
            if n > max_step:
                dq = dq * (max_step / n)
                n = max_step
            if record:
                hist[it, 2] = n
            q += dq
            if turns is not None:
                wrap_turns(q, lo, hi, turns)
            if clamp:
                np.clip(q, lo, hi, out=q)
            it += 1
        return IKResult(
            q=q.copy(), success=status == "converged", iterations=it, pos_err=pos_err, rot_err=rot_err,
            status=status, history=hist[: it + 1].copy() if record else None, message=message)
