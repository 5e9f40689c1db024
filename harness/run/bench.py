"""``ikbench bench``: the fast path, the closed forms and every installed peer, on the same targets, in
one process.

For each robot: the first ``n`` trials of the ``reachable`` suite (targets at the FK of uniform random
configurations, random starts within the limits: exactly what ``ikbench run`` draws for the same seed).
Each solver gets one untimed warm-up solve, then every trial is timed alone with ``perf_counter_ns``
and the garbage collector off (:func:`harness.run.timing.timed`). Success is decided here, never by
the solver: MuJoCo FK of the returned q within ``tol_pos`` / ``tol_rot`` (default 1e-5 m, 1e-4 rad)
and q inside the joint limits; each line gives the rate with its 95% Wilson interval, and the
median, p95 and p99 time per solve.

Lines per robot:

- a solver's line: its ``solve``, as a user of ikbench calls it. The project's solvers (``lm-fast``,
  ``analytic`` on the arms with a closed form, any named) solve all ``n`` trials; peers through their
  adapters the first ``peer_n``, each within ``peer_budget`` seconds.
- ``X direct``: the peer's library called as its users write the call (:mod:`harness.run.direct`), on
  the same targets, starts and library objects as its adapter; the answer re-checked by the same rule.
  The reference peers' direct lines (``rtb-lm direct``, ``pybullet direct``: about 0.1 ms a solve)
  take all ``n`` trials, the others ``peer_n``; each within ``peer_budget``.
- ``X kernel``: the project's compiled kernel on preallocated arrays, what its ``solve`` wraps.
- ``analytic`` (its ``solve``, its kernel, and ``analytic solutions``: its public all-solutions call
  ``solutions(kin, target, q0)``, which returns the (k, dof) array without an IKResult): one call
  gives every solution of the target (the Panda's at the start's q7, the iiwa's at the start's arm
  angle); the time is of that call, and success means that some solution passes the re-check.

The reference peers TRAC-IK, EAIK, IK-Geo and frankik (``FULL_PEERS``) take all ``n`` trials in both their
adapter and direct lines; a peer that returns every solution has its success judged as ``analytic``'s (one
solution passes). PyRoki's JAX compile runs before its lines (``PyRoki.warm``) and is printed on a line of
its own; with PyRoki and a batch, lm-fast's ``solve_batch`` and PyRoki's batched solve are timed at one
batch size (``COMPARE_BATCH_N``, at most ``batch_n``), each after a first call that compiles and warms it:
the median targets/s of ``COMPARE_BATCH_CALLS`` calls, the success by the re-check and the p99 errors.

The ratios "vs rtb-lm direct" and "vs pybullet direct" are the reference's median over the own line's
median, on the same targets (the first trials both solved). The batch lines time ``solve_batch`` of
``lm-fast`` over ``batch_n`` trials: after one warm-up call, ``batch_calls`` (at least 9) timed calls
at each thread count from 1 to the cores numba may use, the thread counts interleaved within each
round so that each sees the same machine; each gives the median targets/s over its calls and the
ratio to 1 thread. Every call must return the same q; the first is re-checked.

The goal check at the end reads, per arm: lm-fast's median at most a fifth of rtb-lm direct's,
lm-fast's success at least 99.9% at the strict tolerance inside the limits, the median of analytic's
all-solutions call at most 2 us on the UR5e and 5 us on the Panda, the batch on 2 threads at least 1.8x
of 1 thread; and against the reference peers (:func:`reference_goals`): lm-fast's
success at least TRAC-IK's (direct) at no more than a tenth of its median, analytic's all-solutions call
faster than EAIK's, IK-Geo's and frankik's direct calls on the same targets (on the Panda also with more
solutions a target than frankik), and the batch comparison with PyRoki, reported. These are benchmark
figures of the machine the bench ran on, printed with its load.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import robots
import solvers
from robots.errors import InputError
from solvers import fast
from solvers.base import stack_targets

from ..rundir.io import AtomicWriter, check_target, csv_line
from ..reports.fmt import safe_lines
from ..rundir.stats import wilson
from ..task import suites
from ..task.check import Checker
from .config import DEFAULT_MAX_ITERS, DEFAULT_SEARCHES
from .direct import direct_for
from .timing import no_tick, timed

FAST = "lm-fast"
ANALYTIC = "analytic"
REF_PEERS = ("rtb-lm", "pybullet")
"""The peers whose direct lines take all n trials and every own line is compared against."""
FULL_PEERS = ("trac-ik", "eaik", "ik-geo", "frankik")
"""The reference peers fast enough for all n trials, adapter and direct lines both (their goals are
stated on n)."""
TRACIK, PYROKI = "trac-ik", "pyroki"
CLOSED_FORM_PEERS = ("eaik", "ik-geo", "frankik")
GOAL_TRACIK_SPEEDUP = 10.0  # lm-fast's median at most 1 / 10 of TRAC-IK's, at no less success
COMPARE_BATCH_N = 1000  # the batch size PyRoki's batched solve and lm-fast's solve_batch are compared at
COMPARE_BATCH_CALLS = 3
MIN_BATCH_CALLS = 9
DEFAULTS = dict(n=10000, peer_n=100, batch_n=20000, batch_calls=MIN_BATCH_CALLS, seed=0, tol_pos=1e-5,
                tol_rot=1e-4, searches=DEFAULT_SEARCHES, max_iters=DEFAULT_MAX_ITERS, timeout=1.0, peer_budget=60.0,
                csv=None)

STRICT = (1e-5, 1e-4)  # [m], [rad]: the tolerance the goals are stated at
GOAL_N = 10000  # targets per arm the goals are stated for
GOAL_SPEEDUP = 5.0  # lm-fast's median at most 1 / GOAL_SPEEDUP of rtb-lm direct's
GOAL_SUCCESS = 0.999
GOAL_ANALYTIC_S = {"ur5e": 2e-6, "panda": 5e-6}  # [s] median of one all-solutions call (the Panda at one q7)
GOAL_BATCH_SCALING = 1.8  # solve_batch's targets/s on 2 threads over 1 thread

CSV_COLUMNS = ("robot", "line", "family", "kind", "n", "successes", "success_rate", "success_ci_low", "success_ci_high",
               "time_median_s", "time_p95_s", "time_p99_s", "solves_per_s", "iters_median", "solutions_mean",
               "errors", "vs_rtb_lm_direct", "vs_pybullet_direct", "threads", "calls", "vs_1_thread", "note")


@dataclass
class Line:
    """One line of the table: a solver's (or a direct call's) measurement on one robot.

    ``kind``: "own" (a project solver's solve), "peer" (a peer's adapter), "direct" (a peer's library
    called directly) or "kernel" (a project solver's compiled kernel)."""

    robot: str
    solver: str
    kind: str
    times: np.ndarray  # [s] per solve
    ok: np.ndarray  # bool per solve, by the MuJoCo re-check
    iterations: np.ndarray  # per solve; nan where the call does not report it
    errors: int = 0
    note: str = ""
    solutions: np.ndarray | None = None  # solutions per solve, for the closed forms
    family: str = ""  # the solver's family (solvers.FAMILIES)

    @property
    def n(self) -> int:
        return len(self.times)

    @property
    def successes(self) -> int:
        return int(self.ok.sum())

    @property
    def success(self) -> float:
        return float(self.ok.mean()) if self.n else math.nan

    @property
    def ci(self) -> tuple[float, float]:
        """95% Wilson interval of the success rate."""
        return wilson(self.successes, self.n) if self.n else (math.nan, math.nan)

    def _pct(self, q: float) -> float:
        return float(np.percentile(self.times, q)) if self.n else math.nan

    @property
    def median(self) -> float:
        return self._pct(50)

    @property
    def p95(self) -> float:
        return self._pct(95)

    @property
    def p99(self) -> float:
        return self._pct(99)

    @property
    def rate(self) -> float:
        return self.n / float(self.times.sum()) if self.n else math.nan

    @property
    def iters_median(self) -> float:
        it = self.iterations[np.isfinite(self.iterations)] if self.n else self.iterations
        return float(np.median(it)) if it.size else math.nan

    def first(self, n: int) -> "Line":
        """The same line on its first ``n`` solves."""
        return Line(self.robot, self.solver, self.kind, self.times[:n], self.ok[:n], self.iterations[:n],
                    self.errors, self.note, None if self.solutions is None else self.solutions[:n], self.family)


def recheck(checker: Checker, target, q, tol_pos: float, tol_rot: float) -> bool:
    """The harness's success rule: q valid, MuJoCo FK of q within tolerance of target, q inside the joint limits."""
    if checker.invalid(q):
        return False
    chk = checker.check(target, q, manipulability=False)
    return chk.within_limits and chk.pose_ok(tol_pos, tol_rot)


def recheck_any(checker: Checker, target, Q, tol_pos: float, tol_rot: float) -> bool:
    """:func:`recheck` of every row of Q (k, dof): True when one passes (False for k = 0)."""
    return any(recheck(checker, target, q, tol_pos, tol_rot) for q in Q)


def _short(e: BaseException) -> str:
    return " ".join(str(e).split())[:120]


def all_solutions(solver, kin) -> bool:
    """Whether ``solver`` is a closed form that returns every solution in one call (``result.solutions``):
    timed as one call from the trial's start, successful when one of its solutions passes."""
    return solver.family == "analytic" or solver.solution_family(kin) is not None


@dataclass(frozen=True)
class Rules:
    """The search protocol every line of the bench gets (what :class:`harness.run.protocol.Searcher`
    reads of a run's configuration): ``searches`` searches per target from the trial's seeded starts,
    each of at most ``max_iters`` iterations, until the first success."""

    searches: int
    max_iters: int
    tol_pos: float
    tol_rot: float
    timeout: float
    protocol: str = "searches"
    budget_ms: float = 5.0


def rules(opts) -> Rules:
    return Rules(opts["searches"], opts["max_iters"], opts["tol_pos"], opts["tol_rot"], opts["timeout"])


def time_solver(name: str, solver, kin, checker: Checker, trials, opts, budget_s: float = math.inf,
                kind: str = "own") -> Line:
    """Time ``solver`` on each trial under the bench's search protocol (:func:`rules`: the same seeded
    starts and per-search cap for every line; a solver that takes a start sequence gets it in one call,
    any other one search per call), its timed calls summed per trial (gc off), each answer re-checked;
    stop early past budget_s. A closed form that returns every solution (``result.solutions``) is one
    call from the trial's start, and succeeds when one of its solutions passes."""
    from .protocol import Searcher

    tol_pos, tol_rot = opts["tol_pos"], opts["tol_rot"]
    t = trials[0]
    every = all_solutions(solver, kin)
    try:  # warm-up, dropped: imports, model building, first-call compilation
        solver.solve(kin, t.targets[0], np.array(t.q0), tol_pos, tol_rot, opts["max_iters"], seed=t.seed,
                     record=False)
    except Exception as e:  # a broken peer is reported, not fatal to the bench
        return Line(kin.robot.name, name, kind, np.zeros(0), np.zeros(0, bool), np.zeros(0), 1,
                    f"warm-up failed: {_short(e)}", family=solver.family)
    searcher = Searcher(solver, kin, checker, rules(opts), no_tick, record=False)
    times, ok, its, counts = [], [], [], []
    errors = 0
    spent = 0.0
    timeout_ns = int(opts["timeout"] * 1e9)
    for t in trials:
        target = t.targets[0]
        if every:
            q0 = np.array(t.q0, dtype=float)
            res, err, dt = timed(lambda deadline: solver.solve(kin, target, q0, tol_pos, tol_rot, opts["max_iters"],
                                                               seed=t.seed, record=False, deadline_ns=deadline),
                                 timeout_ns)
            sols = res.solutions if not err and res is not None and res.solutions is not None else np.zeros((0, kin.dof))
            good, iters = (not err and res is not None and recheck_any(checker, target, sols, tol_pos, tol_rot),
                           math.nan if err or res is None else res.iterations)
            counts.append(len(sols))
        else:
            found = searcher.run(target, t.q0, t.seed)
            dt, err = found.elapsed, found.error if found.res is None else ""
            good = found.check is not None and found.error == "" and found.check.within_limits and \
                found.check.pose_ok(tol_pos, tol_rot)
            iters = math.nan if found.res is None else found.iterations
        times.append(dt)
        spent += dt
        errors += bool(err)
        ok.append(bool(good))
        its.append(iters)
        if spent > budget_s:
            break
    note = f"time budget {budget_s:g} s reached after {len(times)} solves" if len(times) < len(trials) else ""
    return Line(kin.robot.name, name, kind, np.array(times), np.array(ok, bool), np.array(its, float), errors,
                note, np.array(counts) if every else None, family=solver.family)


def time_direct(name: str, fn, solver, kin, checker: Checker, trials, opts, budget_s: float = math.inf,
                kind: str = "direct") -> Line:
    """Time the direct call ``fn`` (a :mod:`harness.run.direct` function, built per call outside the clock)
    under the bench's search protocol: one call per search from the trial's seeded starts, with the
    adapter's one-search settings (:meth:`solvers.Solver.for_searches`), until an answer passes the
    re-check, the calls' times summed (gc off); a project kernel that takes the start sequence gets it
    in one call, and a closed form's call (every solution, (k, dof)) is one call from the trial's start."""
    from .protocol import search_seed, starts

    tol_pos, tol_rot, cap, S = opts["tol_pos"], opts["tol_rot"], opts["max_iters"], opts["searches"]
    robot = kin.robot
    closed = all_solutions(solver, kin)
    one_call = closed or solver.takes_starts
    variant = solver.for_searches(S, cap) if solver.takes_starts and not closed else solver.for_searches(1, cap)

    def calls(t):
        """The (call, answer) of each search of trial t, built as they are needed."""
        if closed:
            yield fn(variant, kin, t.targets[0], np.array(t.q0, dtype=float), t.seed, cap, tol_pos, tol_rot)
            return
        if solver.takes_starts:
            st = starts(robot, t.q0, t.seed, 0, S)
            yield fn(variant, kin, t.targets[0], st[0], t.seed, S * cap, tol_pos, tol_rot, starts=st)
            return
        for k in range(S):
            q = np.array(t.q0, dtype=float) if k == 0 else starts(robot, t.q0, t.seed, k, 1)[0]
            yield fn(variant, kin, t.targets[0], q, search_seed(t.seed, k), cap, tol_pos, tol_rot)

    try:  # warm-up, dropped
        call, answer = next(calls(trials[0]))
        answer(call(None))
    except Exception as e:
        return Line(robot.name, name, kind, np.zeros(0), np.zeros(0, bool), np.zeros(0), 1,
                    f"warm-up failed: {_short(e)}", family=solver.family)
    times, ok, counts = [], [], []
    errors = 0
    spent = 0.0
    for t in trials:
        total, good, n_sol, err = 0.0, False, 0, ""
        for call, answer in calls(t):
            raw, err, dt = timed(call, 0)
            total += dt
            if not err:
                try:
                    Q = np.atleast_2d(np.asarray(answer(raw), dtype=float))
                    n_sol = len(Q)
                    good = recheck_any(checker, t.targets[0], Q, tol_pos, tol_rot)
                except Exception as e:
                    err = _short(e)
            if err or good or one_call:
                break
        times.append(total)
        spent += total
        errors += bool(err)
        ok.append(good)
        counts.append(n_sol)
        if spent > budget_s:
            break
    note = f"time budget {budget_s:g} s reached after {len(times)} solves" if len(times) < len(trials) else ""
    several = all_solutions(solver, kin)
    return Line(robot.name, name, kind, np.array(times), np.array(ok, bool), np.full(len(times), math.nan), errors,
                note, np.array(counts) if several else None, family=solver.family)


def thread_counts() -> list[int]:
    """1, 2, ... up to the threads numba may use (at most the cores); [1] without numba."""
    if fast.kernels().PURE:
        return [1]
    import numba

    return list(range(1, max(1, min(int(numba.config.NUMBA_NUM_THREADS), os.cpu_count() or 1)) + 1))


def time_batch(solver, kin, checker: Checker, trials, opts) -> dict:
    """``solve_batch`` over all trials, targets as (P, R) arrays (the conversion from a list of Poses timed
    apart): one warm-up call, then ``opts["batch_calls"]`` rounds of one timed call per thread count, the
    thread counts in alternating order from round to round. Every call must give the first call's q; the
    first is re-checked by MuJoCo FK and the limits.

    Returns {"n", "calls", "success", "successes", "agree", "stack_us", "iters_mean", "threads": {t:
    {"seconds": [s per call], "rate": median targets/s, "vs_1": rate / rate on 1 thread}}}.
    """
    from .protocol import starts

    calls = int(opts["batch_calls"])
    targets = [t.targets[0] for t in trials]
    t0 = time.perf_counter_ns()
    P, R = stack_targets(targets)
    stack_s = (time.perf_counter_ns() - t0) * 1e-9
    Q0 = np.array([t.q0 for t in trials])
    S, cap = opts["searches"], opts["max_iters"]
    solver = solver.for_searches(S, cap)
    ST = np.array([starts(kin.robot, t.q0, t.seed, 0, S) for t in trials])
    args = (opts["tol_pos"], opts["tol_rot"], S * cap)
    seeds = [t.seed for t in trials]
    counts = thread_counts()

    def once(_deadline):
        return solver.solve_batch(kin, (P, R), Q0, *args, seed=seeds, starts=ST)

    first = once(None)  # warm-up, dropped
    seconds: dict[int, list[float]] = {t: [] for t in counts}
    same = True
    was = counts[-1]
    if len(counts) > 1:
        import numba

        was = numba.get_num_threads()
    try:
        for r in range(calls):
            for t in (counts if r % 2 == 0 else counts[::-1]):
                if len(counts) > 1:
                    numba.set_num_threads(t)
                batch, err, dt = timed(once, 0)
                if err:
                    raise RuntimeError(f"{FAST} solve_batch failed: {err}")
                seconds[t].append(dt)
                same = same and np.array_equal(batch.q, first.q)
    finally:
        if len(counts) > 1:
            numba.set_num_threads(was)
    if not same:
        raise RuntimeError(f"{FAST} solve_batch gave different answers from call to call")
    ok = np.array([recheck(checker, tg, q, opts["tol_pos"], opts["tol_rot"]) for tg, q in zip(targets, first.q)])
    n = len(trials)
    rates = {t: float(np.median(n / np.array(s))) for t, s in seconds.items()}
    return {"n": n, "calls": calls, "successes": int(ok.sum()), "success": float(ok.mean()),
            "agree": float((ok == first.success).mean()), "stack_us": stack_s / n * 1e6,
            "iters_mean": float(first.iterations.mean()),
            "threads": {t: {"seconds": seconds[t], "rate": rates[t], "vs_1": rates[t] / rates[counts[0]]}
                        for t in counts}}


def _fmt_us(s: float) -> str:
    return "-" if not math.isfinite(s) else f"{s * 1e6:.1f}"


def both_solved(ref: Line, line: Line) -> tuple[np.ndarray, np.ndarray]:
    """The times of ``ref`` and ``line`` on the targets both solved, among the first trials both ran."""
    m = min(ref.n, line.n)
    both = ref.ok[:m] & line.ok[:m]
    return ref.times[:m][both], line.times[:m][both]


def speedup(ref: Line | None, line: Line) -> float:
    """ref's median / line's median on the targets both solved; nan without ref or such a target."""
    if ref is None or not ref.n or not line.n or line.kind in ("peer", "direct"):
        return math.nan
    a, b = both_solved(ref, line)
    return float(np.median(a) / np.median(b)) if a.size else math.nan


def _fmt_ratio(x: float) -> str:
    return "" if not math.isfinite(x) else f"{x:.1f}x"


def load_text() -> str:
    try:
        a, b, c = os.getloadavg()
        return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} cores"
    except OSError:
        return f"load average unknown, {os.cpu_count()} cores"


def _pct_ci(line: Line) -> str:
    lo, hi = line.ci
    return "-" if not line.n else f"[{100 * lo:.2f}, {100 * hi:.2f}]"


def check_csv_path(path) -> Path:
    """The CSV's path, or InputError naming why it cannot be written (checked before anything is measured)."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(f"--csv {path}: is a directory; give a file name")
    check_target(p, f"--csv {path}")  # a device, a FIFO or a symbolic link is never replaced
    if not parent.is_dir():
        raise InputError(f"--csv {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"--csv {path}: the directory {parent} is not writable")
    return p


def csv_rows(results: dict) -> list[list]:
    """The CSV rows (:data:`CSV_COLUMNS`) of every line and every batch thread count."""
    rows = []
    for rname, r in results["robots"].items():
        lines = r["lines"]
        refs = [lines.get(f"{ref} direct") for ref in REF_PEERS]
        for line in lines.values():
            lo, hi = line.ci
            sols = float(line.solutions.mean()) if line.solutions is not None and line.n else None
            ratios = [speedup(ref, line) for ref in refs]
            rows.append([rname, line.solver, line.family, line.kind, line.n, line.successes, line.success, lo, hi, line.median,
                         line.p95, line.p99, line.rate, line.iters_median, sols, line.errors,
                         *[x if math.isfinite(x) else None for x in ratios], None, None, None, line.note])
        b = r["batch"]
        if b is not None:
            lo, hi = wilson(b["successes"], b["n"])
            for t, v in b["threads"].items():
                rows.append([rname, f"{FAST} batch", "numerical", "batch", b["n"], b["successes"], b["success"], lo, hi,
                             None, None, None, v["rate"], None, None, 0, None, None, t, b["calls"], v["vs_1"],
                             f"median of {b['calls']} solve_batch calls"])
    return rows


def write_csv(path, results: dict) -> None:
    """:func:`csv_rows` under a header, atomically; a value that was not measured is an empty cell."""
    with AtomicWriter(path) as f:
        f.write(csv_line(CSV_COLUMNS))
        for row in csv_rows(results):
            f.write(csv_line([None if isinstance(v, float) and math.isnan(v) else v for v in row]))


def _short_n(line: Line | None) -> str:
    return "" if line is None or line.n >= GOAL_N else f" (n={line.n}; the goal asks for {GOAL_N})"


def solutions_call(solver, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """The closed forms' public all-solutions call, ``solver.solutions(kin, target, q0)``, as
    :func:`time_direct` takes it: the call and its answer, every solution (k, dof)."""
    solutions = solver.solutions

    def call(deadline_ns=None):
        return solutions(kin, target, q0)

    return call, lambda Q: Q


def goals(results: dict, opts: dict) -> list[tuple[str, str, str]]:
    """The goal check per arm: (robot, what and the figures, "met" / "not met" / "not checked")."""
    strict = opts["tol_pos"] <= STRICT[0] and opts["tol_rot"] <= STRICT[1]
    out = []
    for rname, r in results["robots"].items():
        lines = r["lines"]
        f, ref, an = lines.get(FAST), lines.get("rtb-lm direct"), lines.get(ANALYTIC)
        if f is None or not f.n:
            out.append((rname, f"{FAST}: not measured", "not checked"))
            continue
        x = speedup(ref, f)
        what = (f"{FAST} ({f.family}) median <= 1/{GOAL_SPEEDUP:g} of rtb-lm direct's (peer, numerical), same "
                f"starts and per-search cap, on the targets both solved")
        if not math.isfinite(x):
            out.append((rname, f"{what}: rtb-lm direct not measured", "not checked"))
        else:
            a, b = both_solved(ref, f)
            out.append((rname, f"{what}: {_fmt_us(float(np.median(b)))} vs {_fmt_us(float(np.median(a)))} us, "
                        f"{x:.1f}x on {a.size} targets{_short_n(ref)}", "met" if x >= GOAL_SPEEDUP else "not met"))
        lo, hi = f.ci
        what = (f"{FAST} ({f.family}) success >= {100 * GOAL_SUCCESS:g}% at {STRICT[0]:g} m / {STRICT[1]:g} rad "
                f"inside the limits: {100 * f.success:.2f}% [{100 * lo:.2f}, {100 * hi:.2f}] of {f.n}{_short_n(f)}")
        if not strict:
            out.append((rname, what.replace(f" of {f.n}", f" of {f.n} at {opts['tol_pos']:g} m / "
                                             f"{opts['tol_rot']:g} rad, looser than the goal's"), "not checked"))
        else:
            out.append((rname, what, "met" if f.success >= GOAL_SUCCESS else "not met"))
        sols = lines.get(f"{ANALYTIC} solutions")
        goal = GOAL_ANALYTIC_S.get(rname)
        if sols is not None and sols.n and goal is not None:
            beside = [f"{label} {_fmt_us(line.median)} us" for label, line in
                      (("solve", an), ("kernel", lines.get(f"{ANALYTIC} kernel"))) if line is not None and line.n]
            out.append((rname, f"{ANALYTIC}.solutions (analytic) median <= {goal * 1e6:g} us, every "
                        f"solution in one call: {_fmt_us(sols.median)} us ({', '.join(beside)}){_short_n(sols)}",
                        "met" if sols.median <= goal else "not met"))
        two = (r.get("batch") or {}).get("threads", {}).get(2)
        if two is not None:
            out.append((rname, f"{FAST} solve_batch on 2 threads >= {GOAL_BATCH_SCALING:g}x of 1 thread: "
                        f"{two['vs_1']:.2f}x", "met" if two["vs_1"] >= GOAL_BATCH_SCALING else "not met"))
    return out


def reference_goals(results: dict, opts: dict) -> list[tuple[str, str, str]]:
    """The goals against the field's reference solvers, per arm (robot, what and the figures, verdict):
    lm-fast at least TRAC-IK's success at no more than 1/10 of its median (TRAC-IK's direct call);
    analytic's every-solution call faster than EAIK's, IK-Geo's and frankik's direct calls on the targets
    both solved, and on the Panda more solutions than frankik's; and the batch comparison with PyRoki."""
    strict = opts["tol_pos"] <= STRICT[0] and opts["tol_rot"] <= STRICT[1]
    out = []
    for rname, r in results["robots"].items():
        lines = r["lines"]
        f = lines.get(FAST)
        tr = lines.get(f"{TRACIK} direct")
        if f is not None and f.n and tr is not None and tr.n:
            m = min(f.n, tr.n)
            a, b = f.first(m), tr.first(m)
            x = speedup(b, a)
            tb, ta = both_solved(b, a)
            what = (f"{FAST} ({a.family}) success >= {TRACIK}'s (peer, numerical) at <= 1/{GOAL_TRACIK_SPEEDUP:g} of "
                    f"its median, same starts and per-search budget: {100 * a.success:.2f}% vs {100 * b.success:.2f}% "
                    f"on {m} targets, {_fmt_us(float(np.median(ta)) if ta.size else math.nan)} vs "
                    f"{_fmt_us(float(np.median(tb)) if tb.size else math.nan)} us ({x:.1f}x) on the {ta.size} both "
                    f"solved{_short_n(b)}")
            met = a.success >= b.success and x >= GOAL_TRACIK_SPEEDUP
            out.append((rname, what, ("met" if met else "not met") if strict else "not checked"))
        sols = lines.get(f"{ANALYTIC} solutions")
        for peer in CLOSED_FORM_PEERS:
            d = lines.get(f"{peer} direct")
            if sols is None or not sols.n or d is None or not d.n:
                continue
            m = min(sols.n, d.n)
            a, b = sols.first(m), d.first(m)
            what = (f"{ANALYTIC}.solutions (analytic) faster than {peer} direct (peer, analytic): {_fmt_us(a.median)} "
                    f"vs {_fmt_us(b.median)} us ({b.median / a.median:.2f}x) on {m} targets{_short_n(b)}")
            met = a.median < b.median
            if peer == "frankik" and a.solutions is not None and b.solutions is not None:
                ma, mb = float(a.solutions.mean()), float(b.solutions.mean())
                what += f"; {ma:.3f} vs {mb:.3f} solutions a target"
                met = met and ma > mb
            out.append((rname, what, "met" if met else "not met"))
        cmp_ = r.get("batch_compare")
        if cmp_:
            parts = [f"{k} {v['rate']:.0f} targets/s, {100 * v['success']:.2f}% success, p99 error "
                     f"{v['pos_p99']:.1e} m / {v['rot_p99']:.1e} rad" for k, v in cmp_["lines"].items()]
            out.append((rname, f"batch of {cmp_['n']} ({cmp_['calls']} calls each): " + "; ".join(parts), "reported"))
    return out


def compare_batches(kin, checker, trials, opts, pyroki) -> dict:
    """lm-fast's solve_batch and PyRoki's batched solve on the same ``trials`` (one batch), each one search per
    target from the trial's start with the same iteration cap (PyRoki's batched solve has no restarts): each
    compiled and warmed by a first call, then COMPARE_BATCH_CALLS timed calls; the median targets/s, the success by the
    MuJoCo re-check and the p99 of the pose errors. PyRoki's compile time is the first call's, apart."""
    targets = [t.targets[0] for t in trials]
    P, R = stack_targets(targets)
    Q0 = np.array([t.q0 for t in trials])
    args = (opts["tol_pos"], opts["tol_rot"], opts["max_iters"])
    out = {}
    compile_s = pyroki.warm(kin, opts["max_iters"], batch=len(trials))
    for label, solver in ((FAST, solvers.make(FAST).for_searches(1, opts["max_iters"])), (PYROKI, pyroki)):
        first = solver.solve_batch(kin, (P, R), Q0, *args, seed=trials[0].seed)
        rates = []
        for _ in range(COMPARE_BATCH_CALLS):
            batch, err, dt = timed(lambda _d: solver.solve_batch(kin, (P, R), Q0, *args, seed=trials[0].seed), 0)
            if err:
                raise RuntimeError(f"{label} solve_batch failed: {err}")
            rates.append(len(trials) / dt)
        ok = np.array([recheck(checker, tg, q, opts["tol_pos"], opts["tol_rot"]) for tg, q in zip(targets, first.q)])
        out[label] = {"rate": float(np.median(rates)), "success": float(ok.mean()),
                      "pos_p99": float(np.percentile(first.pos_err, 99)), "rot_p99": float(np.percentile(first.rot_err, 99))}
    return {"n": len(trials), "calls": COMPARE_BATCH_CALLS, "compile_s": compile_s, "lines": out}


def _make(sname):
    solver = sname.make() if hasattr(sname, "make") else solvers.make(sname)  # a SolverSpec, or a name
    return solver, getattr(sname, "label", sname)


def run(robot_names, solver_names=None, out=None, **kw) -> dict:
    """Run the bench on ``robot_names`` (names or :class:`~harness.run.specs.RobotRef`) with ``solver_names``
    (names or :class:`~harness.run.specs.SolverSpec`); print the tables to ``out`` (default: sys.stdout at
    call time); with ``csv``, write every line to that file; return every measurement."""
    out = sys.stdout if out is None else out
    opts = dict(DEFAULTS)
    unknown = set(kw) - set(opts)
    if unknown:
        raise InputError(f"unknown bench option {sorted(unknown)[0]!r}; known: {', '.join(sorted(opts))}")
    opts.update({k: v for k, v in kw.items() if v is not None})
    for key in ("n", "peer_n", "batch_calls"):
        if not isinstance(opts[key], int) or opts[key] < 1:
            raise InputError(f"bench option {key} must be a positive integer, got {opts[key]!r}")
    if opts["batch_calls"] < MIN_BATCH_CALLS:
        raise InputError(f"--batch-calls must be at least {MIN_BATCH_CALLS} (the batch figure is a median of "
                         f"at least {MIN_BATCH_CALLS} calls), got {opts['batch_calls']}")
    csv_path = check_csv_path(opts["csv"]) if opts["csv"] is not None else None
    robot_objs = [r.load() if hasattr(r, "load") else robots.load(r) for r in robot_names]  # RobotRefs, or names
    if solver_names is None:
        peers = [n for n in solvers.GROUPS["peers"]() if solvers.available(n)[0]]
        solver_names = [FAST, ANALYTIC] + peers
    made = [_make(s) for s in solver_names]
    missing = [n for n in solvers.GROUPS["peers"]() if not solvers.available(n)[0]]
    p = lambda *a: print(*(safe_lines(x) for x in a), file=out, flush=True)  # noqa: E731  (labels escaped)
    p(f"# ikbench bench  ({platform.processor() or platform.machine()}, python {platform.python_version()}, "
      f"numpy {np.__version__})")
    p(f"start: {load_text()}")
    info = fast.warmup()
    built = f"compiled {', '.join(info['built'])}" if info["built"] else "every kernel loaded from the cache"
    p(f"compiled kernels: {'numba' if info['compiled'] else 'interpreted fallback (numba absent)'}; {built} in "
      f"{info['seconds']:.2f} s (cache in {info['cache_dir']}); batch threads {', '.join(map(str, thread_counts()))}")
    p(f"targets: suite reachable, random starts, seed {opts['seed']}; success = MuJoCo FK within "
      f"{opts['tol_pos']:g} m and {opts['tol_rot']:g} rad, inside the limits; every line up to {opts['searches']} "
      f"searches a target from the same seeded starts, at most {opts['max_iters']} iterations each, until one "
      f"succeeds; timeout {opts['timeout']:g} s per call; n {opts['n']}, peers {opts['peer_n']} "
      f"(their direct calls {opts['n']} for {', '.join(REF_PEERS)}), {opts['peer_budget']:g} s budget per peer line")
    if missing:
        p(f"peers not installed: {', '.join(missing)}")
    results = {"warmup": info, "opts": opts, "robots": {}}
    def header(w):
        return (f"{'robot':<8} {'solver':<{w}} {'family':<12} {'n':>6} {'success':>8} {'95% CI':>16} {'solves/s':>9} "
                f"{'median us':>9} {'p95 us':>8} {'p99 us':>8} {'iters':>5} {'vs rtb-lm direct':>16} "
                f"{'vs pybullet direct':>18}  note")

    for robot in robot_objs:
        rname = robot.name
        kin, checker = robot.kinematics(), Checker(robot)
        trials = suites.make("reachable", robot, max(opts["n"], opts["peer_n"]), seed=opts["seed"])
        lines: dict[str, Line] = {}
        for solver, sname in made:
            if not solver.supports(kin)[0]:
                continue
            is_peer = type(solver).peer
            if hasattr(solver, "warm"):  # JAX: compiled here, outside every timed solve, and said so
                p(f"{rname:<8} {sname}: compiled in {solver.warm(kin, opts['max_iters']):.2f} s (JAX, once per robot "
                  f"and iteration cap; not in any time below)")
            n = opts["n"] if solver.name in FULL_PEERS else opts["peer_n"] if is_peer else opts["n"]
            budget = opts["peer_budget"] if is_peer else math.inf
            lines[sname] = time_solver(sname, solver, kin, checker, trials[:n], opts, budget,
                                       "peer" if is_peer else "own")
            if sname == ANALYTIC:
                label = f"{ANALYTIC} solutions"
                lines[label] = time_direct(label, solutions_call, solver, kin, checker, trials[:n], opts, budget, "own")
            fn, _why = direct_for(solver, kin)
            if fn is not None:
                dn = opts["n"] if (not is_peer or solver.name in REF_PEERS + FULL_PEERS) else opts["peer_n"]
                label = f"{sname} direct" if is_peer else f"{sname} kernel"
                lines[label] = time_direct(label, fn, solver, kin, checker, trials[:dn], opts, budget,
                                           "direct" if is_peer else "kernel")
        refs = [lines.get(f"{ref} direct") for ref in REF_PEERS]
        w = max([20] + [len(label) for label in lines])  # the solver column fits its longest label
        p("")
        p(header(w))
        for sname, line in lines.items():
            r0, r1 = (_fmt_ratio(speedup(ref, line)) for ref in refs)
            note = [line.note] if line.note else []
            if line.solutions is not None and line.n:
                note.append(f"{line.solutions.mean():.2f} solutions a target")
            if line.errors:
                note.append(f"{line.errors} errors")
            if line.family == "hybrid" and (r0 or r1):
                note.append("a hybrid: its ratios compare a closed form's start with numerical peers")
            p(f"{rname:<8} {sname:<{w}} {line.family:<12} {line.n:>6} {100 * line.success:>7.2f}% {_pct_ci(line):>16} "
              f"{line.rate:>9.0f} {_fmt_us(line.median):>9} {_fmt_us(line.p95):>8} {_fmt_us(line.p99):>8} "
              f"{'-' if not math.isfinite(line.iters_median) else f'{line.iters_median:.0f}':>5} "
              f"{r0:>16} {r1:>18}  {'; '.join(note)}")
        batch = None
        if FAST in lines and opts["batch_n"] > 0:
            btrials = suites.make("reachable", robot, opts["batch_n"], seed=opts["seed"])
            batch = time_batch(solvers.make(FAST), kin, checker, btrials, opts)
            lo, hi = wilson(batch["successes"], batch["n"])
            p(f"{rname:<8} {FAST + ' batch':<{w}} {'numerical':<12} {batch['n']:>6} {100 * batch['success']:>7.2f}% "
              f"{f'[{100 * lo:.2f}, {100 * hi:.2f}]':>16}  solve_batch on (P, R) arrays, {batch['iters_mean']:.1f} "
              f"iterations mean; solver verdict = re-check on {100 * batch['agree']:.2f}%; Pose list -> arrays "
              f"{batch['stack_us']:.2f} us/target apart")
            for t, v in batch["threads"].items():
                s = np.array(v["seconds"])
                p(f"{rname:<8} {'  threads %d' % t:<{w}} {'':<12} {batch['n']:>6} {'':>8} {'':>16} {v['rate']:>9.0f}  "
                  f"targets/s, median of {batch['calls']} calls "
                  f"({batch['n'] / s.max():.0f}-{batch['n'] / s.min():.0f}); "
                  f"{v['vs_1']:.2f}x of 1 thread")
        pyroki = next((sv for sv, _ in made if sv.name == PYROKI and sv.supports(kin)[0]), None)
        batch_compare = None
        if pyroki is not None and FAST in lines and opts["batch_n"] > 0:
            ctrials = suites.make("reachable", robot, min(COMPARE_BATCH_N, opts["batch_n"]), seed=opts["seed"])
            batch_compare = compare_batches(kin, checker, ctrials, opts, pyroki)
            p(f"{rname:<8} {PYROKI}: batched solve compiled in {batch_compare['compile_s']:.2f} s for a batch of "
              f"{batch_compare['n']} (not in the rates)")
            for label, v in batch_compare["lines"].items():
                fam = "numerical" if label == FAST else "peer"
                p(f"{rname:<8} {label + ' batch ' + str(batch_compare['n']):<{w}} {fam:<12} {batch_compare['n']:>6} "
                  f"{100 * v['success']:>7.2f}% {'':>16} {v['rate']:>9.0f}  targets/s, median of "
                  f"{batch_compare['calls']} calls; p99 error {v['pos_p99']:.1e} m, {v['rot_p99']:.1e} rad")
        results["robots"][rname] = {"lines": lines, "batch": batch, "batch_compare": batch_compare}
    p("")
    p(f"end: {load_text()}")
    p("vs X direct = X called directly: its median per solve / this line's median on the same targets "
      "(higher: this line faster).")
    p("")
    p("goals (benchmark figures of this run on this machine):")
    for rname, what, verdict in goals(results, opts) + reference_goals(results, opts):
        p(f"{rname:<8} {verdict:<12} {what}")
    if csv_path is not None:
        write_csv(csv_path, results)
        p(f"wrote {csv_path}")
    return results
