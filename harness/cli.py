"""The ``ikbench`` command line.

Exit codes everywhere: 0 success, 1 a regression or failed gate, 2 bad input (one line on
stderr, no traceback, nothing written), 130 interrupted (a run can be continued with
``ikbench run --resume DIR``).

Subcommands register themselves on the subparsers in :func:`build_parser`: a module adds
one with ``add_subcommand(sub)``, whose parser sets ``func`` (args -> exit code).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import robots
import solvers
from robots.errors import IKBenchError, InputError, RunError

STRICT_TOL = (1e-5, 1e-4)  # [m], [rad]
DEFAULT_TOL = (1e-4, 1e-3)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors ("ikbench: error: ..."), exit code 2."""

    def error(self, message):
        print(f"ikbench: error: {message}", file=sys.stderr)
        sys.exit(2)


def cmd_list(args) -> int:
    from harness import suites

    print("robots:")
    for name in robots.names():
        r = robots.load(name)
        print(f"  {name:<10} {r.dof} dof  {r.description}")
    print("solvers:")
    for name in solvers.names():
        cls = solvers.get_class(name)
        ok, how = cls.available()
        state = "" if ok else f"  [unavailable: {how}]"
        peer = " (peer)" if cls.peer else ""
        print(f"  {name:<20} {cls.description}{peer}{state}")
    print("solver groups: all, " + ", ".join(sorted(solvers.GROUPS)))
    print("suites:")
    for s in suites.SUITES:
        default = "" if s in suites.DEFAULT_SUITES else "  (not in the default run)"
        print(f"  {s}{default}")
    return 0


# --- ikbench run ---------------------------------------------------------------------------

def _pos_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def _nonneg_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return v


def _pos_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def _names(text):
    return [t.strip() for t in text.split(",") if t.strip()]


RUN_RESULT_OPTIONS = ("robots", "solvers", "suites", "n", "seed", "start", "tol_pos", "tol_rot", "strict", "quick",
                      "timeout", "max_iters", "batch", "out")


def add_run(sub) -> None:
    from harness import runner, suites

    p = sub.add_parser("run", help="run the benchmark: robots x solvers x suites x n trials",
                       description="Run robots x solvers x suites x n trials and write trials.csv, summary.csv, "
                                   "run.json (and histories.csv, frames.csv) into DIR.")
    p.add_argument("--robots", type=_names, metavar="R,..", help=f"robots (default: all: {', '.join(robots.names())})")
    p.add_argument("--solvers", type=_names, metavar="S,..",
                   help="solvers or groups: all (default; every available solver that supports each robot), peers, own")
    p.add_argument("--suites", type=_names, metavar="X,..",
                   help=f"suites of {', '.join(suites.SUITES)} (default: {','.join(suites.DEFAULT_SUITES)})")
    p.add_argument("--n", type=_pos_int, metavar="N", help=f"trials per robot x solver x suite (default {runner.DEFAULT_N})")
    p.add_argument("--seed", type=_nonneg_int, metavar="S", help="run seed (default 0)")
    p.add_argument("--start", choices=suites.STARTS, help="start configurations: random (default) or home")
    p.add_argument("--tol-pos", type=_pos_float, metavar="M", help="position tolerance [m] (default 1e-4)")
    p.add_argument("--tol-rot", type=_pos_float, metavar="RAD", help="rotation tolerance [rad] (default 1e-3)")
    p.add_argument("--strict", action="store_true", default=None, help="tolerances 1e-5 m and 1e-4 rad")
    p.add_argument("--max-iters", type=_pos_int, metavar="K", help=f"iteration cap per solve (default {runner.DEFAULT_MAX_ITERS})")
    p.add_argument("--workers", type=_pos_int, metavar="K", help=f"worker processes (default: cores, {os.cpu_count()})")
    p.add_argument("--out", metavar="DIR", help="output directory (default results/runs/<UTC timestamp>)")
    p.add_argument("--quick", action="store_true", default=None, help=f"n={runner.QUICK_N}: a smoke run of a minute or less")
    p.add_argument("--timeout", type=_pos_float, metavar="S",
                   help=f"per-solve time budget [s] (default {runner.DEFAULT_TIMEOUT:g}); a solver that ignores it "
                        "is killed with its worker")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted or killed run in DIR (its own arguments)")
    p.add_argument("--batch", action="store_true", default=None, help="solve each unit's point-suite trials in one solve_batch call (lm-fast: over every core)")
    p.add_argument("--executor", choices=runner.EXECUTORS, help="local (default) or dask (scale-out work)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="dask scheduler address, e.g. tcp://host:8786 (with --executor dask; default "
                        "$DASK_SCHEDULER_ADDRESS, else a LocalCluster of --workers processes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_run)


def _check_out(out: Path) -> None:
    """RunError unless ``out`` can become a new run directory; writes nothing."""
    if out.exists():
        if not out.is_dir():
            raise RunError(f"--out {out}: exists and is not a directory")
        if (out / "run.json").exists():
            raise RunError(f"--out {out}: already holds a run; continue it with --resume {out} or choose another --out")
        if any(out.iterdir()):
            raise RunError(f"--out {out}: exists and is not empty")
        probe_dir = out
    else:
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


def run_config(args):
    """(RunConfig, out Path) from the parsed ``ikbench run`` options; InputError on bad input."""
    from harness import runner, suites

    if args.scheduler is not None and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if args.strict and (args.tol_pos is not None or args.tol_rot is not None):
        raise InputError("--strict sets the tolerances (1e-5 m, 1e-4 rad); do not combine it with --tol-pos/--tol-rot")
    if args.quick and args.n is not None:
        raise InputError("--quick sets n=20; do not combine it with --n")
    runner.load_plugins()
    robots_ = runner.resolve_robots(args.robots if args.robots is not None else robots.names())
    solvers_ = runner.resolve_solvers(args.solvers if args.solvers is not None else ["all"])
    suites_ = tuple(dict.fromkeys(suites.check_suite(s) for s in (args.suites if args.suites is not None
                                                                 else suites.DEFAULT_SUITES)))
    if not robots_:
        raise InputError("--robots is empty")
    if not solvers_:
        raise InputError("--solvers names no solver")
    if not suites_:
        raise InputError("--suites is empty")
    tol_pos, tol_rot = STRICT_TOL if args.strict else DEFAULT_TOL
    cfg = runner.RunConfig(
        robots=robots_, solvers=solvers_, suites=suites_,
        n=runner.QUICK_N if args.quick else (args.n or runner.DEFAULT_N),
        seed=args.seed if args.seed is not None else 0, start=args.start or "random",
        tol_pos=args.tol_pos if args.tol_pos is not None else tol_pos,
        tol_rot=args.tol_rot if args.tol_rot is not None else tol_rot,
        strict=bool(args.strict), max_iters=args.max_iters or runner.DEFAULT_MAX_ITERS,
        timeout=args.timeout if args.timeout is not None else runner.DEFAULT_TIMEOUT,
        workers=args.workers or (os.cpu_count() or 1), batch=bool(args.batch), executor=args.executor or "local",
        scheduler=args.scheduler)
    out = Path(args.out) if args.out else _default_out()
    return cfg, out


def resume_config(args):
    """(RunConfig, out Path) of ``--resume DIR``: the run's own arguments, with --workers, --executor and
    --scheduler if given (where trials run does not change them)."""
    import json

    from harness import runner

    given = [o for o in RUN_RESULT_OPTIONS if getattr(args, o, None) not in (None, False)]
    if given:
        raise InputError(f"--resume continues a run with its own arguments; only --workers, --executor and "
                         f"--scheduler may be given with it "
                         f"(got --{given[0].replace('_', '-')})")
    out = Path(args.resume)
    meta_path = out / "run.json"
    if not meta_path.is_file():
        raise RunError(f"--resume {out}: not a run directory (no run.json)")
    try:
        meta = json.loads(meta_path.read_text())
        cfg_d = dict(meta["args"])
    except (ValueError, KeyError, TypeError) as e:
        raise RunError(f"--resume {out}: run.json is not an ikbench run ({type(e).__name__}: {e})") from None
    runner.load_plugins()
    if args.workers:
        cfg_d["workers"] = args.workers
    if args.executor:
        cfg_d["executor"] = args.executor
        if args.executor != "dask":
            cfg_d["scheduler"] = None
    if args.scheduler is not None:
        cfg_d["scheduler"] = args.scheduler
    try:
        cfg = runner.RunConfig.from_dict(cfg_d)
    except (TypeError, KeyError) as e:
        raise RunError(f"--resume {out}: run.json arguments are not usable ({e})") from None
    for s in cfg.solvers:
        solvers.get_class(s)
    if not os.access(out, os.W_OK):
        raise RunError(f"--resume {out}: not writable")
    return cfg, out


def cmd_run(args) -> int:
    from harness import report, runner

    if args.resume is not None:
        cfg, out = resume_config(args)
    else:
        cfg, out = run_config(args)
        _check_out(out)
    t0 = time.monotonic()
    try:
        res = runner.run(cfg, out, resume=args.resume is not None, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"ikbench: interrupted; continue with: ikbench run --resume {out}", file=sys.stderr)
        return 130
    except OSError as e:  # a full disk or a directory removed under the run: say so in one line
        where = e.filename or out
        raise RunError(f"cannot write {where}: {e.strerror or e}; once fixed, continue with "
                       f"ikbench run --resume {out}") from None
    for s in res.skipped:
        print(f"note: skipped {s['solver']} on {s['robot']}: {s['reason']}", file=sys.stderr)
    if res.already_complete:
        print(f"run {out} is already complete; nothing to do", file=sys.stderr)
    print(report.report(out))
    print(f"wrote {out} ({res.trials} trials in {time.monotonic() - t0:.1f} s)", file=sys.stderr)
    return 0


# --- ikbench report ------------------------------------------------------------------------

def add_report(sub) -> None:
    p = sub.add_parser("report", help="print a run's summary table",
                       description="Print the summary table of run DIR, sorted by robot, then success rate.")
    p.add_argument("dir", metavar="DIR", help="a run directory written by ikbench run")
    p.add_argument("--html", action="store_true", help="also write DIR/report.html, a self-contained page")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from harness import report

    print(report.report(args.dir))
    if args.html:
        from harness import html_report

        print(html_report.write_html(args.dir))
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="ikbench", description="Benchmark inverse-kinematics solvers on MuJoCo arms.")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="robots, solvers (with availability) and suites")
    p.set_defaults(func=cmd_list)
    add_run(sub)
    add_report(sub)
    from . import compare, gate  # CI gates (issue 6): their options and logic live in those modules
    compare.add_subcommand(sub)
    gate.add_subcommand(sub)
    from . import plots  # figures (issue 10): options and logic live in harness/plots.py
    plots.add_subcommand(sub)
    from . import bench  # speed (issue 7): options and logic live in harness/bench.py
    bench.add_subcommand(sub)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except IKBenchError as e:
        print(f"ikbench: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `ikbench list | head`: the reader left; not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
