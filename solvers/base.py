"""The solver interface, the result type, parameter validation and the registry.

A solver is a small class. Differential methods (:class:`solvers.loop.DifferentialSolver`) write
only ``step(J, e, q) -> dq``; the one loop there owns the error twist, the step-size limit, joint
limits (:mod:`solvers.limits`), convergence, history and the iteration cap.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

from robots.errors import InputError, UnknownNameError
from robots.spatial import Pose

STATUSES = ("converged", "max_iters", "singular", "unreachable", "error", "timeout")
FAMILIES = ("analytic", "hybrid", "numerical", "differential", "peer")
"""What kind of solver each is, shown beside its name wherever its numbers are: ``analytic`` (a closed
form: every solution, no search), ``hybrid`` (a closed form polished by a numerical search),
``numerical`` (an iterative search of the project's own outside the differential loop), ``differential``
(the shared loop of :class:`solvers.loop.DifferentialSolver`: one Jacobian step per iteration) and
``peer`` (another library, through its adapter)."""
_new = object.__new__
_setattr = object.__setattr__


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
        restarts: restarts used (0 for a single run): the solve made ``restarts + 1`` searches.
        message: a human-readable note (error text, why it stopped).
        max_dq_raw: the largest joint step [rad] the method asked for, before any step cap;
            None where the method does not expose its raw steps.
        iterates: (iterations + 1, dof) the configurations the solve went through (recorded
            solves of the shared loop), or None.
        solutions: (k, dof) every solution a closed-form solver found, nearest to the start first
            (``q`` is the first); None for the other solvers. Not a CSV column.
        answered: False when the solver gives no answer of its own to report: a library that returns
            neither its last nor its best iterate when it fails (the Robotics Toolbox's ``ik_LM`` returns
            its next random restart point). ``q`` is then the start and the errors NaN, and the harness
            leaves the trial's answer and its errors empty rather than report the start as an answer.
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
    max_dq_raw: float | None = None
    iterates: np.ndarray | None = None
    solutions: np.ndarray | None = None
    answered: bool = True

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r} not in {STATUSES}")

    @classmethod
    def of(cls, q, success, iterations, pos_err, rot_err, status, history=None, restarts=0, message="",
           solutions=None, answered=True) -> "IKResult":
        """The result from fields a solver has already checked: ``status`` one of ``STATUSES``, plain
        Python scalars. Equal to the constructor's, at a third of its cost, which on a compiled
        solve of a few microseconds is a large share of what a caller waits for."""
        r = _new(cls)
        _setattr(r, "__dict__", {"q": q, "success": success, "iterations": iterations, "pos_err": pos_err,
                                 "rot_err": rot_err, "status": status, "history": history,
                                 "restarts": restarts, "message": message, "max_dq_raw": None,
                                 "iterates": None, "solutions": solutions, "answered": answered})
        return r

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
    """Class decorator: add a solver class to the registry under ``cls.name``, which the class must
    set itself (a subclass of a registered solver that kept its parent's name would replace it).

    Raises:
        TypeError: the class has no ``name`` of its own, the name is taken, or its ``family`` (its
            own or inherited) is not one of ``FAMILIES``.
    """
    where = f"{cls.__module__}.{cls.__qualname__}"
    if not (isinstance(cls.__dict__.get("name"), str) and cls.__dict__["name"]):
        inherited = f" (it inherits {cls.name!r})" if cls.name else ""
        raise TypeError(f"solver class {where} has no name of its own{inherited}; set name = \"...\" in the class")
    if cls.family not in FAMILIES:
        raise TypeError(f"solver class {where} has family {cls.family!r}; set family = one of "
                        f"{', '.join(FAMILIES)} in the class")
    if cls.name in REGISTRY:
        old = REGISTRY[cls.name]
        raise TypeError(f"solver {cls.name!r} of {where} is registered already (by {old.__module__}."
                        f"{old.__qualname__})")
    REGISTRY[cls.name] = cls
    return cls


def _same(x):
    return x


class Solver:
    """Base of every IK solver.

    Subclasses set ``name``, ``description``, ``family`` (one of ``FAMILIES``) and ``PARAMS``, and
    implement :meth:`solve` (or, for differential methods, ``step``). A configured solver's
    ``family`` may differ from its class's (``restarts`` takes its inner solver's).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    family: ClassVar[str] = ""
    PARAMS: ClassVar[dict[str, Param]] = {}
    peer: ClassVar[bool] = False
    kernels: ClassVar[tuple[str, ...]] = ()
    """The compiled kernel groups its solve calls (:data:`solvers.compiled.GROUPS`), which a run compiles,
    or loads from numba's cache, before its first solve; ``batch_kernels`` those of ``solve_batch``."""
    batch_kernels: ClassVar[tuple[str, ...]] = ()
    takes_starts: ClassVar[bool] = False
    """True when ``solve`` takes ``starts=S`` ((m, dof): search k >= 1 starts at S[k]; row 0 is q0's place)
    and runs its own restart loop over them, so that the harness can hand it every search of a target in
    one call (:meth:`for_searches`); ``max_iters`` is then the cap over all its searches."""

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

    def prepare(self, kin, target: Pose, q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
                max_iters: int = 200, *, seed: int | None = None, record: bool = True, starts=None):
        """One solve split into (call, finish) so that a benchmark times only what a user of the
        method would call: ``raw = call(deadline_ns)`` is the timed part, ``finish(raw)`` turns its
        answer into an IKResult after the clock has stopped. A peer adapter overrides this to keep
        its conversions (targets into the library's types, its answer back into joint order and
        errors) out of ``call``. By default ``call`` is :meth:`solve` and ``finish`` the identity.
        ``starts`` (a solver that ``takes_starts``) goes to :meth:`solve` as it is.
        """
        if starts is None:
            def call(deadline_ns=None):
                return self.solve(kin, target, q0, tol_pos, tol_rot, max_iters, seed=seed, record=record,
                                  deadline_ns=deadline_ns)
        else:
            def call(deadline_ns=None):
                return self.solve(kin, target, q0, tol_pos, tol_rot, max_iters, seed=seed, record=record,
                                  deadline_ns=deadline_ns, starts=starts)

        return call, _same

    def solution_family(self, kin) -> tuple | None:
        """For a solver that returns several solutions (``result.solutions``), what they have in common, so
        that the harness can compare them with the closed form of ``kin``'s robot: ``("pose",)``, every
        solution of the pose; ``("joint", j)``, those with joint j (0-based) at its value in ``result.q``;
        ``("arm_angle",)``, the iiwa's at the arm angle of ``result.q``; ``("sampled",)``, a family sampled
        over its parameter (counted, not compared). None, the default: a solver that returns one answer."""
        return None

    def for_searches(self, searches: int, cap: int) -> "Solver":
        """This solver set to make at most ``searches`` searches of at most ``cap`` iterations each, with no
        budget of its own beyond that: its own restart and per-search limits (lm-fast's restarts and
        search_iters, the Robotics Toolbox's slimit and ilimit, restarts' count and attempt_iters) are
        replaced, and a rule that abandons a stalled search may end one only where a later search exists,
        so that one search runs to the cap. The harness's protocols ask for it with ``searches=1`` for
        one search per call, and with more only of a solver that ``takes_starts``. Default: itself
        (a method without a restart loop makes one search per call, within the ``max_iters`` it is given).
        """
        return self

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
