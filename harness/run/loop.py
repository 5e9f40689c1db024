"""The run loop: robots x solvers x suites x n trials, through an executor, streamed to disk.

How a run goes:

1. :func:`harness.run.plan.plan` resolves the robots, solvers and suites, and skips (with the
   reason) every solver that is unavailable here or does not support a robot.
2. The trials are cut into units (one robot x solver x suite, a run of trial indices) and
   handed to an executor (:mod:`harness.run.executors`: worker processes here, or Dask).
   Each worker first times the calibration (:mod:`harness.run.timing`; again between units
   every few seconds, since the load of a shared machine drifts), then, per trial: draws the
   trial from its own seed (before timing), times the solve alone (one warm-up solve per
   solver and robot in each worker is dropped), and re-checks the returned q with an
   independent MuJoCo FK (:mod:`harness.task.check`): that decides ``success``.
3. Faults cost only their own trials. A solver that raises or returns a non-finite q gives
   status ``error`` with the message; one that overruns ``timeout`` gets ``deadline_ns`` and
   should stop itself (status ``timeout``); one that ignores it is abandoned with its worker
   past the hard limit, and the worker is replaced.
4. Rows stream into a journal (:mod:`harness.run.journal`) as trials finish, so memory stays
   bounded. A run that was interrupted or killed continues with ``resume=True`` (``ikbench run
   --resume DIR``). At the end, trials.csv, summary.csv, histories.csv and frames.csv are
   written sorted (robot, solver, suite, trial) and atomically, then run.json, then the
   journal is removed.

Determinism: a trial depends only on (seed, robot, suite, index), and solvers get
``seed=trial.seed``; so the same arguments give the same trials.csv apart from the time
columns, whatever the worker count, the executor, or an interruption and resume.

Solvers registered in a plugin module (the environment variable ``IKBENCH_PLUGINS``, a
comma-separated list of importable modules) are imported in the parent and every worker;
so is the module of every solver class in the plan.
"""

from __future__ import annotations

import csv
import shutil
import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from robots.errors import RunError

from ..reports.fmt import safe
from ..rundir.io import AtomicWriter, NoFile, discard_pending, fmt, remove_stale_tmp
from ..rundir.lock import LOCK, RunLock
from ..rundir.meta import RunMeta
from ..rundir.schema import FRAME_COLUMNS, HISTORY_COLUMNS, RUN_JSON, SUMMARY_COLUMNS, TRIAL_COLUMNS
from ..rundir.stats import Summary
from ..task import suites
from . import executors
from .config import RunConfig, load_plugins
from .journal import JOURNAL, SORT_ROWS, Journal
from .machine import git_commit, machine, versions
from .plan import Combo, Units, plan
from .progress import Progress
from .specs import file_change, full_params, robot_record
from .timing import DESCRIPTION, one_line


@dataclass
class RunOutcome:
    """What :func:`run` did: the directory, trials run in this session, and the notes."""

    out: Path
    trials: int
    combos: int
    skipped: list = field(default_factory=list)
    resumed: bool = False
    already_complete: bool = False


PROTOCOL_NOTES = {
    "single": "one search per target from the trial's start, run to the per-search cap; a solver's own restarts "
              "off",
    "searches": "up to the same number of searches per target for every solver, each from the same seeded "
                "sequence of starts (the trial's start, then uniform inside the limits) and within the same "
                "per-search cap; a solver that takes a start sequence gets them all in one call, any other one "
                "search per call; deterministic",
    "time": "the same wall-clock budget per target for every solver, searched from the same seeded starts; an "
            "answer from a call that ended past the budget fails (over_budget); depends on the machine and its "
            "load: never gate exact rules on it",
}


def protocol_record(cfg: RunConfig) -> dict:
    """run.json's record of the protocol: its rules and the one budget every solver gets."""
    d = {"name": cfg.protocol, "note": PROTOCOL_NOTES[cfg.protocol], "max_iters_per_search": cfg.max_iters,
         "starts": "search 0 from the trial's start, search k >= 1 from numpy.random.default_rng([trial seed, "
                   "k]) uniform inside the joint limits, for every solver",
         "failed_trials": "the best answer over the trial's searches: inside the limits first, then the lowest "
                          "max(pos_err / tol_pos, rot_err / tol_rot); empty where a solver returns none"}
    if cfg.protocol == "searches":
        d["searches"] = cfg.searches
    if cfg.protocol == "time":
        d["budget_ms"] = cfg.budget_ms
    if any(suites.is_sim(x) for x in cfg.suites):
        from ..task import paths

        rates = {x: suites.control_hz(x, cfg.control_hz) for x in cfg.suites if suites.is_sim(x)}
        d["sim"] = {"mode": cfg.sim, "episodes": cfg.sim_n, "control_hz": cfg.control_hz,
                    "control_dt_s": 1.0 / cfg.control_hz, "suite_control_hz": rates,
                    "realtime": cfg.realtime, "realtime_suites": [x for x in cfg.suites if x in suites.REALTIME_SUITES],
                    "reach_s": paths.SIM_REACH_S, "track_band": list(paths.TRACK_BAND),
                    "flip_speed": paths.FLIP_SPEED,
                    "note": "in every protocol, an episode's solver makes one step (differential methods) or one "
                            "search warm-started at the measured q (any other) per control period; the command is "
                            "scaled into the velocity limits"
                            + ("; in real time each command acts after the solver's measured compute time and a "
                               "solve as long as the period misses its deadline (the arm keeps the previous "
                               "command), so the episodes depend on the machine's speed and load"
                               if cfg.realtime or any(x in suites.REALTIME_SUITES for x in cfg.suites) else "")}
    return d


MANY_LOCKED = 3  # more locked joints than this are reported in one line


def loading_notes(record: dict) -> list[str]:
    """One line per note of what loading changed or assumed, per robot of run.json's ``robots``; the
    joints locked off the end effector's chain in one line when there are many."""
    out = []
    for label, rec in sorted(record.items()):
        notes = [n for n in rec.get("notes", []) if isinstance(n, str)]
        off = [n for n in notes if "is off the chain to the end effector" in n]
        if len(off) > MANY_LOCKED:
            names = [n.split("'")[1] for n in off if n.count("'") >= 2]
            notes = [n for n in notes if n not in off]
            notes.insert(0, f"{len(off)} joints off the chain to the end effector locked at their home keyframe "
                            f"or reference values ({', '.join(names[:4])}, ...; run.json has each)")
        out += [f"note: robot {label}: {n}" for n in notes]
    return out


COLLISION_RULE = ("success: the pose within tolerance, q inside the joint limits, and, where the robot has a "
                  "collision model, the answer penetrating neither the arm itself nor the suite's scene (MuJoCo's "
                  "mj_geomDistance on the pairs not excluded); the suites' targets and random starts drawn free of "
                  "collisions")
ALLOWED_RULE = ("success: the pose within tolerance and q inside the joint limits (--allow-collisions); the "
                "collision columns are measured but do not decide, and the targets are drawn as without collision "
                "checks")


def collisions_record(cfg: RunConfig) -> dict:
    """run.json's record of the success rule's collision part: the rule, and per robot its collision model
    (or that it has none; the robots' own records say what each is made of)."""
    models = {}
    for r in cfg.robots:
        robot = r.load()
        cm = robot.collision_model()
        models[r.label] = (f"{cm.summary()['self_pairs']} link pairs checked" if cm.active
                           else "none: collisions are not checked, the collision columns are empty")
    return {"allow_collisions": cfg.allow_collisions, "rule": ALLOWED_RULE if cfg.allow_collisions else COLLISION_RULE,
            "models": models, "check": "after the timed calls, on the answer kept; a solver's own collision checks "
                                       "(collision_free=true, collision constraints) are inside its timed call"}


def target_rejections(cfg: RunConfig) -> dict:
    """robot -> suite -> the draws rejected as in collision while making the run's trials of the point suites
    (``{drawn, rejected, rate}``); empty under --allow-collisions (no draw is rejected, except in a scene suite)."""
    out: dict = {}
    for r in cfg.robots:
        robot = None
        for suite in cfg.suites:
            if suites.is_sim(suite) or (cfg.allow_collisions and not suites.is_scene(suite)):
                continue
            robot = robot or r.load()
            cm = suites.collision_model(suite, robot)
            if not cm.active:
                continue
            n = cfg.n_for(suite)
            rejected = sum(suites.trial(suite, robot, i, cfg.seed, cfg.start, cm).rejected for i in range(n))
            out.setdefault(r.label, {})[suite] = {"trials": n, "drawn": n + rejected, "rejected": rejected,
                                                 "rate": rejected / (n + rejected)}
    return out


def _term_to_interrupt(signum, frame):
    raise KeyboardInterrupt


def run(cfg: RunConfig, out, *, resume: bool = False, progress: bool = True, say=None) -> RunOutcome:
    """Run (or, with ``resume``, continue) the benchmark into directory ``out``; ``say(line)``, when given,
    gets what loading each robot changed or assumed (:func:`loading_notes`), once, before the trials.

    The directory's lock (:class:`~harness.rundir.lock.RunLock`) is taken first and held to the end:
    whether ``out`` already holds a run is decided under it, so two runs started together into one
    directory cannot both pass that check.

    Raises:
        RunError: ``out`` is in use by another run, already holds a run (without ``resume``) or is not
            empty, or its plan differs on resume; with ``executor="dask"``, the scheduler cannot be
            reached (before anything is written).
    """
    out = Path(out)
    with RunLock(out, "--resume" if resume else "--out", create=not resume):
        if resume:
            check_model_files(out)
        else:
            check_new(out)
        load_plugins()
        combos, skipped = plan(cfg)
        if not combos:
            raise RunError("nothing to run: every solver was skipped on every robot ("
                           + "; ".join(f"{s['solver']} on {s['robot']}: {s['reason']}" for s in skipped) + ")")
        executor = executors.make(cfg)  # a Dask executor connects (or starts its LocalCluster) now
        try:
            return _locked_run(cfg, out, resume, progress, executor, combos, skipped, say)
        finally:
            executor.close()


def check_new(out: Path) -> None:
    """RunError unless ``out`` (whose lock this process holds) can become a new run directory: empty but for
    its lock."""
    if (out / RUN_JSON).exists():
        raise RunError(f"--out {out}: already holds a run; continue it with --resume {out} or choose another --out")
    if any(p.name != LOCK for p in out.iterdir()):
        raise RunError(f"--out {out}: exists and is not empty")


def robots_record(cfg: RunConfig) -> dict:
    """run.json's record of every robot, by label (:func:`harness.run.specs.robot_record`)."""
    return {r.label: robot_record(r, r.load()) for r in cfg.robots}


def solvers_record(cfg: RunConfig, combos: list[Combo]) -> dict:
    """run.json's record of every solver that runs, by label: the solver it uses and all its parameters,
    defaults included."""
    out = {}
    for label in sorted({c.solver for c in combos}):
        spec = cfg.solver(label)
        out[label] = {"use": spec.use, "family": solver_family(spec), "params": full_params(spec)}
    return out


def solver_family(spec) -> str:
    """The family of a configured solver (``restarts`` takes its inner solver's)."""
    try:
        return spec.make().family
    except Exception:  # noqa: BLE001 (a solver that cannot be built: its trials say why)
        return spec.cls().family


def _open_meta(cfg: RunConfig, out: Path, resume: bool, combos: list[Combo], skipped: list) -> RunMeta:
    """The run.json record of this session: a new run's, or the resumed run's with a new session."""
    if not resume:
        record = robots_record(cfg)
        out.mkdir(parents=True, exist_ok=True)
        meta = RunMeta.new(args=cfg.to_dict(), plan=[c.key for c in combos], skipped=skipped,
                           plugins=load_plugins(), machine=machine(), git=git_commit(), versions=versions(),
                           calibration=DESCRIPTION, workers=cfg.workers, protocol=protocol_record(cfg),
                           solvers=solvers_record(cfg, combos), robots=record)
        meta.data["collisions"] = collisions_record(cfg)
        return meta
    meta = RunMeta.read(out / "run.json")
    if meta.status != "complete":
        if not isinstance(meta.data.get("plan"), list):
            raise RunError(f"cannot resume {out}: its run.json has no plan (its list of robot x solver x suite); "
                           f"start a new run")
        if meta.plan != [c.key for c in combos]:
            raise RunError(f"cannot resume {out}: its combinations differ from what runs here now "
                           f"(solvers available then and now differ)")
        meta.begin_session(cfg.workers, git_commit())
    return meta


def check_model_files(out: Path) -> None:
    """RunError (one line) when a robot file of the run in ``out`` is gone or changed since it started."""
    meta = RunMeta.read(out / "run.json")
    changed = [why for label, rec in meta.robots.items() if (why := file_change(label, rec))]
    if changed and meta.status != "complete":
        raise RunError(f"cannot resume {out}: {changed[0]}; its trials would not be comparable")


def _locked_run(cfg, out: Path, resume: bool, progress: bool, executor, combos, skipped, say=None) -> RunOutcome:
    meta_path = out / "run.json"
    for d in (out, out / JOURNAL):  # what an atomic write killed with SIGKILL left behind
        remove_stale_tmp(d)
    meta = _open_meta(cfg, out, resume, combos, skipped)
    if meta.status == "complete":
        return RunOutcome(out, 0, len(combos), skipped, resumed=True, already_complete=True)
    if say is not None:
        for line in loading_notes(meta.robots or {}):
            say(line)
    meta.write(meta_path)
    old_term = None
    if hasattr(signal, "SIGTERM") and threading.current_thread() is threading.main_thread():
        old_term = signal.signal(signal.SIGTERM, _term_to_interrupt)  # until run.json says how the run ended
    try:
        remaining = _session(cfg, out, resume, progress, executor, combos, meta, meta_path)
    except KeyboardInterrupt:
        discard_pending()
        _end(meta, meta_path, "interrupted")
        raise
    except BaseException as e:  # a full disk, a lost scheduler, no memory: run.json says so, with the reason
        discard_pending()
        _end(meta, meta_path, "failed", one_line(e) if not isinstance(e, RunError) else " ".join(str(e).split()))
        raise
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    shutil.rmtree(out / JOURNAL, ignore_errors=True)
    return RunOutcome(out, remaining, len(combos), skipped, resumed=resume)


def _end(meta: RunMeta, meta_path: Path, status: str, reason: str | None = None) -> None:
    """Record how the session ended; on a full disk, overwrite run.json in place (no room for a new file)."""
    meta.end_session(status, reason)
    try:
        meta.write(meta_path)
    except OSError:
        try:
            meta.write_in_place(meta_path)
        except OSError:
            pass  # nothing more can be done; run.json still says "running", which resumes the same


def _session(cfg, out: Path, resume: bool, progress: bool, executor, combos, meta, meta_path) -> int:
    """Run the trials not in the journal yet, then write the result files; the trials run now."""
    journal = Journal(out)
    if resume:
        journal.recover()
        for note in journal.check(combos, cfg):
            print(safe(note), file=sys.stderr)
    n_of = {c.index: cfg.n_for(c.suite) for c in combos}
    units = Units(combos, cfg, lambda index: journal.done(index, n_of[index]), cfg.workers)
    remaining = units.remaining
    if remaining:
        compile_kernels(cfg, combos)
    modules = sorted({cfg.solver(c.solver).cls().__module__ for c in combos} | set(load_plugins()))
    modules = [m for m in modules if m != "__main__"]
    bar = Progress(remaining, enabled=progress)
    session = executors.Session(cfg, units, journal, meta, meta_path, modules, bar)
    try:
        executor.run(session)
    finally:
        try:
            journal.flush(force=True)
        finally:
            bar.close()
    finalize(out, cfg, combos, journal)
    if isinstance(meta.data.get("collisions"), dict):
        meta.data["collisions"]["targets"] = target_rejections(cfg)
    meta.end_session("complete")
    meta.write(meta_path)
    return remaining


def kernel_groups(cfg: RunConfig, combos: list[Combo]) -> list[str]:
    """The compiled kernel groups the run's solves call (:data:`solvers.compiled.GROUPS`): its solvers'
    (``Solver.kernels``, ``batch_kernels`` with ``--batch``), and the closed forms' wherever a robot has one
    (the ground truth of every trial there)."""
    from solvers.analytic import ARMS

    groups: list[str] = []
    for label in dict.fromkeys(c.solver for c in combos):
        cls = cfg.solver(label).cls()
        groups += list(cls.kernels) + (list(cls.batch_kernels) if cfg.batch else [])
    if any(cfg.robot(c.robot).load().name in ARMS or c.robot in ARMS for c in combos):
        groups.append("analytic")
    return list(dict.fromkeys(groups))


def compile_kernels(cfg: RunConfig, combos: list[Combo]) -> None:
    """Compile the run's kernels that numba has not cached yet before any trial, side by side in processes of
    their own, with a line on stderr saying what the first run costs (nothing when all are cached)."""
    from solvers import compiled

    groups = kernel_groups(cfg, combos)
    todo = compiled.missing(groups)
    if not todo:
        return
    print(f"ikbench run: compiling the kernels of {', '.join(todo)} (first run only: numba caches them)",
          file=sys.stderr, flush=True)
    done, seconds = compiled.prepare(todo, processes=cfg.workers)
    print(f"ikbench run: compiled in {seconds:.1f} s", file=sys.stderr, flush=True)


def finalize(out: Path, cfg: RunConfig, combos: list[Combo], journal: Journal, hold: int = SORT_ROWS) -> None:
    """Write trials.csv, summary.csv, histories.csv and frames.csv from the journal, sorted, atomically.

    Memory is bounded whatever n: a combination's trials are sorted in runs of ``hold`` rows (merged from
    temporary files of the journal) and its summary is exact with at most ``hold`` values of a column in
    memory (:class:`harness.rundir.stats.Summary`).
    """
    want_frames = any(x == "trajectory" or suites.is_sim(x) for x in cfg.suites)
    with AtomicWriter(out / "trials.csv") as ft, AtomicWriter(out / "summary.csv") as fs, \
            AtomicWriter(out / "histories.csv") as fh, \
            (AtomicWriter(out / "frames.csv") if want_frames else NoFile()) as ff:
        wt, ws, wh = (csv.writer(f, lineterminator="\n") for f in (ft, fs, fh))
        wt.writerow(TRIAL_COLUMNS)
        ws.writerow(SUMMARY_COLUMNS)
        wh.writerow(HISTORY_COLUMNS)
        wf = csv.writer(ff, lineterminator="\n") if want_frames else None
        if wf:
            wf.writerow(FRAME_COLUMNS)
        families = {label: solver_family(cfg.solver(label)) for label in {c.solver for c in combos}}
        for c in combos:
            n = cfg.n_for(c.suite)
            summary = Summary(journal.dir, hold, families[c.solver])
            try:
                missing: list[int] = []
                expect = 0
                for r in journal.sorted_trials(c.index, n, hold):
                    i = int(r[3])
                    if i > expect and len(missing) < 5:  # the first few missing indices, for the message
                        missing += range(expect, i)[:5 - len(missing)]
                    expect = i + 1
                    wt.writerow(r)
                    summary.add(dict(zip(TRIAL_COLUMNS, r)))
                missing += range(expect, n)[:max(0, 5 - len(missing))]
                if missing:
                    raise RunError(f"run incomplete: {c.robot} {c.solver} {c.suite} lacks trials {missing[:5]}")
                s = summary.result()
            finally:
                summary.close()
            ws.writerow([fmt(s[k]) for k in SUMMARY_COLUMNS])
            for kind, w, ncols in (("hist", wh, len(HISTORY_COLUMNS)), ("frames", wf, len(FRAME_COLUMNS))):
                if w is None:
                    continue
                seen: dict[tuple[int, int], list[str]] = {}
                for r in journal.rows(c.index, kind, ncols):
                    seen.setdefault((int(r[3]), int(r[4])), r)
                w.writerows(seen[k] for k in sorted(seen))
