"""The fast path: a damped Levenberg-Marquardt solver whose whole solve, restarts included, is one
compiled call (see :mod:`solvers._lmkernel`), for single targets and for batches over all cores.

The kernels are built from the robot's :class:`robots.Chain` (fixed link transforms, joint axes and
anchors, reference positions, the site), not from MuJoCo, so the harness's MuJoCo FK re-check is an
independent test of every answer.
"""

from __future__ import annotations

import math
import os
import time
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots.chain import FIXED, HINGE, SLIDE
from robots.errors import InputError
from robots.spatial import Pose

from . import _lmkernel
from ._pure import interpreted
from .analytic import arm_of
from .analytic_common import kernels as closed_form_kernels
from .base import (STATUSES, BatchResult, IKResult, Param, Solver, one_of, positive, positive_int, register,
                   stack_targets)
from .limits import Wrap

BACKENDS = ("auto", "numba", "python")
_KIND = {FIXED: _lmkernel.FIXED, HINGE: _lmkernel.HINGE, SLIDE: _lmkernel.SLIDE}
_EMPTY_HIST = np.empty((0, 3))
_SEED_MASK = (1 << 63) - 1
_NINFO = _lmkernel.NINFO
_F64 = np.dtype(np.float64)
_UNIT_STRIDE = (8,)  # a contiguous float64 vector


def _dead_ref():
    return None


def numba_available() -> bool:
    """True when the compiled kernels are in use (numba importable and IKBENCH_NO_NUMBA unset)."""
    return not _lmkernel.PURE


def kernels(backend: str = "auto"):
    """The kernel module: compiled (``"numba"``; ``"auto"`` when available) or interpreted (``"python"``).

    The interpreted copy is the same source file loaded a second time with numba switched off, so the
    fallback that runs where numba is absent is the code under test here.
    """
    if backend == "numba" and _lmkernel.PURE:
        raise InputError("backend 'numba' requested but numba is not available (pip install numba, "
                         "and unset IKBENCH_NO_NUMBA)")
    return _lmkernel if backend != "python" else interpreted(_lmkernel)


@dataclass(frozen=True)
class Packed:
    """A chain flattened into the kernels' arrays (layout in :mod:`solvers._lmkernel`), and the robot's
    closed form where it has one: its packed geometry G and arm code (:mod:`solvers._analytickernel`;
    kind -1 and G None without)."""

    MF: np.ndarray
    MI: np.ndarray
    dof: int
    G: np.ndarray | None = None
    kind: int = -1


def pack_chain(chain, joint_limits, task_rows, position_only: bool, shortcuts: bool = True) -> Packed:
    """Flatten a :class:`robots.Chain`, the joint limits (dof, 2) and the task rows into kernel arrays.

    With ``shortcuts``, a hinge whose axis is exactly (0, 0, 1) and whose anchor is the link origin is
    marked HINGE_Z, which the FK evaluates with fewer operations; without, every hinge takes the general
    Rodrigues path (the tests run both against the numpy Chain).
    """
    L = len(chain.links)
    dof = chain.dof
    MI = np.zeros(2 + 2 * L, dtype=np.int64)
    MI[0], MI[1] = L, dof
    MF = np.zeros(_lmkernel.LINK * L + 12 + 3 * dof + 7)
    for l, link in enumerate(chain.links):
        kind = _KIND[link.joint]
        if (shortcuts and kind == _lmkernel.HINGE and np.array_equal(link.axis, (0.0, 0.0, 1.0))
                and not np.any(link.anchor)):
            kind = _lmkernel.HINGE_Z
        MI[2 + 2 * l] = kind
        MI[3 + 2 * l] = link.qindex
        b = _lmkernel.LINK * l
        MF[b:b + 3] = link.pos
        MF[b + 3:b + 12] = np.asarray(link.R).reshape(9)
        MF[b + 12:b + 15] = link.axis
        MF[b + 15:b + 18] = link.anchor
        MF[b + 18] = link.q0
    s = _lmkernel.LINK * L
    MF[s:s + 3] = chain.site_pos
    MF[s + 3:s + 12] = np.asarray(chain.site_R).reshape(9)
    lim = np.asarray(joint_limits, dtype=float)
    MF[s + 12:s + 12 + dof] = lim[:, 0]
    MF[s + 12 + dof:s + 12 + 2 * dof] = lim[:, 1]
    w = np.zeros(6)
    w[list(task_rows)] = 1.0
    if position_only:
        w[3:] = 0.0
    MF[s + 12 + 2 * dof:s + 18 + 2 * dof] = w
    MF[s + 18 + 2 * dof] = 1.0 if position_only else 0.0
    MF[s + 19 + 2 * dof:s + 19 + 3 * dof] = Wrap.kernel_periods(chain, lim)  # the kernel's limits: wrap
    MF.setflags(write=False)
    MI.setflags(write=False)
    return Packed(MF, MI, dof)


_PACKS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def packed_for(kin) -> Packed:
    """The packed chain of a kinematics object, built once per object."""
    pk = _PACKS.get(kin)
    if pk is None:
        pk = pack_chain(kin.robot.chain(), kin.joint_limits, kin.task_rows, kin.position_only)
        arm, _ = arm_of(kin)
        if arm is not None:
            pk = Packed(pk.MF, pk.MI, pk.dof, arm.G, arm.kind)
        _PACKS[kin] = pk
    return pk


def chain_fk_jacobian(kin, Q, backend: str = "auto", shortcuts: bool = True):
    """Compiled FK and Jacobian at the rows of Q (B, dof): (P (B, 3) [m], R (B, 3, 3), J (B, 6, dof)).

    ``shortcuts=False`` packs the chain without the z-hinge shortcut (see :func:`pack_chain`).
    """
    K = kernels(backend)
    K.ready(("fk_jac_many",))
    pk = packed_for(kin) if shortcuts else pack_chain(kin.robot.chain(), kin.joint_limits, kin.task_rows,
                                                      kin.position_only, shortcuts=False)
    Q = np.ascontiguousarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != pk.dof:
        raise InputError(f"Q must have shape (B, {pk.dof}), got {Q.shape}")
    B = Q.shape[0]
    P = np.zeros((B, 3))
    R = np.zeros((B, 3, 3))
    J = np.zeros((B, 6, pk.dof))
    K.fk_jac_many(pk.MF, pk.MI, Q, P, R, J)
    return P, R, J


def _seed63(seed) -> int:
    if seed is None:
        return int.from_bytes(os.urandom(8), "little") & _SEED_MASK
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed must be an integer or None, got {seed!r}")
    return int(seed) & _SEED_MASK


def batch_seeds(seed, B: int) -> np.ndarray:
    """(B,) int64 seeds of a batch's solves: ``seed + b`` for an integer (or None: a random base),
    or the given (B,) integers, each masked to 63 bits as a single solve's seed is."""
    if seed is None or isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        base = np.uint64(_seed63(seed))
        return ((base + np.arange(B, dtype=np.uint64)) & np.uint64(_SEED_MASK)).astype(np.int64)
    seeds = np.asarray(seed)
    if seeds.shape != (B,) or seeds.dtype.kind not in "iu":
        raise InputError(f"seed must be an integer, None or ({B},) integers, got {seed!r}")
    return (seeds.astype(np.uint64) & np.uint64(_SEED_MASK)).astype(np.int64)


def _deadline(deadline_ns) -> float:
    """The kernel's deadline [ns, perf_counter_ns] from the caller's (> 0: 0 means none)."""
    if isinstance(deadline_ns, bool) or not isinstance(deadline_ns, (int, np.integer)):
        raise InputError(f"deadline_ns must be an integer [ns] or None, got {deadline_ns!r}")
    return max(1.0, float(deadline_ns))


def nonnegative_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 0


def _starts(starts, dof: int):
    """A caller's start sequence as the kernels take it: (S, dof) float64 in C order (S = 0 for none); the
    kernels check that the rows they use are finite."""
    if starts is None:
        S = _NO_STARTS.get(dof)
        if S is None:
            S = _NO_STARTS[dof] = np.empty((0, dof))
            S.setflags(write=False)
        return S
    S = starts if type(starts) is np.ndarray and starts.dtype is _F64 and starts.flags.c_contiguous else \
        np.ascontiguousarray(starts, dtype=float)
    if S.ndim != 2 or S.shape[1] != dof:
        raise InputError(f"starts must be (S, {dof}) finite numbers, got shape {np.shape(starts)}")
    return S


_NO_STARTS: dict[int, np.ndarray] = {}


@register
class FastLM(Solver):
    """Levenberg-Marquardt with Sugihara's error-dependent damping and restarts, compiled whole: the
    numerical search alone, on every robot.

    Iteration: (J^T W J + (lambda E + wbar) I) dq = J^T W e with E = e^T W e / 2 (W selects the task
    rows), |dq| <= max_step, then q <- q + dq kept within the limits: a hinge whose range spans a full
    turn (UR5e's +-2 pi) wraps by 2 pi, which is the same pose; any other joint stops at its limit, and a
    joint on a limit that the step would push further out is held (an active set, see
    :func:`solvers._lmkernel.lm_step`). So every iterate and the answer lie within the limits and
    convergence is declared only there.

    Searches: the first starts at q0. A search ends after ``search_iters`` iterations or, where a later
    search exists, after ``stall`` iterations in a row in which its best E did not fall below ``progress``
    times its previous best (while it is still farther than 10 tolerances from the target); the last
    search runs to its cap. Search k >= 1 starts at ``starts[k]`` when the caller gives a sequence of
    starts (``solve(..., starts=S)``, S (m, dof); row 0 is q0's place and not used: the harness's
    protocols pass theirs so), else at a random configuration drawn from ``seed`` (uniform in the middle
    60% of each joint's range, which fewer searches leave through a limit; every 4th restart in the whole
    range). ``max_iters`` caps the iterations over all searches (a restart costs an FK evaluation, not an
    iteration); ``restarts`` caps the searches after the first; ``deadline_ns`` stops the solve. On failure
    the best q found is returned: the lowest max(pos_err / tol_pos, rot_err / tol_rot) over every iterate
    of every search. With ``closest=True`` a converged search does not end the solve: the searches go on
    within the same budget (restarts and iterations) and the answer is the converged q nearest q0 in joint
    distance, each full-turn hinge taken in the turn nearest q0 (TRAC-IK's Distance mode, within this
    solver's searches).

    ``solve_batch`` runs B solves over every core; solve b there equals
    ``solve(..., seed=seed + b)``. Always available and for every robot: the interpreted fallback runs
    where numba is absent. ``analytic+lm`` is this solver started at the closed form's nearest solution.
    """

    name = "lm-fast"
    family = "numerical"
    takes_starts = True
    kernels = ("lm",)
    batch_kernels = ("lm-batch",)
    description = ("compiled Levenberg-Marquardt (Sugihara damping, limits by active set and 2 pi wrap) with "
                   "seeded in-kernel restarts; numba, interpreted fallback")
    PARAMS = {
        "damping": Param(0.1, positive, "> 0", "lambda: the error-dependent damping lambda E"),
        "wbar": Param(1e-6, positive, "> 0", "wbar: the constant damping that keeps the system definite"),
        "search_iters": Param(30, positive_int, "an integer > 0", "iterations per search before a restart"),
        "stall": Param(3, positive_int, "an integer > 0",
                       "restart after this many iterations without progress (where a later search exists)"),
        "progress": Param(0.5, lambda x: positive(x) and x < 1, "in (0, 1)",
                          "a search progresses when its best E falls below this factor times the previous best"),
        "restarts": Param(1000, nonnegative_int, "an integer >= 0",
                          "most restarts after the first search (max_iters usually binds first)"),
        "max_step": Param(math.inf, lambda x: positive(x) or x == math.inf, "> 0 (inf to disable)",
                          "largest |dq| per iteration [rad]"),
        "closest": Param(False, lambda x: isinstance(x, bool), "True or False",
                         "search on after a success and return the converged q nearest q0"),
        "collision_free": Param(False, lambda x: isinstance(x, bool), "True or False",
                                "a converged answer in collision (kin.collision) is a failed search: the next "
                                "search starts"),
        "backend": Param("auto", one_of(*BACKENDS), " or ".join(BACKENDS),
                         "kernels: auto (numba when available), numba, or python (interpreted fallback)"),
    }
    seeded = False  # analytic+lm: the first search starts at the closed form's solution nearest q0

    def validate(self) -> None:
        if self.collision_free and self.closest:
            raise InputError(f"solver {self.name!r}: collision_free=True with closest=True is not supported "
                             "(give one of them)")
        self._K = kernels(self.backend)
        self._AK = closed_form_kernels("python" if self._K.PURE else "auto") if self.seeded else None
        self.compiled = not self._K.PURE
        self._ready = self._ready_batch = False  # the kernels compiled (or loaded from the cache) on first use
        cfg = np.zeros(self._K.NCFG)
        cfg[self._K.C_SEARCH_ITERS] = self.search_iters
        cfg[self._K.C_MAX_RESTARTS] = self.restarts
        cfg[self._K.C_LAMBDA] = self.damping
        cfg[self._K.C_WBAR] = self.wbar
        cfg[self._K.C_MAX_STEP] = self.max_step
        cfg[self._K.C_STALL] = self.stall
        cfg[self._K.C_PROGRESS] = self.progress
        cfg[self._K.C_CLOSEST] = 1.0 if self.closest else 0.0
        cfg.setflags(write=False)
        self._cfg0 = cfg
        self._cfg_cache = (None, None)
        self._last_kin = (_dead_ref, None)  # the kinematics of the last solve and its packed chain

    def _cfg(self, tol_pos, tol_rot, max_iters):
        """The kernel's settings, validated and cached per (tolerances, cap)."""
        key = (tol_pos, tol_rot, max_iters)
        cached = self._cfg_cache  # one attribute read: safe when threads share the solver
        if key == cached[0]:  # the common case: the same settings as the last solve
            return cached[1]
        if not (positive(tol_pos) and positive(tol_rot)):
            raise InputError(f"tolerances must be > 0, got tol_pos={tol_pos!r}, tol_rot={tol_rot!r}")
        if not nonnegative_int(max_iters):
            raise InputError(f"max_iters must be an integer >= 0, got {max_iters!r}")
        cfg = self._cfg0.copy()
        K = self._K
        cfg[K.C_TOL_POS] = tol_pos
        cfg[K.C_TOL_ROT] = tol_rot
        cfg[K.C_MAX_ITERS] = max_iters
        cfg.setflags(write=False)
        self._cfg_cache = (key, cfg)
        return cfg

    def for_searches(self, searches: int, cap: int):
        """At most ``searches`` searches of at most ``cap`` iterations each (``restarts=searches - 1``,
        ``search_iters=cap``): one search runs to the cap, since the stall rule ends a search only where a
        later one exists. Called with ``max_iters = searches * cap`` and the protocol's starts."""
        if self.restarts == searches - 1 and self.search_iters == cap:
            return self
        return type(self)(**dict(self.params, restarts=searches - 1, search_iters=cap))

    def solve(self, kin, target: Pose, q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
              max_iters: int = 200, *, seed: int | None = None, record: bool = True,
              deadline_ns: int | None = None, starts=None) -> IKResult:
        # The whole solve is one compiled call of a few microseconds, so this wrapper is kept to what
        # the call needs: a cached chain and settings, the output arrays, and the result.
        if not self._ready:
            self._prepare_kernels()
        last = self._last_kin
        pk = last[1] if last[0]() is kin else self._pack(kin)
        if type(q0) is not np.ndarray or q0.dtype is not _F64 or q0.strides != _UNIT_STRIDE:
            q0 = np.array(q0, dtype=float)  # the kernel takes a contiguous float64 q0; one it only reads
        if q0.shape != (pk.dof,):
            raise InputError(f"q0 must have shape ({pk.dof},), got {np.shape(q0)}")
        cached = self._cfg_cache  # one attribute read: safe when threads share the solver
        cfg = cached[1] if cached[0] == (tol_pos, tol_rot, max_iters) else self._cfg(tol_pos, tol_rot, max_iters)
        S = _starts(starts, pk.dof)
        q = np.empty(pk.dof)
        start = q0
        if pk.kind >= 0 and self._AK is not None and self._AK.nearest(pk.G, target.p, target.R, q0, pk.kind, q) > 0:
            start = q  # the closed form's nearest solution; the kernel copies it before it writes q
        info = np.empty(_NINFO)
        hist = np.empty((max_iters + 1, 3)) if record else _EMPTY_HIST
        self._K.solve_single(pk.MF, pk.MI, target.p, target.R, q0, start, S, cfg,
                             seed & _SEED_MASK if type(seed) is int else _seed63(seed),
                             0.0 if deadline_ns is None else _deadline(deadline_ns), q, info, hist)
        code, it, pe, re, restarts = info.tolist()
        if code < 0:
            raise InputError(f"q0 must be finite, got {q0.tolist()}" if code == -1 else
                             "starts must be (S, dof) finite numbers; a row has a value that is not finite")
        it = int(it)
        if code == 0 and self.collision_free and kin.collision.active and kin.collision.collides(q):
            return self._search_on(kin, pk, target, q0, S, seed, deadline_ns, max_iters, cfg, q, it, pe, re,
                                   int(restarts), hist[:it] if record else None)
        return IKResult.of(q, code == 0, it, pe, re, STATUSES[int(code)], hist[:it + 1] if record else None,
                           int(restarts))

    def _prepare_kernels(self, batch: bool = False) -> None:
        """Compile, or load from numba's cache, the kernels a solve (``batch``: solve_batch) calls, once."""
        self._K.ready(("solve_many",) if batch else ("solve_single",))
        if self._AK is not None:
            self._AK.ready(("nearest_many",) if batch else ("nearest",))
        if batch:
            self._ready_batch = True
        else:
            self._ready = True

    def _search_on(self, kin, pk, target, q0, S, seed, deadline_ns, max_iters, cfg, q, it, pe, re, restarts,
                   hist):
        """``collision_free``: the solve's search ``restarts`` converged to q in collision. The searches after
        it run on the caller's starts, with the rest of the iterations and restarts (so the stall rule applies
        where it did; past the caller's starts, a restart drawn from (seed, k) as the kernel's are spread), one call per stretch between converged answers,
        until one converges free of collisions or the budget runs out. The collision check is the solver's
        own work, inside its solve (and so inside the harness's timed call, as every solver's own work is).
        Returns the free answer, else the first colliding converged one (success False)."""
        K, cm, dof = self._K, kin.collision, pk.dof
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        seed63 = seed & _SEED_MASK if type(seed) is int else _seed63(seed)
        deadline = 0.0 if deadline_ns is None else _deadline(deadline_ns)
        fallback = (q.copy(), pe, re)
        hists = [] if hist is None else [hist]
        total, collided, status = it, 1, "max_iters"
        k = restarts + 1  # the next search
        info = np.empty(_NINFO)
        while k <= self.restarts and total < max_iters:
            if deadline and time.perf_counter_ns() > deadline:
                status = "timeout"
                break
            if k < S.shape[0]:
                start, S2 = np.clip(S[k], lo, hi), S[k:]
            else:  # past the caller's starts: from (seed, k), spread over the ranges as the kernel's restarts are
                u = np.random.default_rng([seed63, k]).random(dof)
                mg = 0.0 if k % 4 == 0 else _lmkernel.RESTART_MARGIN
                start, S2 = lo + (hi - lo) * (mg + (1.0 - 2.0 * mg) * u), _starts(None, dof)
            cfg2 = cfg.copy()
            cfg2[K.C_MAX_ITERS] = max_iters - total
            cfg2[K.C_MAX_RESTARTS] = self.restarts - k
            h2 = np.empty((max_iters - total + 1, 3)) if hist is not None else _EMPTY_HIST
            q2 = np.empty(dof)
            K.solve_single(pk.MF, pk.MI, target.p, target.R, q0, start, S2, cfg2,
                           int(np.random.default_rng([seed63, k, 2]).integers(0, 2**62)), deadline, q2, info, h2)
            code, it2, pe2, re2, r2 = info.tolist()
            it2 = int(it2)
            total += it2
            if hist is not None:
                hists.append(h2[:it2 + 1])
            done = k + int(r2)  # the last search of this call
            if code == 0 and not cm.collides(q2):
                return IKResult.of(q2, True, total, pe2, re2, "converged",
                                   np.concatenate(hists) if hist is not None else None, done)
            if code != 0:
                status = STATUSES[int(code)]
                k = done + 1
                break
            collided += 1
            if hist is not None:
                hists[-1] = hists[-1][:-1]
            k = done + 1
        if hist is not None and len(hists) == 1:
            hists.append(np.array([[fallback[1], fallback[2], 0.0]]))  # the kept answer's row
        q_out, pe_out, re_out = fallback
        r = IKResult(q=q_out, success=False, iterations=total, pos_err=pe_out, rot_err=re_out, status=status,
                     history=np.concatenate(hists) if hist is not None else None, restarts=min(k, self.restarts + 1) - 1,
                     message=f"{collided} converged answer(s) in collision, none free of it within the budget; the "
                             "first is kept")
        return r

    def _pack(self, kin) -> Packed:
        pk = _PACKS.get(kin) or packed_for(kin)
        self._last_kin = (weakref.ref(kin), pk)
        return pk

    def solve_batch(self, kin, targets, Q0, tol_pos: float = 1e-4, tol_rot: float = 1e-3,
                    max_iters: int = 200, *, seed: int | None = None, deadline_ns: int | None = None,
                    starts=None):
        """B solves in one compiled call over every core (numba prange); result b equals
        ``solve(kin, targets[b], Q0[b], ..., seed=seed + b, starts=starts[b])``, or ``seed=seed[b]`` when
        ``seed`` is (B,) integers (the harness passes each trial's own seed); ``starts`` (B, S, dof) or None.
        Returns a :class:`solvers.base.BatchResult`."""
        if not self._ready_batch:
            self._prepare_kernels(batch=True)
        pk = packed_for(kin)
        P, R = stack_targets(targets)
        B = P.shape[0]
        Q0 = np.array(Q0, dtype=float, order="C")
        if Q0.shape != (B, pk.dof) or not np.all(np.isfinite(Q0)):
            raise InputError(f"Q0 must be ({B}, {pk.dof}) finite numbers, got shape {Q0.shape}")
        if starts is None:
            S = np.empty((B, 0, pk.dof))
        else:
            S = np.ascontiguousarray(starts, dtype=float)
            if S.ndim != 3 or S.shape[0] != B or S.shape[2] != pk.dof or not np.all(np.isfinite(S[:, 1:])):
                raise InputError(f"starts must be ({B}, S, {pk.dof}) finite numbers, got shape {np.shape(starts)}")
        cfg = self._cfg(tol_pos, tol_rot, max_iters)
        P.setflags(write=False)  # read-only like a Pose's arrays: one compiled solve_one serves both paths
        R.setflags(write=False)
        Q = np.empty((B, pk.dof))
        info = np.empty((B, self._K.NINFO))
        t0 = time.perf_counter_ns()
        seeds = batch_seeds(seed, B)
        first = Q0
        if pk.kind >= 0 and self._AK is not None:
            first = np.empty((B, pk.dof))
            counts = np.empty(B, dtype=np.int64)
            self._AK.nearest_many(pk.G, P, R, Q0, pk.kind, first, counts)
            none = counts <= 0
            first[none] = Q0[none]
        self._K.solve_many(pk.MF, pk.MI, P, R, Q0, first, S, cfg,
                           0.0 if deadline_ns is None else _deadline(deadline_ns), seeds, Q, info)
        if self.collision_free and kin.collision.active:  # answers in collision search on, one by one
            for b in np.flatnonzero(info[:, 0] == 0):
                if kin.collision.collides(Q[b]):
                    res = self._search_on(kin, pk, Pose(P[b], R[b]), Q0[b], S[b], int(seeds[b]), deadline_ns,
                                          max_iters, cfg, Q[b].copy(), int(info[b, 1]), info[b, 2], info[b, 3],
                                          int(info[b, 4]), None)
                    Q[b] = res.q
                    info[b] = (STATUSES.index(res.status), res.iterations, res.pos_err, res.rot_err, res.restarts)
        elapsed = (time.perf_counter_ns() - t0) * 1e-9
        codes = info[:, 0].astype(np.int64)
        status = np.asarray(STATUSES, dtype=object)[codes]
        return BatchResult(q=Q, success=codes == 0, iterations=info[:, 1].astype(np.int64),
                           pos_err=info[:, 2].copy(), rot_err=info[:, 3].copy(), status=status,
                           restarts=info[:, 4].astype(np.int64), time_s=elapsed)


@register
class AnalyticLM(FastLM):
    """The closed form polished by lm-fast's search (family hybrid): on a robot with a closed form
    (:mod:`solvers.analytic`: the UR5e, the Panda at q0's q7, the iiwa7 and iiwa14 at q0's arm angle) the first search
    starts at the closed form's solution within the limits nearest q0, and the LM iteration polishes it;
    where the closed form has no solution within the limits there, it starts at q0, and every later search
    is lm-fast's. An iteration count of 0 means that the closed form's answer already met the tolerances.
    The closed form's time is inside the solve's, and the answer is re-checked like any other. Robots
    without a closed form are not supported: there it would be lm-fast under another name.
    """

    name = "analytic+lm"
    family = "hybrid"
    kernels = ("lm", "analytic")
    batch_kernels = ("lm-batch", "analytic-batch")
    description = ("the closed form's solution nearest q0 (ur5e, panda, iiwa7, iiwa14) polished by lm-fast's compiled "
                   "Levenberg-Marquardt, lm-fast's searches after it")
    seeded = True

    def supports(self, kin):
        arm, why = arm_of(kin)
        return (True, "") if arm is not None else (False, f"no closed form to start from: {why}")


def warmup(backend: str = "auto") -> dict:
    """Compile (or load from numba's cache) every kernel of lm-fast and the closed forms, the missing ones
    side by side in processes of their own (:func:`solvers.compiled.prepare`), then load them here; and
    time it.

    Returns {"seconds": wall time [s], "compiled": bool (numba in use), "built": the kernel groups that had
    to be compiled (none when all were cached), "cache_dir": where numba keeps its cache}. Numba writes the
    cache next to the kernel modules, or, where that is read-only, in the user cache directory;
    NUMBA_CACHE_DIR overrides both.
    """
    from . import compiled

    K = kernels(backend)
    t0 = time.perf_counter()
    built: list[str] = []
    if not K.PURE:
        built, _ = compiled.prepare(tuple(compiled.GROUPS))
        compiled.ready_here(tuple(compiled.GROUPS))
    return {"seconds": time.perf_counter() - t0, "compiled": not K.PURE, "built": built,
            "cache_dir": os.environ.get("NUMBA_CACHE_DIR") or str(Path(K.__file__).parent / "__pycache__")}
