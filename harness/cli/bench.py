"""``ikbench bench``: the command line of :mod:`harness.run.bench`."""

from __future__ import annotations

from ..run import bench
from ..run.config import (MAX_ITERS, MAX_SEARCHES, MAX_SEED, MAX_TIMEOUT, MAX_TOL_POS, MAX_TOL_ROT, resolve_robots,
                          resolve_solvers)
from ..run.specs import SolverSpec
from .args import bounded_float, bounded_int, names, solver_tokens

MAX_TARGETS = 10**7  # --n, --peer-n, --batch-n: targets (a batch holds them all in memory: 10^7 x 7 joints is 0.5 GB)
MAX_BATCH_CALLS = 10**4  # --batch-calls


def add_subcommand(sub) -> None:
    """Register ``ikbench bench``."""
    d = bench.DEFAULTS
    p = sub.add_parser("bench", help="the fast path and the closed forms against every installed peer, same "
                                     "targets, one process",
                       description=bench.__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=names, metavar="R,..",
                   help="robots: built-in names (default: panda,ur5e,iiwa7) or model files with an optional :ee "
                        "(arm.urdf:tool0)")
    p.add_argument("--package-path", type=names, action="append", metavar="DIR",
                   help="where a URDF's package:// meshes are found (repeatable or comma-separated)")
    p.add_argument("--solvers", type=solver_tokens, metavar="S,..",
                   help=f"solvers or groups (default: {bench.FAST}, {bench.ANALYTIC} and every installed peer; "
                        f"{bench.FAST} is always added)")
    p.add_argument("--n", type=bounded_int(MAX_TARGETS), metavar="N",
                   help=f"targets per robot: timed single solves of each own solver and its kernel, and of the "
                        f"direct calls of {' and '.join(bench.REF_PEERS)} (default {d['n']})")
    p.add_argument("--peer-n", type=bounded_int(MAX_TARGETS), metavar="N",
                   help=f"timed solves of each peer's adapter, and of the other peers' direct calls "
                        f"(default {d['peer_n']})")
    p.add_argument("--batch-n", type=bounded_int(MAX_TARGETS, low=0), metavar="N",
                   help=f"targets in the timed batch, 0 to skip (default {d['batch_n']})")
    p.add_argument("--batch-calls", type=bounded_int(MAX_BATCH_CALLS), metavar="K",
                   help=f"timed solve_batch calls per thread count, at least {bench.MIN_BATCH_CALLS} "
                        f"(default {d['batch_calls']})")
    p.add_argument("--seed", type=bounded_int(MAX_SEED, low=0), metavar="S", help="suite seed (default 0; at most 2^63 - 1)")
    p.add_argument("--tol-pos", type=bounded_float(MAX_TOL_POS, " m"), metavar="M", help=f"[m] (default {d['tol_pos']:g})")
    p.add_argument("--tol-rot", type=bounded_float(MAX_TOL_ROT, " rad"), metavar="RAD", help=f"[rad] (default {d['tol_rot']:g})")
    p.add_argument("--searches", type=bounded_int(MAX_SEARCHES), metavar="N",
                   help=f"searches per target, from the same seeded starts for every line (default {d['searches']})")
    p.add_argument("--max-iters", type=bounded_int(MAX_ITERS), metavar="K",
                   help=f"iteration cap of each search, the same for every line (default {d['max_iters']})")
    p.add_argument("--timeout", type=bounded_float(MAX_TIMEOUT, " s"), metavar="S", help=f"per solve [s] (default {d['timeout']:g})")
    p.add_argument("--peer-budget", type=bounded_float(MAX_TIMEOUT, " s"), metavar="S",
                   help=f"total time per peer line and robot [s] (default {d['peer_budget']:g})")
    p.add_argument("--csv", metavar="FILE", help="also write every line as CSV to FILE (written atomically)")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    pkg = [d for group in (args.package_path or []) for d in group]
    robot_names = resolve_robots(args.robots, pkg) if args.robots else ("panda", "ur5e", "iiwa7")
    solver_names = list(resolve_solvers(args.solvers)) if args.solvers else None
    if solver_names is not None:
        solver_names = [s for s in solver_names if s.cls().available()[0]]
        if bench.FAST not in [s.label for s in solver_names]:
            solver_names.insert(0, SolverSpec(bench.FAST, bench.FAST))  # the ratios are the fast path's
    bench.run(robot_names, solver_names, n=args.n, peer_n=args.peer_n, batch_n=args.batch_n,
              batch_calls=args.batch_calls, seed=args.seed, tol_pos=args.tol_pos, tol_rot=args.tol_rot,
              searches=args.searches, max_iters=args.max_iters, timeout=args.timeout, peer_budget=args.peer_budget, csv=args.csv)
    return 0
