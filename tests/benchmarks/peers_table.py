"""The headline peers table: a Markdown table per run directory, from its trials.csv.

Usage (from the repository root)::

    python tests/benchmarks/peers_table.py RUN_DIR [RUN_DIR ...]

Per robot x solver of each run (every suite of it): its family, n, success (pose, limits and no collision)
with its 95 % Wilson interval, the success without the collision part (pose and limits: the rate under
--allow-collisions on the same targets; a late answer of the time protocol is no success either way), the share of answers in collision, the pose-only rate, the median searches, the median, p95 and p99 time of the
successful solves and the median time of the failed ones (a trial's time is the solver's calls over
its searches). Rows sorted by robot, then success. The header line names the run's protocol, its
per-search cap, tolerances, seed and n, from run.json.
"""

from __future__ import annotations

import csv
import json
import os
import sys
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from harness.rundir.schema import LIMIT_TOL  # noqa: E402
from harness.rundir.stats import wilson  # noqa: E402


def _ms(x: float) -> str:
    return f"{x * 1e3:.3g}"


def table(run_dir: str) -> str:
    meta = json.load(open(os.path.join(run_dir, "run.json")))
    args = meta["args"]
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    with open(os.path.join(run_dir, "trials.csv"), newline="") as f:
        for r in csv.DictReader(f):
            groups[(r["robot"], r["solver"])].append(r)
    prot = meta.get("protocol", {})
    how = prot.get("name", args.get("protocol"))
    if how == "searches":
        how += f" ({prot.get('searches')} per target)"
    elif how == "time":
        how += f" ({prot.get('budget_ms')} ms per target)"
    cap = prot.get("max_iters_per_search", args.get("max_iters"))
    lines = [f"protocol {how}, at most {cap} iterations a search, every solver from the same seeded starts; "
             f"tolerances {args['tol_pos']:g} m, {args['tol_rot']:g} rad; seed {args['seed']}; start {args['start']}; "
             f"n {args['n']} per arm; suites {', '.join(args['suites'])}", "",
             "| arm | solver | family | n | success (95% CI) | without collisions | in collision | pose only | searches "
             "| median ms | p95 ms | p99 ms | failed: median ms |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    families = {label: rec.get("family", "") for label, rec in meta.get("solvers", {}).items()}
    rows = []
    for (robot, solver), rs in groups.items():
        n = len(rs)
        k = sum(r["success"] == "1" for r in rs)
        lo, hi = wilson(k, n)
        pose = sum(r["pose_ok"] == "1" for r in rs) / n
        free = sum(r["pose_ok"] == "1" and r["status"] != "over_budget" and float(r["limit_violation"] or 0) <= LIMIT_TOL
                   for r in rs) / n
        checked = [r for r in rs if r.get("collision_ok", "") != ""]
        hit = f"{100 * sum(r['collision_ok'] == '0' for r in checked) / len(checked):.1f}%" if checked else "-"
        t = np.array([float(r["time_s"]) for r in rs if r["time_s"] != "" and r["success"] == "1"])
        tf = np.array([float(r["time_s"]) for r in rs if r["time_s"] != "" and r["success"] != "1"])
        s = np.array([float(r["searches"]) for r in rs if r["searches"] != ""])

        def ms(a, q):
            return _ms(np.percentile(a, q)) if a.size else "-"

        rows.append((robot, -k / n, solver, f"| {robot} | {solver} | {families.get(solver, '')} | {n} | "
                     f"{100 * k / n:.2f}% ({100 * lo:.2f}-{100 * hi:.2f}) | {100 * free:.2f}% | {hit} | {100 * pose:.1f}% "
                     f"| {np.median(s):.0f} "
                     f"| {ms(t, 50)} | {ms(t, 95)} | {ms(t, 99)} | {ms(tf, 50)} |"))
    lines += [r[-1] for r in sorted(rows)]
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print("usage: python tests/benchmarks/peers_table.py RUN_DIR [RUN_DIR ...]", file=sys.stderr)
        sys.exit(2)
    print("\n\n".join(table(d) for d in sys.argv[1:]))
