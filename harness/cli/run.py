"""``ikbench run``: the command line of :func:`harness.run.run`, and of ``--resume``."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import robots
import solvers
from robots.errors import InputError, RunError

from ..reports import table
from ..reports.fmt import safe
from ..rundir import lock
from ..rundir.io import discard_pending
from ..rundir.meta import RunMeta
from ..rundir.reader import not_a_run
from ..run import config, run
from ..run.specs import unique_labels
from ..task import suites
from . import benchfile
from .args import bounded_float, bounded_int, names, solver_tokens

TOL_TEXT = {"default": "1e-4 m, 1e-3 rad", "strict": "1e-5 m, 1e-4 rad", "loose": "5e-3 m, 0.05 rad"}
RUN_RESULT_OPTIONS = ("robots", "solvers", "suites", "n", "seed", "start", "tol_pos", "tol_rot", "strict", "tol",
                      "protocol", "searches", "budget_ms", "quick", "sim", "sim_n", "control_hz", "realtime",
                      "timeout", "max_iters", "batch", "out", "config", "package_path", "allow_collisions", "srdf")
TOL_OPTIONS = ("tol", "strict", "tol_pos", "tol_rot")


def add_subcommand(sub) -> None:
    """Register ``ikbench run``."""
    p = sub.add_parser("run", help="run the benchmark: robots x solvers x suites x n trials",
                       description="Run robots x solvers x suites x n trials and write trials.csv, summary.csv, "
                                   "run.json (and histories.csv, frames.csv) into DIR.")
    p.add_argument("--config", metavar="FILE",
                   help="a benchmark file (TOML): robots, solvers with parameters and labels, suites, options; "
                        "the flags given here override it")
    p.add_argument("--robots", type=names, metavar="R,..",
                   help=f"robots: built-in names ({', '.join(robots.names())}), all, or model files, each "
                        f"with an optional :ee site or link (arm.urdf:tool0) (default: {','.join(config.DEFAULT_ROBOTS)})")
    p.add_argument("--package-path", type=names, action="append", metavar="DIR",
                   help="where a URDF's package:// meshes are found (repeatable or comma-separated); "
                        "URDFs given by path then keep their geometry")
    p.add_argument("--solvers", type=solver_tokens, metavar="S,..",
                   help="solvers or groups: all (default; every available solver that supports each robot), peers, "
                        "own; name(key=value,...) sets parameters (ikbench list --params NAME)")
    p.add_argument("--suites", type=names, metavar="X,..",
                   help=f"suites of {', '.join(suites.SUITES)} (default: {','.join(suites.DEFAULT_SUITES)})")
    p.add_argument("--n", type=bounded_int(config.MAX_N), metavar="N",
                   help=f"trials per robot x solver x suite (default {config.DEFAULT_N}; at most {config.MAX_N})")
    p.add_argument("--sim", choices=config.SIM_MODES,
                   help="how the sim suites move the arm: dynamic (default; MuJoCo with gravity, position actuators "
                        "tracking the command) or kinematic (q += the command)")
    p.add_argument("--control-hz", type=bounded_float(config.MAX_CONTROL_HZ, " Hz"), metavar="HZ",
                   help=f"control rate of the sim suites [Hz] (default {config.DEFAULT_CONTROL_HZ:g}; sim-servo runs at "
                        f"{suites.SERVO_HZ:g})")
    p.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=None,
                   help="sim suites: apply each command after the solver's measured compute time, and keep the previous "
                        "command when a solve takes the whole period (a missed deadline) (default: on; --no-realtime "
                        "acts at once, as if solving took no time: deterministic episodes)")
    p.add_argument("--sim-n", type=bounded_int(config.MAX_N), metavar="N",
                   help=f"episodes per robot x solver x sim suite (default: --n if given, else {config.DEFAULT_SIM_N}; "
                        f"{config.QUICK_SIM_N} with --quick)")
    p.add_argument("--seed", type=bounded_int(config.MAX_SEED, low=0), metavar="S",
                   help="run seed (default 0; at most 2^63 - 1)")
    p.add_argument("--start", choices=suites.STARTS, help="start configurations: random (default) or home")
    p.add_argument("--tol-pos", type=bounded_float(config.MAX_TOL_POS, " m"), metavar="M",
                   help=f"position tolerance [m] (default 1e-4; at most {config.MAX_TOL_POS:g})")
    p.add_argument("--tol-rot", type=bounded_float(config.MAX_TOL_ROT, " rad"), metavar="RAD",
                   help="rotation tolerance [rad] (default 1e-3; at most pi)")
    p.add_argument("--tol", choices=tuple(config.TOLERANCES), metavar="PRESET",
                   help="tolerance preset: default (1e-4 m, 1e-3 rad), strict (1e-5 m, 1e-4 rad, TRAC-IK's), "
                        "loose (5e-3 m, 0.05 rad, the cuRobo and PyRoki papers')")
    p.add_argument("--strict", action="store_true", default=None, help="the same as --tol strict")
    p.add_argument("--protocol", choices=config.PROTOCOLS,
                   help="single: one search per target; searches (default): every solver gets --searches searches "
                        "from the same seeded starts; time: the same --budget-ms per target")
    p.add_argument("--searches", type=bounded_int(config.MAX_SEARCHES), metavar="N",
                   help=f"searches per target under --protocol searches (default {config.DEFAULT_SEARCHES})")
    p.add_argument("--budget-ms", type=bounded_float(config.MAX_BUDGET_MS, " ms"), metavar="MS",
                   help=f"time per target under --protocol time [ms] (default {config.DEFAULT_BUDGET_MS:g}; at most "
                        "--timeout); machine-dependent")
    p.add_argument("--max-iters", type=bounded_int(config.MAX_ITERS), metavar="K",
                   help=f"iteration cap per search (default {config.DEFAULT_MAX_ITERS})")
    p.add_argument("--workers", type=bounded_int(config.MAX_WORKERS), metavar="K",
                   help=f"worker processes (default: cores, {os.cpu_count()}; at most {config.MAX_WORKERS})")
    p.add_argument("--out", metavar="DIR", help="output directory (default results/runs/<UTC timestamp>)")
    p.add_argument("--quick", action="store_true", default=None, help=f"n={config.QUICK_N}: a smoke run of a minute or less")
    p.add_argument("--timeout", type=bounded_float(config.MAX_TIMEOUT, " s"), metavar="S",
                   help=f"per-solve time budget [s] (default {config.DEFAULT_TIMEOUT:g}); a solver that ignores it "
                        "is killed with its worker")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted or killed run in DIR (its own arguments)")
    p.add_argument("--batch", action="store_true", default=None, help="solve each unit's point-suite trials in one solve_batch call (lm-fast: over every core)")
    p.add_argument("--executor", choices=config.EXECUTORS, help="local (default) or dask (scale-out work)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="dask scheduler address, e.g. tcp://host:8786 (with --executor dask; default "
                        "$DASK_SCHEDULER_ADDRESS, else a LocalCluster of --workers processes)")
    p.add_argument("--allow-collisions", action="store_true", default=None,
                   help="success without its collision part (pose and limits only), targets drawn as before "
                        "collisions were checked; the collision columns are still filled")
    p.add_argument("--srdf", metavar="FILE",
                   help="an SRDF file whose disabled collision pairs are not checked, for the one robot given by "
                        "path (or the one robot of the run); a benchmark file gives each robot its own (srdf = ...)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_run)


def check_out(out: Path) -> None:
    """RunError when ``out`` cannot become a run directory, as far as can be told without its lock (it is a
    file, or it cannot be made); writes nothing. Whether it already holds a run is decided under the lock
    (:func:`harness.run.loop.check_new`)."""
    if out.exists():
        if not out.is_dir():
            raise RunError(f"--out {out}: exists and is not a directory")
        return
    probe_dir = out.parent
    while not probe_dir.exists():
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        raise RunError(f"--out {out}: not writable ({probe_dir} is not a directory)")
    try:
        probe = tempfile.mkdtemp(prefix=".ikbench-probe-", dir=probe_dir)
        os.rmdir(probe)
    except OSError as e:
        raise RunError(f"--out {out}: not writable ({probe_dir}: {e.strerror or e})") from None


def _default_out() -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    base = Path("results") / "runs" / stamp
    out, k = base, 1
    while out.exists():
        out = base.with_name(f"{stamp}-{k}")
        k += 1
    return out


def _check_text_options(args) -> None:
    """InputError for an empty --out, --resume or --scheduler (an empty path is not "here")."""
    for opt, what in (("out", "a directory"), ("resume", "a run directory"),
                      ("scheduler", "an address such as tcp://host:8786")):
        v = getattr(args, opt, None)
        if v is not None and not v.strip():
            raise InputError(f"--{opt}: empty value {v!r}; give {what}")


def merge_file(args):
    """``args`` with what the benchmark file of ``--config`` gives where no flag was given; the file's
    robots and solvers as ``args.file_robots`` / ``args.file_solvers`` (None without a file)."""
    args = argparse.Namespace(**vars(args))
    args.package_path = [d for group in (args.package_path or []) for d in group]
    args.file_robots = args.file_solvers = None
    if not getattr(args, "config", None):
        return args
    bf = benchfile.read(args.config, package_path=args.package_path or None)
    opts = dict(bf.options)
    if any(getattr(args, k) not in (None, False) for k in TOL_OPTIONS):
        for k in TOL_OPTIONS:
            opts.pop(k, None)
    if args.n is not None or args.quick:
        opts.pop("n", None)
        opts.pop("quick", None)
        if args.sim_n is None:
            opts.pop("sim_n", None)
    for dest, value in opts.items():
        given = getattr(args, dest, None)
        if given is None or (given is False and dest != "realtime"):  # --no-realtime is a choice, not unset
            setattr(args, dest, value)
    protocol = args.protocol or config.DEFAULT_PROTOCOL
    if protocol != "searches" and "searches" in opts and args.searches == opts["searches"]:
        args.searches = None  # the file's, for a protocol the flags replaced
    if protocol != "time" and "budget_ms" in opts and args.budget_ms == opts["budget_ms"]:
        args.budget_ms = None
    if args.robots is None and bf.robots:
        args.file_robots = (bf.robots, bf.fixed_labels)
    if args.solvers is None and bf.solvers:
        args.file_solvers = bf.solvers
    return args


def run_config(args):
    """(RunConfig, out Path) from the parsed ``ikbench run`` options and ``--config`` file; InputError on
    bad input."""
    _check_text_options(args)
    args = merge_file(args)
    if args.scheduler is not None and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if args.strict and args.tol not in (None, "strict"):
        raise InputError(f"--strict means --tol strict; do not combine it with --tol {args.tol}")
    preset = "strict" if args.strict else args.tol
    if preset is not None and (args.tol_pos is not None or args.tol_rot is not None):
        raise InputError(f"--{'strict' if args.strict else 'tol ' + preset} sets the tolerances "
                         f"({TOL_TEXT[preset]}); do not combine it with --tol-pos/--tol-rot")
    protocol = args.protocol or config.DEFAULT_PROTOCOL
    if args.searches is not None and protocol != "searches":
        raise InputError(f"--searches is for --protocol searches, not {protocol}")
    if args.budget_ms is not None and protocol != "time":
        raise InputError(f"--budget-ms is for --protocol time, not {protocol}")
    if args.quick and args.n is not None:
        raise InputError(f"--quick sets n={config.QUICK_N}; do not combine it with --n")
    config.load_plugins()
    if args.file_robots is not None:
        refs, fixed = args.file_robots
        robots_ = tuple(unique_labels(refs, fixed=fixed))
    else:
        robots_ = config.resolve_robots(args.robots if args.robots is not None else config.DEFAULT_ROBOTS, args.package_path)
    if args.file_solvers is not None:
        solvers_ = config.unique_solvers(args.file_solvers)
    else:
        solvers_ = config.resolve_solvers(args.solvers if args.solvers is not None else ["all"])
    suites_ = tuple(dict.fromkeys(suites.check_suite(s) for s in (args.suites if args.suites is not None
                                                                 else suites.DEFAULT_SUITES)))
    if not robots_:
        raise InputError("--robots is empty")
    if not solvers_:
        raise InputError("--solvers names no solver")
    if not suites_:
        raise InputError("--suites is empty")
    if getattr(args, "srdf", None):
        robots_ = _with_srdf(robots_, args.srdf)
    tol_pos, tol_rot = config.TOLERANCES[preset or "default"]
    if args.sim_n is not None:
        sim_n = args.sim_n
    else:
        sim_n = config.QUICK_SIM_N if args.quick else (args.n or config.DEFAULT_SIM_N)
    cfg = config.RunConfig(
        robots=robots_, solvers=solvers_, suites=suites_,
        n=config.QUICK_N if args.quick else (args.n or config.DEFAULT_N),
        seed=args.seed if args.seed is not None else 0, start=args.start or "random",
        tol_pos=args.tol_pos if args.tol_pos is not None else tol_pos,
        tol_rot=args.tol_rot if args.tol_rot is not None else tol_rot,
        strict=preset == "strict", max_iters=args.max_iters or config.DEFAULT_MAX_ITERS,
        protocol=protocol, searches=args.searches or config.DEFAULT_SEARCHES,
        budget_ms=args.budget_ms if args.budget_ms is not None else config.DEFAULT_BUDGET_MS,
        timeout=args.timeout if args.timeout is not None else config.DEFAULT_TIMEOUT,
        workers=args.workers or (os.cpu_count() or 1), batch=bool(args.batch), executor=args.executor or "local",
        scheduler=args.scheduler, sim=args.sim or config.DEFAULT_SIM,
        sim_n=sim_n if any(suites.is_sim(x) for x in suites_) else None,
        control_hz=args.control_hz if args.control_hz is not None else config.DEFAULT_CONTROL_HZ,
        realtime=args.realtime if args.realtime is not None else config.DEFAULT_REALTIME,
        allow_collisions=bool(getattr(args, "allow_collisions", None)))
    out = Path(args.out) if args.out else _default_out()
    return cfg, out


def _with_srdf(refs, srdf: str):
    """The robots with ``--srdf FILE`` given to the one robot by path (else the run's one robot)."""
    import dataclasses

    p = Path(srdf).expanduser()
    if not p.is_file():
        raise InputError(f"--srdf {srdf}: no such file")
    by_path = [i for i, r in enumerate(refs) if r.path is not None]
    pick = by_path if by_path else list(range(len(refs)))
    if len(pick) != 1:
        raise InputError(f"--srdf {srdf}: applies to one robot, and the run has {len(pick)} "
                         f"{'given by path' if by_path else 'robots'}; give each its own in a benchmark file "
                         "([[robot]] srdf = \"...\")")
    out = list(refs)
    out[pick[0]] = dataclasses.replace(refs[pick[0]], srdf=str(p.resolve()))
    out[pick[0]].load()  # an SRDF that does not parse: now
    return tuple(out)


def resume_config(args):
    """(RunConfig, out Path) of ``--resume DIR``: the run's own arguments, with --workers, --executor and
    --scheduler if given (where trials run does not change them)."""
    given = [o for o in RUN_RESULT_OPTIONS if getattr(args, o, None) is not None and getattr(args, o) is not False]
    if given:
        raise InputError(f"--resume continues a run with its own arguments; only --workers, --executor and "
                         f"--scheduler may be given with it "
                         f"(got --{given[0].replace('_', '-')})")
    _check_text_options(args)
    out = Path(args.resume)
    meta_path = out / "run.json"
    if not meta_path.is_file():
        raise not_a_run(out, "has no run.json", "--resume")
    try:
        meta = RunMeta.read(meta_path)
        cfg_d = dict(meta.data["args"])
    except (RunError, KeyError, TypeError, ValueError) as e:
        raise RunError(f"--resume {out}: run.json is not an ikbench run ({type(e).__name__}: {e})") from None
    plan_ = meta.data.get("plan")
    if meta.status != "complete" and not (isinstance(plan_, list) and plan_ and all(
            isinstance(c, list) and len(c) == 3 and all(isinstance(x, str) for x in c) for c in plan_)):
        raise RunError(f"--resume {out}: run.json has no plan (its list of robot x solver x suite), so it cannot "
                       f"be continued; start a new run")
    config.load_plugins()
    if args.workers:
        cfg_d["workers"] = args.workers
    if args.executor:
        cfg_d["executor"] = args.executor
        if args.executor != "dask":
            cfg_d["scheduler"] = None
    if args.scheduler is not None:
        cfg_d["scheduler"] = args.scheduler
    try:
        cfg = config.RunConfig.from_dict(cfg_d)
    except (TypeError, KeyError) as e:
        raise RunError(f"--resume {out}: run.json arguments are not usable ({e})") from None
    for s in cfg.solvers:
        if s.use not in solvers.REGISTRY:
            plugins = [m for m in meta.plugins if isinstance(m, str)]
            loaded = set(config.load_plugins())
            if plugins and not set(plugins) <= loaded:
                raise RunError(f"--resume {out}: solver {s.use!r} of this run is not registered here; run.json names "
                               f"the plugin module(s) {', '.join(plugins)}: set "
                               f"{config.PLUGINS_ENV}={','.join(plugins)} (and PYTHONPATH) as for the run")
        s.cls()
    if not os.access(out, os.W_OK):
        raise RunError(f"--resume {out}: not writable")
    return cfg, out


def resumable(out: Path) -> bool:
    """True when ``out`` holds a run.json that ``--resume`` can continue."""
    try:
        meta = RunMeta.read(out / "run.json")
    except RunError:
        return False
    return meta.status in ("running", "interrupted", "failed") and isinstance(meta.data.get("plan"), list)


def resume_advice(out: Path) -> str:
    """How to go on after a failure: ``--resume`` only where there is a run to resume."""
    if resumable(out):
        return f"once fixed, continue with ikbench run --resume {out}"
    return f"no run was recorded in {out} (no run.json); once fixed, start the run again"


def unstable_warnings(out: Path) -> list[str]:
    """One line per robot whose simulation became unstable in some episode of the run in ``out``: how many,
    with which solvers, and the first reason."""
    import csv

    from ..rundir.schema import TRIALS

    per: dict[str, list] = {}
    try:
        with open(out / TRIALS, newline="") as f:
            for r in csv.DictReader(f):
                if not suites.is_sim(r["suite"]):
                    continue
                c = per.setdefault(r["robot"], [0, 0, set(), ""])
                c[1] += 1
                if r["status"] == "unstable":
                    c[0] += 1
                    c[2].add(r["solver"])
                    c[3] = c[3] or r["error"]
    except (OSError, KeyError, csv.Error):
        return []
    return [f"warning: robot {robot}: {k} of {n} sim episodes unstable ({', '.join(sorted(who))}; status unstable "
            f"in trials.csv): {why}" for robot, (k, n, who, why) in sorted(per.items()) if k]


def cmd_run(args) -> int:
    """``ikbench run``: the directory's lock is taken before anything in it is read (its run.json on resume,
    whether it is empty) and held until the report is printed."""
    if args.resume is not None:
        _check_text_options(args)
        out = Path(args.resume)
        if not out.is_dir():
            raise not_a_run(out, "has no run.json", "--resume")
        with lock.RunLock(out, "--resume", create=False):
            cfg, out = resume_config(args)
            return _run(args, cfg, out)
    cfg, out = run_config(args)
    check_out(out)
    with lock.RunLock(out, "--out"):
        return _run(args, cfg, out)


def _run(args, cfg, out: Path) -> int:
    t0 = time.monotonic()
    try:
        res = run(cfg, out, resume=args.resume is not None, progress=not args.no_progress,
                  say=lambda line: print(line, file=sys.stderr))
    except KeyboardInterrupt:
        discard_pending()
        if resumable(out):
            print(safe(f"ikbench: interrupted; continue with: ikbench run --resume {out}"), file=sys.stderr)
        else:
            print("ikbench: interrupted before the run started; nothing to resume", file=sys.stderr)
        return 130
    except OSError as e:  # a full disk or a directory removed under the run: say so in one line
        where = e.filename or out
        raise RunError(f"cannot write {where}: {e.strerror or e}; " + resume_advice(out)) from None
    except MemoryError:
        raise RunError(f"out of memory (--n {cfg.n}, --workers {cfg.workers}); " + resume_advice(out)) from None
    for s in res.skipped:
        print(safe(f"note: skipped {s['solver']} on {s['robot']}: {s['reason']}"), file=sys.stderr)
    if res.already_complete:
        print(safe(f"run {out} is already complete; nothing to do"), file=sys.stderr)
    for line in unstable_warnings(out):
        print(safe(line), file=sys.stderr)
    print(table.report(out))
    print(safe(f"wrote {out} ({res.trials} trials in {time.monotonic() - t0:.1f} s)"), file=sys.stderr)
    return 0
