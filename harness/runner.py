"""The runner: robots x solvers x suites x n trials, in worker processes, streamed to disk.

How a run goes:

1. :func:`plan` resolves the robots, solvers and suites, and skips (with the reason) every
   solver that is unavailable here or does not support a robot.
2. The trials are cut into units (one robot x solver x suite, a run of trial indices) and
   handed to ``workers`` processes. Each worker first times the calibration workload
   (:func:`calibrate`; again between units every RECALIBRATE_EVERY seconds, since the load
   of a shared machine drifts; time_norm = time_s / the latest calibration), then, per trial: draws the trial from its own seed (before timing),
   times the solve alone with ``perf_counter_ns`` and gc off (one warm-up solve per solver
   and robot in each worker is dropped), and re-checks the returned q with an independent
   MuJoCo FK (a kinematics object of its own, not the solver's): that decides ``success``.
3. Faults cost only their own trials. A solver that raises or returns a non-finite q gives
   status ``error`` with the message; one that overruns ``timeout`` gets ``deadline_ns`` and
   should stop itself (status ``timeout``); one that ignores it is killed with its worker
   past the hard limit, and the worker is replaced. A worker that dies costs only the trial
   it was running; the rest of its unit is handed out again.
4. Rows stream into a journal (``DIR/.journal/``, one file per combination) as trials finish,
   so memory stays bounded. A run that was interrupted or killed continues with
   ``resume=True`` (``ikbench run --resume DIR``). At the end, trials.csv, summary.csv,
   histories.csv and frames.csv are written sorted (robot, solver, suite, trial) and
   atomically, then run.json, then the journal is removed.

Determinism: a trial depends only on (seed, robot, suite, index), and solvers get
``seed=trial.seed``; so the same arguments give the same trials.csv apart from the time
columns, whatever the worker count, the scheduling, or an interruption and resume.

Solvers registered in a plugin module (the environment variable ``IKBENCH_PLUGINS``, a
comma-separated list of importable modules) are imported in the parent and every worker;
so is the module of every solver class in the plan.
"""

from __future__ import annotations

import csv
import gc
import importlib
import json
import math
import multiprocessing as mp
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
from collections import OrderedDict, deque
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from multiprocessing.connection import wait as mp_wait
from pathlib import Path

import numpy as np

import robots
import solvers
from robots.errors import InputError, RunError, UnknownNameError
from robots.spatial import rotation_angle

from . import report, slowdown, suites, timing
from .report import FRAME_COLUMNS, HISTORY_COLUMNS, TRIAL_COLUMNS, csv_line

DEFAULT_N = 200
QUICK_N = 20
DEFAULT_TIMEOUT = 30.0  # [s] per solve: generous, a loaded machine must not turn slow solves into timeouts
DEFAULT_MAX_ITERS = 200
HISTORY_TRIALS = 10  # histories are kept for trials 0..HISTORY_TRIALS-1 of each combination
FRAME_TRIALS = 1000  # frames.csv keeps the frames of trajectory trials 0..FRAME_TRIALS-1
HARD_LIMIT_GRACE = 1.0  # [s] a solve is killed at timeout + max(grace, timeout) after it started
UNIT_MAX = 25  # trials per unit handed to a worker
TRIAL_CACHE = 4000  # trials a worker keeps, so the next solver on the robot does not draw them again
FLUSH_EVERY = 0.5  # [s] journal flush period
LOG_EVERY = 30.0  # [s] between progress lines when stderr is not a terminal
RECALIBRATE_EVERY = 5.0  # [s] a worker recalibrates between units after this long
CALIBRATION = {"robot": "panda", "calls": 300, "repeats": 7, "configurations": 16, "damping": 0.05}
PLUGINS_ENV = "IKBENCH_PLUGINS"
EXECUTORS = ("local", "dask")
JOURNAL = ".journal"


# --- configuration ---------------------------------------------------------------------------

@dataclass(frozen=True)
class RunConfig:
    """Everything that determines a run's trials (and so its trials.csv).

    Attributes:
        robots: robot names.
        solvers: requested solver names, groups expanded (``all`` / ``peers`` / ``own``).
        suites: suite names.
        n: trials per robot x solver x suite.
        seed: the run seed.
        start: "random" or "home".
        tol_pos: success tolerance on position [m].
        tol_rot: success tolerance on rotation [rad] (ignored for position-only robots).
        strict: True when the tolerances come from ``--strict``.
        max_iters: iteration cap passed to every solve.
        timeout: per-solve time budget [s].
        workers: worker processes.
        batch: ``--batch``: the point suites' trials of a unit go to the solver as one ``solve_batch``
            call (compiled solvers spread it over every core); each trial's time is the batch's wall
            time divided by its size, and no per-iteration history is kept. Trajectory trials stay
            sequential (each frame warm-starts from the last).
        executor: "local" (worker processes here) or "dask" (harness/dask_executor.py).
        scheduler: the Dask scheduler address (None: ``$DASK_SCHEDULER_ADDRESS``, else a LocalCluster).
        history_trials: trials per combination whose iteration histories are kept.
    """

    robots: tuple[str, ...]
    solvers: tuple[str, ...]
    suites: tuple[str, ...]
    n: int = DEFAULT_N
    seed: int = 0
    start: str = "random"
    tol_pos: float = 1e-4
    tol_rot: float = 1e-3
    strict: bool = False
    max_iters: int = DEFAULT_MAX_ITERS
    timeout: float = DEFAULT_TIMEOUT
    workers: int = 1
    batch: bool = False
    executor: str = "local"
    scheduler: str | None = None
    history_trials: int = HISTORY_TRIALS

    def __post_init__(self):
        for key in ("n", "max_iters", "workers"):
            v = getattr(self, key)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise InputError(f"{key} must be a positive integer, got {v!r}")
        for key in ("tol_pos", "tol_rot", "timeout"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
                raise InputError(f"{key} must be a positive finite number, got {v!r}")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.history_trials < 0:
            raise InputError(f"history_trials must be >= 0, got {self.history_trials!r}")
        suites.check_start(self.start)
        for s in self.suites:
            suites.check_suite(s)
        if self.executor not in EXECUTORS:
            raise UnknownNameError("executor", self.executor, EXECUTORS)
        if self.scheduler is not None and self.executor != "dask":
            raise InputError("--scheduler needs --executor dask")
        if self.executor == "dask":
            from . import dask_executor

            dask_executor.require()
        for key in ("robots", "solvers", "suites"):
            if not getattr(self, key):
                raise InputError(f"no {key} to run")

    def to_dict(self) -> dict:
        d = asdict(self)
        for key in ("robots", "solvers", "suites"):
            d[key] = list(d[key])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RunConfig":
        kw = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        for key in ("robots", "solvers", "suites"):
            kw[key] = tuple(kw[key])
        return cls(**kw)

    def result_args(self) -> dict:
        """The arguments the trials depend on (everything but the worker count and the executor)."""
        d = self.to_dict()
        for key in ("workers", "executor", "scheduler"):
            d.pop(key)
        return d


def load_plugins(modules=None) -> list[str]:
    """Import the plugin modules (default: those named in ``$IKBENCH_PLUGINS``); their names."""
    if modules is None:
        modules = [m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(",") if m.strip()]
    for m in modules:
        try:
            importlib.import_module(m)
        except Exception as e:
            raise InputError(f"cannot import plugin module {m!r} (from ${PLUGINS_ENV}): {type(e).__name__}: {e}") from None
    return list(modules)


def resolve_solvers(spec: list[str]) -> tuple[str, ...]:
    """Expand solver names and groups (``all``, ``peers``, ``own``) into names, in order, once each."""
    out: list[str] = []
    known = solvers.names()
    groups = {"all": lambda: known, **solvers.GROUPS}
    for token in spec:
        if token in groups:
            names = groups[token]()
        elif token in solvers.REGISTRY:
            names = [token]
        else:
            raise UnknownNameError("solver", token, list(known) + sorted(groups))
        for n in names:
            if n not in out:
                out.append(n)
    return tuple(out)


def resolve_robots(spec: list[str]) -> tuple[str, ...]:
    out = []
    for r in spec:
        if r not in robots.BUILTIN:
            raise UnknownNameError("robot", r, robots.names())
        if r not in out:
            out.append(r)
    return tuple(out)


@dataclass(frozen=True)
class Combo:
    """One robot x solver x suite of a run, with its index in the plan (and its journal files)."""

    index: int
    robot: str
    solver: str
    suite: str


def plan(cfg: RunConfig) -> tuple[list[Combo], list[dict]]:
    """The combinations to run, sorted (robot, solver, suite), and the skipped ones with reasons."""
    skipped: list[dict] = []
    pairs = []
    for rname in sorted(cfg.robots):
        robot = robots.load(rname)
        kin = robot.kinematics()
        for sname in sorted(cfg.solvers):
            cls = solvers.get_class(sname)
            ok, how = cls.available()
            if not ok:
                skipped.append({"robot": rname, "solver": sname, "reason": f"unavailable: {how}"})
                continue
            try:
                solver = cls()
                ok, why = solver.supports(kin)
            except Exception as e:  # a broken solver is skipped, never a crash of the run
                ok, why = False, f"cannot be constructed: {type(e).__name__}: {e}"
            if not ok:
                skipped.append({"robot": rname, "solver": sname, "reason": why or "not supported"})
                continue
            pairs.append((rname, sname))
    combos = [Combo(i, r, s, x) for i, (r, s, x) in
              enumerate((r, s, x) for r, s in pairs for x in sorted(cfg.suites))]
    return combos, skipped


# --- calibration -------------------------------------------------------------------------------

def calibrate(repeats: int | None = None) -> dict:
    """Time the calibration workload in this process: median of ``repeats`` [s].

    The workload: ``calls`` MuJoCo FK + Jacobian evaluations of the Panda at fixed
    configurations, each followed by the damped least-squares solve (J J^T + lambda^2 I) x = e,
    the core of a differential IK iteration. One repeat is dropped as warm-up; gc is off.
    """
    c = CALIBRATION
    repeats = repeats or c["repeats"]
    robot = robots.load(c["robot"])
    kin = robot.kinematics()
    rng = np.random.default_rng(7)
    Q = robot.random_q(rng, c["configurations"])
    e = rng.standard_normal(6)
    lam2 = c["damping"] ** 2
    calls = c["calls"]
    times = []
    for r in range(repeats + 1):
        gc.disable()
        try:
            t0 = time.perf_counter_ns()
            for i in range(calls):
                _p, _R, J = kin.fk_jacobian(Q[i % len(Q)])
                A = J @ J.T
                A.flat[::7] += lam2
                np.linalg.solve(A, e)
            t1 = time.perf_counter_ns()
        finally:
            gc.enable()
        if r:
            times.append((t1 - t0) * 1e-9)
    # The floor of short blocks, for time_floor_norm (harness/timing.py says why).
    return {"median_s": float(np.median(times)), "times_s": times, "call_floor_s": timing.call_floor()}


# --- one trial, in a worker ---------------------------------------------------------------------

def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


class _Context:
    """A worker's objects for one robot x solver: robot, the solver and its kinematics, the check kinematics."""

    def __init__(self, robot_name: str, solver_name: str):
        self.robot = robots.load(robot_name)
        self.kin = self.robot.kinematics()  # the solver's
        self.check = self.robot.kinematics()  # the harness's own, for the FK re-check
        self.lo = self.robot.joint_limits[:, 0]
        self.hi = self.robot.joint_limits[:, 1]
        self.error = ""
        self.solver = None
        self.tick = _no_tick  # called before every solve: the parent's hard time limit counts from it
        self.slowdown = slowdown.factors().get(solver_name, 1.0)  # test-only (harness/slowdown.py)
        try:
            self.solver = solvers.make(solver_name)
        except Exception as e:
            self.error = f"solver could not be constructed: {_one_line(e)}"


def _no_tick() -> None:
    pass


def _timed(ctx: _Context, call, budget_ns: int):
    """(value or None, error text, elapsed [s]) of ``call(deadline_ns)``, timed alone with gc off
    (and stretched by the test-only slowdown factor)."""
    ctx.tick()
    err = ""
    value = None
    gc.disable()
    t0 = time.perf_counter_ns()
    try:
        value = call(t0 + budget_ns)
    except Exception as e:
        err = _one_line(e)
    t1 = time.perf_counter_ns()
    if ctx.slowdown != 1.0:
        t1 = slowdown.stretch(t0, t1, ctx.slowdown)
    gc.enable()
    return value, err, (t1 - t0) * 1e-9


def _timed_solve(ctx: _Context, target, q0, cfg: RunConfig, seed: int):
    """(IKResult or None, error text, elapsed [s]) of one solve, timed alone with gc off."""
    q0 = np.array(q0, dtype=float)  # a fresh, writable copy, made before timing
    solve, kin, tp, tr, mi = ctx.solver.solve, ctx.kin, cfg.tol_pos, cfg.tol_rot, cfg.max_iters  # bound before timing
    return _timed(ctx, lambda deadline: solve(kin, target, q0, tp, tr, mi, seed=seed, record=True,
                                              deadline_ns=deadline), int(cfg.timeout * 1e9))


def _check(ctx: _Context, target, res) -> dict:
    """The independent re-check of a result: errors, success, limit violation, manipulability."""
    q = np.asarray(res.q, dtype=float)
    if q.shape != (ctx.robot.dof,):
        return {"error": f"solver returned q of shape {q.shape}, expected ({ctx.robot.dof},)"}
    if not np.all(np.isfinite(q)):
        return {"error": "solver returned a non-finite q"}
    if res.status not in solvers.STATUSES:
        return {"error": f"solver returned status {res.status!r}, not one of {', '.join(solvers.STATUSES)}"}
    p, R = ctx.check.fk(q)
    d = target.p - p
    pos_err = float(math.sqrt(d @ d))
    rot_err = 0.0 if ctx.robot.position_only else rotation_angle(target.R @ R.T)
    viol = float(max(0.0, np.max(ctx.lo - q), np.max(q - ctx.hi)))
    return {"q": q, "pos_err": pos_err, "rot_err": rot_err, "limit_violation": viol,
            "manipulability": ctx.check.manipulability(q)}


@dataclass(frozen=True)
class _TrialId:
    index: int
    seed: int


def _row(combo, trial, **kw) -> list:
    v = {"robot": combo.robot, "solver": combo.solver, "suite": combo.suite, "trial": trial.index,
         "seed": trial.seed, "success": False, "status": "error", "iterations": None, "pos_err": None,
         "rot_err": None, "time_s": None, "time_per_iter_s": None, "time_norm": None, "max_dq_norm": None,
         "min_manipulability": None, "limit_violation": None, "error": ""}
    v.update(kw)
    return [v[c] for c in TRIAL_COLUMNS]


def _times(elapsed, iterations, calib_s):
    per = elapsed / iterations if iterations else elapsed
    return {"time_s": elapsed, "time_per_iter_s": per, "time_norm": elapsed / calib_s if calib_s else None}


def _point_row(ctx: _Context, combo: Combo, trial, res, elapsed: float, cfg: RunConfig, calib_s: float):
    """(trials.csv row, whether the result was usable) of a one-target result, re-checked with the
    harness's own FK."""
    chk = _check(ctx, trial.target, res)
    if "error" in chk:
        return _row(combo, trial, time_s=elapsed, iterations=int(res.iterations), error=chk["error"]), False
    success = chk["pos_err"] <= cfg.tol_pos and chk["rot_err"] <= cfg.tol_rot
    note = ""
    if res.status in ("error", "timeout"):
        note = res.message or res.status
    elif res.success and not success:
        note = "solver reported success; the FK re-check did not confirm it"
    hist = res.history
    max_dq = float(np.max(hist[:, 2])) if hist is not None and len(hist) else None
    it = int(res.iterations)
    return _row(combo, trial, success=success, status=res.status, iterations=it, pos_err=chk["pos_err"],
                rot_err=chk["rot_err"], max_dq_norm=max_dq, min_manipulability=chk["manipulability"],
                limit_violation=chk["limit_violation"], error=note, **_times(elapsed, it, calib_s)), True


def run_point_trial(ctx: _Context, combo: Combo, trial, cfg: RunConfig, calib_s: float):
    """(trials.csv row, histories rows, frames rows) of a one-target trial."""
    res, err, elapsed = _timed_solve(ctx, trial.target, trial.q0, cfg, trial.seed)
    if err:
        return _row(combo, trial, time_s=elapsed, error=err), [], []
    row, usable = _point_row(ctx, combo, trial, res, elapsed, cfg, calib_s)
    hist = res.history
    hrows = []
    if usable and hist is not None and trial.index < cfg.history_trials:
        hrows = [[combo.robot, combo.solver, combo.suite, trial.index, i, float(h[0]), float(h[1]), float(h[2])]
                 for i, h in enumerate(np.asarray(hist, dtype=float))]
    return row, hrows, []


def run_batch_trials(ctx: _Context, combo: Combo, trials, cfg: RunConfig, calib_s: float):
    """Rows of one-target trials solved together by one ``solve_batch`` call (``--batch``).

    The batch is timed alone with gc off, like a single solve; each trial's time_s is the batch's
    wall time divided by the batch size, so the time columns stay per solve. Each trial gets its own
    seed, so a result does not depend on how the trials were cut into units. Every returned q is
    re-checked with the harness's own FK, as in a single solve. A batch that raises costs only
    its own trials (each recorded with the error).
    """
    B = len(trials)
    P = np.array([t.target.p for t in trials], dtype=float)
    R = np.array([t.target.R for t in trials], dtype=float)
    Q0 = np.array([t.q0 for t in trials], dtype=float)
    seeds = [t.seed for t in trials]
    solve_batch, kin, tp, tr, mi = ctx.solver.solve_batch, ctx.kin, cfg.tol_pos, cfg.tol_rot, cfg.max_iters
    batch, err, elapsed = _timed(ctx, lambda deadline: solve_batch(kin, (P, R), Q0, tp, tr, mi, seed=seeds,
                                                                   deadline_ns=deadline), int(cfg.timeout * 1e9) * B)
    per = elapsed / B
    if not err and (batch is None or len(batch) != B):
        err = f"solve_batch returned {0 if batch is None else len(batch)} results for {B} targets"
    if err:
        return [(_row(combo, trial, time_s=per, error=err), [], []) for trial in trials]
    return [(_point_row(ctx, combo, trial, batch[b], per, cfg, calib_s)[0], [], []) for b, trial in enumerate(trials)]


def run_trajectory_trial(ctx: _Context, combo: Combo, trial, cfg: RunConfig, calib_s: float):
    """A path tracked frame by frame with warm starts: one row, and one frames.csv row per frame.

    success: every frame passes the re-check. status: "converged" when every frame's solve
    converged, else the status of the first frame that did not. pos_err, rot_err and
    limit_violation: the largest over the frames; iterations and time: summed;
    max_dq_norm: the largest joint step |q_k - q_(k-1)| between consecutive frames (k >= 1);
    min_manipulability: the smallest over the frames.
    """
    q = np.array(trial.q0, dtype=float)
    total, iters = 0.0, 0
    status, note = "converged", ""
    ok = True
    pos_max = rot_max = viol_max = 0.0
    manip_min = math.inf
    step_max = 0.0
    frows = []
    for k, target in enumerate(trial.targets):
        res, err, elapsed = _timed_solve(ctx, target, q, cfg, trial.seed)
        total += elapsed
        if err:
            return _row(combo, trial, time_s=total, iterations=iters, error=f"frame {k}: {err}"), [], frows
        chk = _check(ctx, target, res)
        if "error" in chk:
            return _row(combo, trial, time_s=total, iterations=iters, error=f"frame {k}: {chk['error']}"), [], frows
        iters += int(res.iterations)
        if res.status != "converged" and status == "converged":
            status = res.status
            if res.status in ("error", "timeout"):
                note = f"frame {k}: {res.message or res.status}"
        ok = ok and chk["pos_err"] <= cfg.tol_pos and chk["rot_err"] <= cfg.tol_rot
        dq = float(np.linalg.norm(chk["q"] - q))
        if k:
            step_max = max(step_max, dq)
        pos_max = max(pos_max, chk["pos_err"])
        rot_max = max(rot_max, chk["rot_err"])
        viol_max = max(viol_max, chk["limit_violation"])
        manip_min = min(manip_min, chk["manipulability"])
        if trial.index < FRAME_TRIALS:
            frows.append([combo.robot, combo.solver, combo.suite, trial.index, k, chk["pos_err"], chk["rot_err"], dq,
                          chk["manipulability"]])
        q = chk["q"].copy()
    row = _row(combo, trial, success=ok, status=status, iterations=iters, pos_err=pos_max, rot_err=rot_max,
               max_dq_norm=step_max, min_manipulability=manip_min, limit_violation=viol_max, error=note,
               **_times(total, iters, calib_s))
    return row, [], frows


def _share_cores(workers: int) -> None:
    """With ``--batch`` a compiled solver spreads each batch over numba's threads: give each of the
    ``workers`` processes its share of the cores, so that together they do not oversubscribe them
    (2 workers x 2 threads on 2 cores made each solve ten times slower)."""
    try:
        import numba
    except ImportError:
        return
    share = max(1, (os.cpu_count() or 1) // max(1, workers))
    numba.set_num_threads(min(share, numba.config.NUMBA_NUM_THREADS))


def _warm_up(ctx: _Context, trial, cfg: RunConfig) -> None:
    """One untimed solve whose result is dropped: imports, caches and first-call costs (with
    ``--batch``, a batch of two, which also starts a compiled solver's thread pool)."""
    try:
        if cfg.batch and trial.kind != "trajectory":
            ctx.solver.solve_batch(ctx.kin, [trial.target, trial.target], np.array([trial.q0, trial.q0]),
                                   cfg.tol_pos, cfg.tol_rot, cfg.max_iters, seed=[trial.seed, trial.seed])
        else:
            _timed_solve(ctx, trial.target, trial.q0, cfg, trial.seed)
    except Exception:  # noqa: BLE001 (the trial itself will record what goes wrong)
        pass


class WorkerState:
    """One worker's state for a run, shared by the executors: what it builds once and reuses.

    A local worker process holds one, and so does every Dask worker (harness/dask_executor.py).
    It imports the plugin modules, times the calibration workload, and keeps per robot x solver
    the robot, the solver and their kinematics (the last 16 pairs), and the trials drawn (every
    solver on a robot gets the same ones, drawn once).

    Args:
        cfg: the run's configuration.
        modules: modules to import first (the plugins and the solvers' modules).
    """

    def __init__(self, cfg: RunConfig, modules=()):
        load_plugins(list(modules))
        self.cfg = cfg
        if cfg.batch:
            _share_cores(cfg.workers)
        self.calibration = calibrate()
        self.calib_at = time.monotonic()
        self.cache: OrderedDict = OrderedDict()
        self.warmed: set = set()
        self.robots: dict = {}
        self.trials: OrderedDict = OrderedDict()  # (robot, suite, index) -> Trial

    def recalibrate_if_due(self) -> dict | None:
        """Between units: recalibrate when RECALIBRATE_EVERY has passed (the load of a shared machine
        drifts, and time_norm divides each trial by the workload timed nearest to it). The new
        calibration, or None."""
        if time.monotonic() - self.calib_at <= RECALIBRATE_EVERY:
            return None
        self.calibration = calibrate()
        self.calib_at = time.monotonic()
        return self.calibration

    def _trial(self, robot, suite: str, idx: int):
        """Trial ``idx`` of ``suite`` on ``robot``, drawn once and kept for the next solver."""
        tkey = (robot.name, suite, idx)
        trial = self.trials.get(tkey)
        if trial is None:
            trial = self.trials[tkey] = suites.trial(suite, robot, idx, self.cfg.seed, self.cfg.start)
            if len(self.trials) > TRIAL_CACHE:
                self.trials.popitem(last=False)
        return trial

    def run_unit(self, combo: Combo, indices, send, tick=None) -> None:
        """Run trials ``indices`` of ``combo`` in order, reporting each through ``send(message)``.

        Messages: ``("start", idx)`` before a trial, ``("row", idx, row, history rows, frame rows)``
        after it, ``("lost", idx, text)`` for every trial left when the harness itself fails, and
        last ``("floor", s)``: the calibration workload's call floor timed right after the unit
        (:func:`harness.timing.call_floor`, about 1 ms). The run's ``call_floor_s`` is the
        smallest of all of them: sampled once per unit, not once per recalibration (every 5 s),
        it finds a quiet moment as often as the trials' floors do; measured under a noisy
        neighbour, every calibration of a run was disturbed and its floor 1.53x too high, which
        made a 1.5x slower dls look unchanged.
        ``tick()`` is called before every solve (the local parent's hard time limit counts from it).
        OSError and EOFError (from ``send``: the parent is gone) propagate.
        """
        cfg = self.cfg
        calib_s = self.calibration["median_s"]
        key = (combo.robot, combo.solver)
        pending = list(indices)
        try:
            ctx = self.cache.get(key)
            if ctx is None:
                ctx = self.cache[key] = _Context(combo.robot, combo.solver)
                if len(self.cache) > 16:
                    self.cache.popitem(last=False)
            self.cache.move_to_end(key)
            ctx.tick = tick or _no_tick
            robot = self.robots.setdefault(combo.robot, ctx.robot)
            if cfg.batch and combo.suite != "trajectory" and ctx.solver is not None and pending:
                trials = [self._trial(robot, combo.suite, idx) for idx in pending]
                if key not in self.warmed:
                    self.warmed.add(key)
                    _warm_up(ctx, trials[0], cfg)
                for idx in pending:
                    send(("start", idx))
                for trial, (row, h, f) in zip(trials, run_batch_trials(ctx, combo, trials, cfg, calib_s)):
                    send(("row", trial.index, row, h, f))
                    pending.remove(trial.index)
            while pending:
                idx = pending[0]
                send(("start", idx))
                trial = self._trial(robot, combo.suite, idx)
                if ctx.solver is None:
                    row, h, f = _row(combo, trial, error=ctx.error), [], []
                else:
                    if key not in self.warmed:
                        self.warmed.add(key)
                        _warm_up(ctx, trial, cfg)
                    try:
                        if combo.suite == "trajectory":
                            row, h, f = run_trajectory_trial(ctx, combo, trial, cfg, calib_s)
                        else:
                            row, h, f = run_point_trial(ctx, combo, trial, cfg, calib_s)
                    except (OSError, EOFError):
                        raise
                    except Exception as e:  # a malformed result (no q, a history of the wrong shape)
                        row, h, f = _row(combo, trial, error=f"solver result unusable: {_one_line(e)}"), [], []
                send(("row", idx, row, h, f))
                pending.pop(0)
        except (OSError, EOFError):
            raise  # the parent is gone
        except Exception as e:  # a fault of the harness itself: the unit's remaining trials record it
            msg = f"harness error: {_one_line(e)}"
            for idx in pending:
                send(("lost", idx, msg))
            return
        send(("floor", timing.call_floor()))


def _worker_main(conn, cfg_dict: dict, modules: list[str]) -> None:
    """A local worker process: calibrate, then run the units the parent sends until it sends None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        state = WorkerState(RunConfig.from_dict(cfg_dict), modules)
        conn.send(("ready", state.calibration))
    except BaseException as e:  # noqa: BLE001
        try:
            conn.send(("fatal", _one_line(e)))
        finally:
            return

    def tick():
        conn.send(("tick",))

    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        try:
            cal = state.recalibrate_if_due()
            if cal is not None:
                conn.send(("calib", cal))
            state.run_unit(Combo(*task["combo"]), task["indices"], conn.send, tick)
            conn.send(("done",))
        except (OSError, EOFError):
            return  # the parent is gone


# --- the journal ------------------------------------------------------------------------------

class Journal:
    """Per-combination append-only CSV files (no header) under DIR/.journal, flushed in order.

    Lines are buffered in memory and written on :meth:`flush`, histories and frames before
    trials, so a trial row on disk always has its histories and frames on disk too. A line is
    complete when it ends with a newline; :meth:`recover` cuts a torn last line.
    """

    KINDS = ("hist", "frames", "trials")

    def __init__(self, out: Path):
        self.dir = out / JOURNAL
        self.dir.mkdir(parents=True, exist_ok=True)
        self.buf: dict[tuple[int, str], list[str]] = {}
        self.last = time.monotonic()

    def path(self, combo_index: int, kind: str) -> Path:
        return self.dir / f"c{combo_index:05d}.{kind}.csv"

    def add(self, combo_index: int, kind: str, rows) -> None:
        if rows:
            self.buf.setdefault((combo_index, kind), []).extend(csv_line(r) for r in rows)

    def flush(self, force: bool = False) -> None:
        if not force and time.monotonic() - self.last < FLUSH_EVERY:
            return
        for kind in self.KINDS:
            for (ci, k), lines in list(self.buf.items()):
                if k != kind or not lines:
                    continue
                with open(self.path(ci, k), "a", newline="") as f:
                    f.write("".join(lines))
                lines.clear()
        self.buf.clear()
        self.last = time.monotonic()

    def recover(self) -> None:
        """Cut every journal file back to its last complete line."""
        for p in self.dir.glob("c*.csv"):
            data = p.read_bytes()
            end = data.rfind(b"\n") + 1
            if end != len(data):
                with open(p, "r+b") as f:
                    f.truncate(end)

    def rows(self, combo_index: int, kind: str, ncols: int) -> list[list[str]]:
        p = self.path(combo_index, kind)
        if not p.exists():
            return []
        with open(p, newline="") as f:
            return [r for r in csv.reader(f) if len(r) == ncols]

    def done(self, combo_index: int) -> set[int]:
        return {int(r[3]) for r in self.rows(combo_index, "trials", len(TRIAL_COLUMNS))}


# --- the parent -----------------------------------------------------------------------------

class _Worker:
    def __init__(self, ctx, cfg_dict, modules, wid):
        parent, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, cfg_dict, modules), daemon=True,
                                name=f"ikbench-worker-{wid}")
        self.proc.start()
        child.close()
        self.conn = parent
        self.wid = wid
        self.ready = False
        self.unit = None  # (combo, deque of indices still to report)
        self.current = None  # (index, monotonic start)
        self.calibration = None

    def kill(self):
        if self.proc.is_alive():
            os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.join(5)
        self.conn.close()

    def stop(self):
        try:
            self.conn.send(None)
        except OSError:
            pass


def _exit_text(code) -> str:
    if code is None:
        return "exit code unknown"
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class RunOutcome:
    """What :func:`run` did: the directory, trials run in this session, and the notes."""

    out: Path
    trials: int
    combos: int
    skipped: list = field(default_factory=list)
    resumed: bool = False
    already_complete: bool = False


def _git_commit() -> dict:
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        if sha.returncode != 0:
            return {"commit": None}
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5)
        return {"commit": sha.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None}


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


PACKAGES = ("ikbench", "mujoco", "numpy", "gymnasium", "pandas", "rich", "pybullet", "daqp", "ikpy", "mink",
            "pin", "pin-pink", "roboticstoolbox-python", "scipy", "dask", "distributed")


def _versions() -> dict:
    from importlib import metadata

    out = {"python": platform.python_version()}
    for p in PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            pass
    return out


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class _Units:
    """The work units (combo, [indices]) of the trials not yet in the journal, made lazily.

    Only the current combination's indices are held, so memory stays bounded whatever n;
    units given back (a worker was lost) are handed out first.
    """

    def __init__(self, combos, cfg: RunConfig, journal: Journal | None, workers: int):
        self.size = max(1, min(UNIT_MAX, math.ceil(cfg.n / max(1, 2 * workers))))
        self.cfg = cfg
        self.journal = journal
        self.combos = combos
        self.back: deque = deque()
        self.remaining = sum(cfg.n - len(self._done(c)) for c in combos)
        self._gen = self._make()
        self._next = next(self._gen, None)

    def _done(self, c) -> set:
        return self.journal.done(c.index) if self.journal else set()

    def _make(self):
        for c in self.combos:
            done = self._done(c)
            todo = [i for i in range(self.cfg.n) if i not in done]
            for k in range(0, len(todo), self.size):
                yield c, todo[k:k + self.size]

    def __bool__(self) -> bool:
        return bool(self.back) or self._next is not None

    def popleft(self):
        if self.back:
            return self.back.popleft()
        item, self._next = self._next, next(self._gen, None)
        return item

    def appendleft(self, item) -> None:
        self.back.appendleft(item)


def run(cfg: RunConfig, out, *, resume: bool = False, progress: bool = True) -> RunOutcome:
    """Run (or, with ``resume``, continue) the benchmark into directory ``out``.

    Raises:
        RunError: ``out`` is already a run (without ``resume``), or its plan differs on resume;
            with ``executor="dask"``, the scheduler cannot be reached (before anything is written).
    """
    if cfg.executor == "dask":
        from .dask_executor import DaskExecutor

        executor = DaskExecutor(cfg)  # connects (or starts a LocalCluster) now
        try:
            return _run(cfg, out, resume, progress, executor)
        finally:
            executor.close()
    return _run(cfg, out, resume, progress, _schedule)


def _run(cfg: RunConfig, out, resume: bool, progress: bool, schedule) -> RunOutcome:
    """:func:`run` with the executor: ``schedule(cfg, units, journal, meta, meta_path, modules, bar)``."""
    out = Path(out)
    load_plugins()
    test_slowdown = slowdown.factors()  # validated here, in the parent, before anything is written
    combos, skipped = plan(cfg)
    if not combos:
        raise RunError("nothing to run: every solver was skipped on every robot ("
                       + "; ".join(f"{s['solver']} on {s['robot']}: {s['reason']}" for s in skipped) + ")")
    meta_path = out / "run.json"
    if resume:
        meta = json.loads(meta_path.read_text())
        if meta.get("status") == "complete":
            return RunOutcome(out, 0, len(combos), skipped, resumed=True, already_complete=True)
        stored = [tuple(c) for c in meta.get("plan", [])]
        now_plan = [(c.robot, c.solver, c.suite) for c in combos]
        if stored != now_plan:
            raise RunError(f"cannot resume {out}: its combinations differ from what runs here now "
                           f"(solvers available then and now differ)")
        meta["sessions"] = meta.get("sessions", []) + [{"start": _now(), "workers": cfg.workers,
                                                    "git": _git_commit()}]
    else:
        out.mkdir(parents=True, exist_ok=True)
        meta = {
            "ikbench": "run", "status": "running", "args": cfg.to_dict(), "seed": cfg.seed,
            "start_time": _now(), "end_time": None,
            "sessions": [{"start": _now(), "workers": cfg.workers}],
            "machine": {"cpu": _cpu_model(), "cores": os.cpu_count(), "platform": platform.platform(),
                        "hostname": platform.node()},
            "git": _git_commit(), "versions": _versions(),
            "plugins": load_plugins(),
            "plan": [[c.robot, c.solver, c.suite] for c in combos],
            "skipped": skipped,
            "calibration": {"workload": dict(CALIBRATION, description=(
                "calls x (MuJoCo FK + Jacobian of the robot, then the 6x6 damped least-squares solve), "
                "median of repeats, one warm-up repeat dropped")), "workers": [], "median_s": None},
            "columns": {"time": list(report.TIME_COLUMNS)},
        }
        if test_slowdown:
            meta["test_slowdown"] = test_slowdown
    report.write_json(meta_path, meta)
    journal = Journal(out)
    if resume:
        journal.recover()
    units = _Units(combos, cfg, journal, cfg.workers)
    remaining = units.remaining
    modules = sorted({solvers.get_class(c.solver).__module__ for c in combos} | set(load_plugins()))
    modules = [m for m in modules if m != "__main__"]
    bar = _Progress(remaining, enabled=progress)
    interrupted = None
    old_term = None
    if hasattr(signal, "SIGTERM") and _is_main_thread():
        old_term = signal.signal(signal.SIGTERM, _term_to_interrupt)
    try:
        schedule(cfg, units, journal, meta, meta_path, modules, bar)
    except KeyboardInterrupt as e:
        interrupted = e
    finally:
        journal.flush(force=True)
        bar.close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    if interrupted is not None:
        meta["status"] = "interrupted"
        meta["sessions"][-1]["end"] = _now()
        report.write_json(meta_path, meta)
        raise interrupted
    finalize(out, cfg, combos, journal)
    meta["status"] = "complete"
    meta["end_time"] = _now()
    meta["sessions"][-1]["end"] = meta["end_time"]
    report.write_json(meta_path, meta)
    shutil.rmtree(journal.dir, ignore_errors=True)
    return RunOutcome(out, remaining, len(combos), skipped, resumed=resume)


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _term_to_interrupt(signum, frame):
    raise KeyboardInterrupt


class _Progress:
    """Progress with an ETA on stderr: a rich bar on a terminal, else a plain line every LOG_EVERY seconds
    (CI logs), or nothing."""

    def __init__(self, total: int, enabled: bool = True):
        self.p = None
        self.plain = False
        self.total, self.done = total, 0
        self.t0 = self.last = time.monotonic()
        if not enabled or total == 0:
            return
        if not sys.stderr.isatty():
            self.plain = True
            return
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self.p = Progress(TextColumn("[bold]ikbench run"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("trials"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                          TextColumn("{task.description}"),
                          console=Console(stderr=True), transient=False, refresh_per_second=4)
        self.p.start()
        self.task = self.p.add_task("", total=total)

    def advance(self, n: int = 1, text: str | None = None):
        self.done += n
        if self.p is not None:
            self.p.update(self.task, advance=n, **({"description": text} if text is not None else {}))
        elif self.plain and time.monotonic() - self.last >= LOG_EVERY:
            self.last = now = time.monotonic()
            rate = self.done / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            print(f"ikbench run: {self.done}/{self.total} trials, {rate:.1f}/s, ETA {_hms(eta)}"
                  + (f" ({text})" if text else ""), file=sys.stderr, flush=True)

    def close(self):
        if self.p is not None:
            self.p.stop()
            self.p = None


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}"


def _record_calibration(meta: dict, session: int, wid: int, cal: dict) -> None:
    """Add a worker's calibration to run.json's record: per worker its first one and the spread of all."""
    cal_meta = meta["calibration"]
    entry = next((e for e in cal_meta["workers"] if e["session"] == session and e["worker"] == wid), None)
    if entry is None:
        entry = {"session": session, "worker": wid, "first_s": cal["median_s"], "first_times_s": cal["times_s"],
                 "medians_s": []}
        cal_meta["workers"].append(entry)
    entry["medians_s"].append(cal["median_s"])
    entry["count"] = len(entry["medians_s"])
    meds = [m for e in cal_meta["workers"] for m in e["medians_s"]]
    cal_meta["median_s"] = float(np.median(meds))
    cal_meta["min_s"] = float(np.min(meds))
    cal_meta["max_s"] = float(np.max(meds))
    if "call_floor_s" in cal:  # the fastest calibration call of the run (harness/timing.py)
        _record_call_floor(meta, cal["call_floor_s"])


def _record_call_floor(meta: dict, floor_s: float) -> None:
    """Keep the smallest call floor of the run (a calibration's, or the sample after a unit) in run.json's record."""
    cal_meta = meta["calibration"]
    cal_meta["call_floor_s"] = min(floor_s, cal_meta.get("call_floor_s", math.inf))
    cal_meta["call_floor_samples"] = cal_meta.get("call_floor_samples", 0) + 1
    cal_meta["call_floor"] = timing.DESCRIPTION


def _schedule(cfg: RunConfig, units: _Units, journal: Journal, meta: dict, meta_path: Path, modules, bar) -> None:
    """Hand the units to worker processes, replace dead or hung workers, journal the rows."""
    if not units:
        return
    ctx = mp.get_context("spawn")
    cfg_dict = cfg.to_dict()
    nworkers = min(cfg.workers, units.remaining)
    next_wid = 0
    workers: list[_Worker] = []
    start_failures = 0
    session = len(meta.get("sessions", [])) - 1

    def spawn():
        nonlocal next_wid
        w = _Worker(ctx, cfg_dict, modules, next_wid)
        next_wid += 1
        workers.append(w)
        return w

    def record_lost(w: _Worker, message: str, status: str, requeue: bool = True):
        """The trial in flight on w is lost: record it, and put the rest of its unit back.

        A worker that died between trials costs the next trial of its unit (the one it was
        about to start), so a fault outside any solve cannot loop forever.
        """
        combo, todo = w.unit
        if w.current is None and todo:
            w.current = (todo[0], time.monotonic())
        if w.current is not None:
            idx, t0 = w.current
            trial = _TrialId(idx, suites.trial_seed(cfg.seed, combo.robot, combo.suite, idx))
            row = _row(combo, trial, status=status, time_s=time.monotonic() - t0, error=message)
            journal.add(combo.index, "trials", [row])
            bar.advance(1)
            if todo and todo[0] == idx:
                todo.popleft()
        w.current = None
        if not requeue:
            return
        if todo:
            units.appendleft((combo, list(todo)))
        w.unit = None

    for _ in range(nworkers):
        spawn()
    try:
        while units or any(w.unit is not None for w in workers):
            for w in workers:
                if w.ready and w.unit is None and units:
                    combo, indices = units.popleft()
                    w.unit = (combo, deque(indices))
                    w.conn.send({"combo": (combo.index, combo.robot, combo.solver, combo.suite),
                                 "indices": list(indices)})
            ready = mp_wait([w.conn for w in workers] + [w.proc.sentinel for w in workers], timeout=0.1)
            ready_set = set(ready)
            for w in list(workers):
                if w.conn not in ready_set and w.proc.sentinel not in ready_set:
                    continue
                dead = False
                try:
                    while w.conn.poll():
                        msg = w.conn.recv()
                        kind = msg[0]
                        if kind in ("ready", "calib"):
                            if kind == "ready":
                                w.ready = True
                                start_failures = 0
                            _record_calibration(meta, session, w.wid, msg[1])
                            report.write_json(meta_path, meta)
                        elif kind == "floor":
                            _record_call_floor(meta, msg[1])
                        elif kind == "fatal":
                            raise RunError(f"a worker process could not start: {msg[1]}")
                        elif kind == "start":
                            w.current = (msg[1], time.monotonic())
                        elif kind == "tick":
                            if w.current is not None:
                                w.current = (w.current[0], time.monotonic())
                        elif kind == "lost":
                            w.current = (msg[1], time.monotonic())
                            record_lost(w, msg[2], "error", requeue=False)
                        elif kind == "row":
                            _, idx, row, hrows, frows = msg
                            combo, todo = w.unit
                            journal.add(combo.index, "hist", hrows)
                            journal.add(combo.index, "frames", frows)
                            journal.add(combo.index, "trials", [row])
                            if todo and todo[0] == idx:
                                todo.popleft()
                            w.current = None
                            bar.advance(1, f"{combo.robot} {combo.solver} {combo.suite}")
                        elif kind == "done":
                            w.unit = None
                            w.current = None
                except (EOFError, OSError):
                    dead = True
                if not dead and not w.proc.is_alive():
                    dead = True
                if dead:
                    w.proc.join(5)
                    code = w.proc.exitcode
                    workers.remove(w)
                    w.conn.close()
                    if not w.ready:
                        start_failures += 1
                        if start_failures >= 3:
                            raise RunError(f"worker processes die at start ({_exit_text(code)})")
                    elif w.unit is not None:
                        record_lost(w, f"worker process died ({_exit_text(code)}) while running this trial", "error")
                    spawn()
            now = time.monotonic()
            for w in list(workers):
                if w.current is None:
                    continue
                combo = w.unit[0]
                limit = cfg.timeout + max(HARD_LIMIT_GRACE, cfg.timeout)
                if now - w.current[1] > limit:
                    w.kill()
                    workers.remove(w)
                    record_lost(w, f"solve overran --timeout {cfg.timeout:g} s and ignored its deadline; "
                                   f"worker killed and replaced", "timeout")
                    spawn()
            journal.flush()
    finally:
        for w in workers:
            w.stop()
        deadline = time.monotonic() + 2.0
        for w in workers:
            w.proc.join(max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.kill()


# --- finishing ----------------------------------------------------------------------------------

def finalize(out: Path, cfg: RunConfig, combos: list[Combo], journal: Journal) -> None:
    """Write trials.csv, summary.csv, histories.csv and frames.csv from the journal, sorted, atomically."""
    want_frames = "trajectory" in cfg.suites
    ntr = len(TRIAL_COLUMNS)
    with report.AtomicWriter(out / "trials.csv") as ft, report.AtomicWriter(out / "summary.csv") as fs, \
            report.AtomicWriter(out / "histories.csv") as fh, \
            (report.AtomicWriter(out / "frames.csv") if want_frames else _Null()) as ff:
        wt, ws, wh = (csv.writer(f, lineterminator="\n") for f in (ft, fs, fh))
        wt.writerow(TRIAL_COLUMNS)
        ws.writerow(report.SUMMARY_COLUMNS)
        wh.writerow(HISTORY_COLUMNS)
        wf = csv.writer(ff, lineterminator="\n") if want_frames else None
        if wf:
            wf.writerow(FRAME_COLUMNS)
        for c in combos:
            by_trial: dict[int, list[str]] = {}
            for r in journal.rows(c.index, "trials", ntr):
                by_trial.setdefault(int(r[3]), r)
            missing = [i for i in range(cfg.n) if i not in by_trial]
            if missing:
                raise RunError(f"run incomplete: {c.robot} {c.solver} {c.suite} lacks trials {missing[:5]}")
            rows = [by_trial[i] for i in range(cfg.n)]
            wt.writerows(rows)
            s = report.summarize([dict(zip(TRIAL_COLUMNS, r)) for r in rows])
            ws.writerow([report.fmt(s[k]) for k in report.SUMMARY_COLUMNS])
            for kind, w, ncols in (("hist", wh, len(HISTORY_COLUMNS)), ("frames", wf, len(FRAME_COLUMNS))):
                if w is None:
                    continue
                seen: dict[tuple[int, int], list[str]] = {}
                for r in journal.rows(c.index, kind, ncols):
                    seen.setdefault((int(r[3]), int(r[4])), r)
                w.writerows(seen[k] for k in sorted(seen))


class _Null:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False
