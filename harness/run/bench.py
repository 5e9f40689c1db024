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

The ratios "vs rtb-lm direct" and "vs pybullet direct" are the reference's median over the own line's
median, on the same targets (the first trials both solved). The batch lines time ``solve_batch`` of
``lm-fast`` over ``batch_n`` trials: after one warm-up call, ``batch_calls`` (at least 9) timed calls
at each thread count from 1 to the cores numba may use, the thread counts interleaved within each
round so that each sees the same machine; each gives the median targets/s over its calls and the
ratio to 1 thread. Every call must return the same q; the first is re-checked.

The goal check at the end reads, per arm: lm-fast's median at most a fifth of rtb-lm direct's,
lm-fast's success at least 99.9% at the strict tolerance inside the limits, the median of analytic's
all-solutions call at most 5 us. These are benchmark figures of the machine the bench ran on, printed with its load.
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
from .direct import direct_for
from .timing import timed

FAST = "lm-fast"
ANALYTIC = "analytic"
REF_PEERS = ("rtb-lm", "pybullet")
"""The peers whose direct lines take all n trials and every own line is compared against."""
MIN_BATCH_CALLS = 9
DEFAULTS = dict(n=10000, peer_n=100, batch_n=20000, batch_calls=MIN_BATCH_CALLS, seed=0, tol_pos=1e-5,
                tol_rot=1e-4, max_iters=3000, timeout=1.0, peer_budget=60.0, csv=None)

STRICT = (1e-5, 1e-4)  # [m], [rad]: the tolerance the goals are stated at
GOAL_N = 10000  # targets per arm the goals are stated for
GOAL_SPEEDUP = 5.0  # lm-fast's median at most 1 / GOAL_SPEEDUP of rtb-lm direct's
GOAL_SUCCESS = 0.999
GOAL_ANALYTIC_S = 5e-6  # [s] median of one analytic call
GOAL_ANALYTIC_ARMS = ("ur5e", "panda")  # the arms whose closed form has the 5 us goal (the Panda at one q7)

CSV_COLUMNS = ("robot", "line", "kind", "n", "successes", "success_rate", "success_ci_low", "success_ci_high",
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
                    self.errors, self.note, None if self.solutions is None else self.solutions[:n])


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


def time_solver(name: str, solver, kin, checker: Checker, trials, opts, budget_s: float = math.inf,
                kind: str = "own") -> Line:
    """Time ``solver.solve`` on each trial alone (gc off), re-check each answer; stop early past budget_s.
    For a solver that returns every solution (``result.solutions``), success is that one passes."""
    tol_pos, tol_rot, max_iters = opts["tol_pos"], opts["tol_rot"], opts["max_iters"]
    timeout_ns = int(opts["timeout"] * 1e9)
    t = trials[0]
    try:  # warm-up, dropped: imports, model building, first-call compilation
        solver.solve(kin, t.targets[0], np.array(t.q0), tol_pos, tol_rot, max_iters, seed=t.seed, record=False)
    except Exception as e:  # a broken peer is reported, not fatal to the bench
        return Line(kin.robot.name, name, kind, np.zeros(0), np.zeros(0, bool), np.zeros(0), 1,
                    f"warm-up failed: {_short(e)}")
    all_solutions = type(solver).family == "analytic"
    times, ok, its, counts = [], [], [], []
    errors = 0
    spent = 0.0
    solve = solver.solve
    for t in trials:
        q0 = np.array(t.q0, dtype=float)
        target = t.targets[0]
        res, err, dt = timed(lambda deadline: solve(kin, target, q0, tol_pos, tol_rot, max_iters, seed=t.seed,
                                                    record=False, deadline_ns=deadline), timeout_ns)
        times.append(dt)
        spent += dt
        if err or res is None:
            errors += 1
            ok.append(False)
            its.append(math.nan)
            counts.append(0)
        elif all_solutions:
            sols = res.solutions if res.solutions is not None else np.zeros((0, kin.dof))
            ok.append(recheck_any(checker, target, sols, tol_pos, tol_rot))
            its.append(res.iterations)
            counts.append(len(sols))
        else:
            ok.append(recheck(checker, target, res.q, tol_pos, tol_rot))
            its.append(res.iterations)
        if spent > budget_s:
            break
    note = f"time budget {budget_s:g} s reached after {len(times)} solves" if len(times) < len(trials) else ""
    return Line(kin.robot.name, name, kind, np.array(times), np.array(ok, bool), np.array(its, float), errors,
                note, np.array(counts) if all_solutions else None)


def time_direct(name: str, fn, solver, kin, checker: Checker, trials, opts, budget_s: float = math.inf,
                kind: str = "direct") -> Line:
    """Time the direct call ``fn`` (a :mod:`harness.run.direct` function, built per trial outside the clock)
    on each trial alone (gc off); its answer (one q, or every solution (k, dof)) re-checked as any other."""
    tol_pos, tol_rot, max_iters = opts["tol_pos"], opts["tol_rot"], opts["max_iters"]
    robot = kin.robot.name

    def build(t):
        return fn(solver, kin, t.targets[0], np.array(t.q0, dtype=float), t.seed, max_iters, tol_pos, tol_rot)

    try:  # warm-up, dropped
        call, answer = build(trials[0])
        answer(call(None))
    except Exception as e:
        return Line(robot, name, kind, np.zeros(0), np.zeros(0, bool), np.zeros(0), 1, f"warm-up failed: {_short(e)}")
    times, ok, counts = [], [], []
    errors = 0
    spent = 0.0
    for t in trials:
        call, answer = build(t)
        raw, err, dt = timed(call, 0)
        times.append(dt)
        spent += dt
        Q = None
        if not err:
            try:
                Q = np.atleast_2d(np.asarray(answer(raw), dtype=float))
            except Exception as e:
                err = _short(e)
        if err:
            errors += 1
            ok.append(False)
            counts.append(0)
        else:
            ok.append(recheck_any(checker, t.targets[0], Q, tol_pos, tol_rot))
            counts.append(len(Q))
        if spent > budget_s:
            break
    note = f"time budget {budget_s:g} s reached after {len(times)} solves" if len(times) < len(trials) else ""
    several = type(solver).family == "analytic"
    return Line(robot, name, kind, np.array(times), np.array(ok, bool), np.full(len(times), math.nan), errors,
                note, np.array(counts) if several else None)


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
    calls = int(opts["batch_calls"])
    targets = [t.targets[0] for t in trials]
    t0 = time.perf_counter_ns()
    P, R = stack_targets(targets)
    stack_s = (time.perf_counter_ns() - t0) * 1e-9
    Q0 = np.array([t.q0 for t in trials])
    args = (opts["tol_pos"], opts["tol_rot"], opts["max_iters"])
    seed = trials[0].seed
    counts = thread_counts()

    def once(_deadline):
        return solver.solve_batch(kin, (P, R), Q0, *args, seed=seed)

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


def speedup(ref: Line | None, line: Line) -> float:
    """ref's median / line's median on the targets both solved (their first min(n) trials); nan without ref."""
    if ref is None or not ref.n or not line.n or line.kind in ("peer", "direct"):
        return math.nan
    m = min(ref.n, line.n)
    return ref.first(m).median / line.first(m).median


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
            rows.append([rname, line.solver, line.kind, line.n, line.successes, line.success, lo, hi, line.median,
                         line.p95, line.p99, line.rate, line.iters_median, sols, line.errors,
                         *[x if math.isfinite(x) else None for x in ratios], None, None, None, line.note])
        b = r["batch"]
        if b is not None:
            lo, hi = wilson(b["successes"], b["n"])
            for t, v in b["threads"].items():
                rows.append([rname, f"{FAST} batch", "batch", b["n"], b["successes"], b["success"], lo, hi,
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
        what = f"{FAST} median <= 1/{GOAL_SPEEDUP:g} of rtb-lm direct's"
        if not math.isfinite(x):
            out.append((rname, f"{what}: rtb-lm direct not measured", "not checked"))
        else:
            m = min(ref.n, f.n)
            out.append((rname, f"{what}: {_fmt_us(f.first(m).median)} vs {_fmt_us(ref.first(m).median)} us, "
                        f"{x:.1f}x on {m} targets{_short_n(ref)}", "met" if x >= GOAL_SPEEDUP else "not met"))
        lo, hi = f.ci
        what = (f"{FAST} success >= {100 * GOAL_SUCCESS:g}% at {STRICT[0]:g} m / {STRICT[1]:g} rad inside the "
                f"limits: {100 * f.success:.2f}% [{100 * lo:.2f}, {100 * hi:.2f}] of {f.n}{_short_n(f)}")
        if not strict:
            out.append((rname, what.replace(f" of {f.n}", f" of {f.n} at {opts['tol_pos']:g} m / "
                                             f"{opts['tol_rot']:g} rad, looser than the goal's"), "not checked"))
        else:
            out.append((rname, what, "met" if f.success >= GOAL_SUCCESS else "not met"))
        sols = lines.get(f"{ANALYTIC} solutions")
        if sols is not None and sols.n and rname in GOAL_ANALYTIC_ARMS:
            beside = [f"{label} {_fmt_us(line.median)} us" for label, line in
                      (("solve", an), ("kernel", lines.get(f"{ANALYTIC} kernel"))) if line is not None and line.n]
            out.append((rname, f"{ANALYTIC}.solutions median <= {GOAL_ANALYTIC_S * 1e6:g} us, every solution in one "
                        f"call: {_fmt_us(sols.median)} us ({', '.join(beside)}){_short_n(sols)}",
                        "met" if sols.median <= GOAL_ANALYTIC_S else "not met"))
    return out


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
    p(f"compiled kernels: {'numba' if info['compiled'] else 'interpreted fallback (numba absent)'}; first call "
      f"{info['seconds']:.2f} s ({info['cache_hits']} cache hits, {info['cache_misses']} misses; cache in "
      f"{info['cache_dir']}); batch threads {', '.join(map(str, thread_counts()))}")
    p(f"targets: suite reachable, random starts, seed {opts['seed']}; success = MuJoCo FK within "
      f"{opts['tol_pos']:g} m and {opts['tol_rot']:g} rad, inside the limits; max_iters {opts['max_iters']}, "
      f"timeout {opts['timeout']:g} s per solve; n {opts['n']}, peers {opts['peer_n']} "
      f"(their direct calls {opts['n']} for {', '.join(REF_PEERS)}), {opts['peer_budget']:g} s budget per peer line")
    if missing:
        p(f"peers not installed: {', '.join(missing)}")
    results = {"warmup": info, "opts": opts, "robots": {}}
    def header(w):
        return (f"{'robot':<8} {'solver':<{w}} {'n':>6} {'success':>8} {'95% CI':>16} {'solves/s':>9} "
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
            n = opts["peer_n"] if is_peer else opts["n"]
            budget = opts["peer_budget"] if is_peer else math.inf
            lines[sname] = time_solver(sname, solver, kin, checker, trials[:n], opts, budget,
                                       "peer" if is_peer else "own")
            if sname == ANALYTIC:
                label = f"{ANALYTIC} solutions"
                lines[label] = time_direct(label, solutions_call, solver, kin, checker, trials[:n], opts, budget, "own")
            fn, _why = direct_for(solver, kin)
            if fn is not None:
                dn = opts["n"] if (not is_peer or solver.name in REF_PEERS) else opts["peer_n"]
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
            p(f"{rname:<8} {sname:<{w}} {line.n:>6} {100 * line.success:>7.2f}% {_pct_ci(line):>16} "
              f"{line.rate:>9.0f} {_fmt_us(line.median):>9} {_fmt_us(line.p95):>8} {_fmt_us(line.p99):>8} "
              f"{'-' if not math.isfinite(line.iters_median) else f'{line.iters_median:.0f}':>5} "
              f"{r0:>16} {r1:>18}  {'; '.join(note)}")
        batch = None
        if FAST in lines and opts["batch_n"] > 0:
            btrials = suites.make("reachable", robot, opts["batch_n"], seed=opts["seed"])
            batch = time_batch(solvers.make(FAST), kin, checker, btrials, opts)
            lo, hi = wilson(batch["successes"], batch["n"])
            p(f"{rname:<8} {FAST + ' batch':<{w}} {batch['n']:>6} {100 * batch['success']:>7.2f}% "
              f"{f'[{100 * lo:.2f}, {100 * hi:.2f}]':>16}  solve_batch on (P, R) arrays, {batch['iters_mean']:.1f} "
              f"iterations mean; solver verdict = re-check on {100 * batch['agree']:.2f}%; Pose list -> arrays "
              f"{batch['stack_us']:.2f} us/target apart")
            for t, v in batch["threads"].items():
                s = np.array(v["seconds"])
                p(f"{rname:<8} {'  threads %d' % t:<{w}} {batch['n']:>6} {'':>8} {'':>16} {v['rate']:>9.0f}  "
                  f"targets/s, median of {batch['calls']} calls "
                  f"({batch['n'] / s.max():.0f}-{batch['n'] / s.min():.0f}); "
                  f"{v['vs_1']:.2f}x of 1 thread")
        results["robots"][rname] = {"lines": lines, "batch": batch}
    p("")
    p(f"end: {load_text()}")
    p("vs X direct = X called directly: its median per solve / this line's median on the same targets "
      "(higher: this line faster).")
    p("")
    p("goals (benchmark figures of this run on this machine):")
    for rname, what, verdict in goals(results, opts):
        p(f"{rname:<8} {verdict:<12} {what}")
    if csv_path is not None:
        write_csv(csv_path, results)
        p(f"wrote {csv_path}")
    return results
