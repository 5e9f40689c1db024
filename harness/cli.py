"""The ``ikbench`` command line."""

from __future__ import annotations

import argparse
import sys

import robots
import solvers
from robots.errors import IKBenchError


def cmd_list(args) -> int:
    print("robots:")
    for name in robots.names():
        r = robots.load(name)
        print(f"  {name:<10} {r.dof} dof  {r.description}")
    print("solvers:")
    for name in solvers.names():
        cls = solvers.get_class(name)
        ok, how = cls.available()
        state = "" if ok else f"  [unavailable: {how}]"
        print(f"  {name:<20} {cls.description}{state}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ikbench", description="Benchmark inverse-kinematics solvers on MuJoCo arms.")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="robots, solvers (with availability) and suites")
    p.set_defaults(func=cmd_list)
    from . import compare, gate  # CI gates (issue 6): their options and logic live in those modules
    compare.add_subcommand(sub)
    gate.add_subcommand(sub)
    from . import plots  # figures (issue 10): options and logic live in harness/plots.py
    plots.add_subcommand(sub)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except IKBenchError as e:
        print(f"ikbench: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
