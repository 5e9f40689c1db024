"""``ikbench``: the parser, ``list`` and ``report``, and the one place exceptions become exit codes.

Exit codes everywhere: 0 success, 1 a regression or failed gate, 2 bad input (one line on
stderr, no traceback, nothing written), 130 interrupted (a run can be continued with
``ikbench run --resume DIR``). Each group of subcommands registers itself with
``add_subcommand(sub)``, whose parser sets ``func`` (args -> exit code).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings

import robots
import solvers
from robots.errors import IKBenchError

from .. import _interrupted_at_start
from ..reports import html, paired, table
from ..reports.fmt import safe, safe_lines
from ..rundir.io import discard_pending
from ..run.config import DEFAULT_ROBOTS, load_plugins
from ..task import suites
from . import bench, ci, plot, run

PLUGIN_COMMANDS = ("list", "run", "bench", "plot", "report")  # the commands that load the solver plugins


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors ("ikbench: error: ..."), exit code 2."""

    def error(self, message):
        print(f"ikbench: error: {safe(message)}", file=sys.stderr)
        sys.exit(2)

    def _print_message(self, message, file=None):
        """argparse's, without its silence on a failed write: ``--help > /dev/full`` is exit 2, not 0."""
        if message:
            if file is None:  # print_help to a standard output that is closed (>&-)
                raise ValueError("standard output is closed")
            file.write(message)


def _value(v) -> str:
    return repr(v) if isinstance(v, str) else f"{v:g}" if isinstance(v, float) else str(v)


def cmd_params(name: str) -> int:
    """A solver's parameters: default, valid range, meaning."""
    cls = solvers.get_class(name)
    spec = cls.param_spec()
    print(f"{name}: {cls.description}")
    if not spec:
        print("  (no parameters)")
        return 0
    rows = [(k, _value(p.default), p.valid, p.doc) for k, p in spec.items()]
    w = [max(len(r[i]) for r in rows + [("parameter", "default", "valid", "")]) for i in range(3)]
    print(f"  {'parameter':<{w[0]}}  {'default':<{w[1]}}  {'valid':<{w[2]}}  meaning")
    for k, d, v, doc in rows:
        print(f"  {k:<{w[0]}}  {d:<{w[1]}}  {v:<{w[2]}}  {doc}".rstrip())
    print(f"set them with --solvers '{name}(key=value,...)' or a [[solver]] table of a benchmark file")
    return 0


def cmd_list(args) -> int:
    if args.params is not None:
        return cmd_params(args.params)
    print("robots:")
    for name in robots.names():
        r = robots.load(name)
        default = "" if name in DEFAULT_ROBOTS else "  (not in the default run)"
        print(f"  {name:<10} {r.dof} dof  {r.description}{default}")
    print("solvers (name, family, what):")
    for name in solvers.names():
        cls = solvers.get_class(name)
        ok, how = cls.available()
        state = "" if ok else f"  [unavailable: {how}]"
        print(f"  {name:<20} {cls.family:<12} {cls.description}{state}")
    print("solver groups: all, " + ", ".join(sorted(solvers.GROUPS)))
    print("suites:")
    for s in suites.SUITES:
        default = "" if s in suites.DEFAULT_SUITES else "  (not in the default run)"
        print(f"  {s}{default}")
    return 0


def cmd_report(args) -> int:
    text = table.report(args.dir)
    if args.paired is not None:  # made before anything is printed: a bad label is one line and nothing else
        text += "\n\n" + paired.format_paired(args.dir, *paired.parse_pair(args.paired))
    print(text)
    if args.html:
        print(safe(html.write_html(args.dir)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="ikbench", description="Benchmark inverse-kinematics solvers on MuJoCo arms.")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="robots, solvers (with availability) and suites; a solver's parameters")
    p.add_argument("--params", metavar="SOLVER", help="the solver's parameters: default, valid range and meaning")
    p.set_defaults(func=cmd_list)
    run.add_subcommand(sub)
    p = sub.add_parser("report", help="print a run's summary table",
                       description="Print the summary table of run DIR, sorted by robot, then success rate.")
    p.add_argument("dir", metavar="DIR", help="a run directory written by ikbench run")
    p.add_argument("--html", action="store_true", help="also write DIR/report.html, a self-contained page")
    p.add_argument("--paired", metavar="A,B", help="also compare solvers A and B target by target: discordant "
                                                   "counts with an exact McNemar p, and the median paired time ratio "
                                                   "with a bootstrap 95%% interval")
    p.set_defaults(func=cmd_report)
    ci.add_subcommands(sub)
    plot.add_subcommand(sub)
    bench.add_subcommand(sub)
    return ap


def _discard_stdout() -> None:
    """Point standard output at /dev/null, so that the flush at exit cannot fail a second time."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def error(text: str) -> int:
    """Print the one-line message of exit code 2 and return 2."""
    print(f"ikbench: error: {safe(' '.join(str(text).split()))}", file=sys.stderr)
    return 2


def _showwarning(message, category, filename, lineno, file=None, line=None):
    """Python's warning line, with the control characters of its text escaped (a label may be in it)."""
    text = warnings.formatwarning(message, category, filename, lineno, line)
    try:
        (file or sys.stderr).write(safe_lines(text.rstrip("\n")) + "\n")
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None) -> int:
    warnings.showwarning = _showwarning
    try:
        if signal.getsignal(signal.SIGINT) is _interrupted_at_start:  # imports done: Ctrl-C is ours now
            signal.signal(signal.SIGINT, signal.default_int_handler)
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C outside a run (which says how to resume): no traceback
        discard_pending()  # no temporary file of a write it stopped is left
        print("ikbench: interrupted", file=sys.stderr)
        return 130


def _main(argv=None) -> int:
    ap = build_parser()
    try:
        try:
            args = ap.parse_args(argv)
        except SystemExit as e:  # --help printed, or a parse error (already one line)
            if e.code not in (0, None):
                raise
            if sys.stdout is not None:
                sys.stdout.flush()  # --help > /dev/full: the help must have been written
            return 0
    except BrokenPipeError:  # `ikbench --help | head`
        _discard_stdout()
        return 0
    except OSError as err:
        _discard_stdout()
        return error(f"cannot write standard output: {err.strerror or err}")
    except (ValueError, AttributeError):  # standard output closed (>&-)
        return error("standard output is closed; redirect it (> FILE, or > /dev/null to discard it)")
    if sys.stdout is None:  # started with standard output closed (>&-): the results would go nowhere
        return error("standard output is closed; redirect it (> FILE, or > /dev/null to discard it)")
    try:
        if args.command in PLUGIN_COMMANDS:
            load_plugins()
        code = args.func(args)
        sys.stdout.flush()  # a full disk behind stdout fails here, not in the flush at exit
        return code
    except IKBenchError as e:
        return error(str(e))
    except BrokenPipeError:  # `ikbench list | head`: the reader left; not an error of ours
        _discard_stdout()
        return 0
    except OSError as e:  # standard output on a full disk (> /dev/full), or a file that cannot be written
        _discard_stdout()
        where = e.filename if e.filename else "standard output"
        return error(f"cannot write {where}: {e.strerror or e}")


if __name__ == "__main__":
    sys.exit(main())
