"""results/zoo.md: every solver on every arm of the zoo, in the style of the TRAC-IK paper's table.

One row per arm: its DoF, then for each solver its success rate and its median time per solve (of the
successes), on the ``reachable`` suite of a run; a solver that does not take an arm (no closed form
for it, a peer that needs a full pose) is a dash there, with the reason below the table.

    python scripts/zoo_table.py DIR [--out results/zoo.md] [--suite reachable]
    python scripts/zoo_table.py --run DIR [--n 100] [--solvers own] [--out results/zoo.md]

The first form tabulates a finished run; the second runs ``ikbench run --robots zoo`` into DIR first
(strict tolerances, as TRAC-IK's table; one process per core) and then tabulates it. The figures are
machine-dependent: make them on an idle machine, and say which.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path


def _cells(summary: Path, suite: str) -> dict[tuple[str, str], dict]:
    with open(summary, newline="") as f:
        return {(r["robot"], r["solver"]): r for r in csv.DictReader(f) if r["suite"] == suite}


def table(run: Path, suite: str = "reachable", note: str = "") -> str:
    """The markdown page of the run in ``run`` (``note``: a paragraph put under the title)."""
    meta = json.loads((run / "run.json").read_text())
    cells = _cells(run / "summary.csv", suite)
    args = meta.get("args", {})
    solvers = [s if isinstance(s, str) else s["label"] for s in args.get("solvers", [])]
    ran = {s for _, s in cells}
    solvers = [s for s in solvers if s in ran] or sorted(ran)
    families = {k: v.get("family", "") for k, v in (meta.get("solvers") or {}).items()}
    robots = meta.get("robots") or {}
    try:
        from robots import zoo

        titles = {a.label: a.title for a in zoo.ARMS}
    except ImportError:
        titles = {}
    order = [r if isinstance(r, str) else r.get("label") for r in args.get("robots", [])]
    order = [r for r in order if r in robots]
    head = ["arm", "DoF"] + [f"{s} {what}" for s in solvers for what in ("success %", "median ms")]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for label in order:
        row = [label, str(robots[label].get("dof", ""))]
        for s in solvers:
            c = cells.get((label, s))
            if c is None:
                row += ["-", "-"]
                continue
            t = c["time_median_s"]
            row += [f"{100 * float(c['success_rate']):.1f}", f"{1e3 * float(t):.3g}" if t else "-"]
        lines.append("| " + " | ".join(row) + " |")
    machine = meta.get("machine", {})
    tol = f"{args.get('tol_pos')} m, {args.get('tol_rot')} rad"
    out = [
        "# The zoo: every solver on published arms",
        "",
        *([note, ""] if note else []),
        f"Suite `{suite}`, n = {args.get('n')} targets per arm and solver, seed {args.get('seed')}, tolerances "
        f"{tol}, protocol `{args.get('protocol')}` ({args.get('searches')} searches), on "
        f"{machine.get('cpu', 'an unnamed CPU')} ({machine.get('cores', '?')} cores), ikbench "
        f"{((meta.get('git') or {}).get('commit') or 'unknown')[:12]}. Success: the pose within tolerance and q inside the "
        "limits (the harness's FK re-check)"
        + ("" if args.get("allow_collisions", True) else ", and the answer free of collisions with the arm itself "
           "where its model has collision geometry (its URDF's <collision> elements or MJCF geoms, its SRDF's "
           "disabled pairs)")
        + "; time: the median per solve of the successes. Families: "
        + ", ".join(f"{s} {families.get(s, '')}".strip() for s in solvers) + ".",
        "",
        *lines,
        "",
    ]
    if titles:
        out += ["Arms:", ""] + [f"- `{r}`: {titles.get(r, 'a model file')}" for r in order] + [""]
    skipped = meta.get("skipped") or []
    if skipped:
        out += ["Solvers skipped on an arm, with the reason:", ""]
        out += [f"- {s['solver']} on `{s['robot']}`: {s['reason']}" for s in skipped] + [""]
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dir", nargs="?", help="a finished run (made with --robots zoo)")
    p.add_argument("--run", metavar="DIR", help="run ikbench run --robots zoo into DIR first")
    p.add_argument("--n", type=int, default=100, help="targets per arm and solver with --run (default 100)")
    p.add_argument("--solvers", default="own", help="solvers with --run (default: own)")
    p.add_argument("--suite", default="reachable")
    p.add_argument("--out", default="results/zoo.md")
    p.add_argument("--note", default="", help="a paragraph put under the title")
    a = p.parse_args(argv)
    run = Path(a.run or a.dir or "")
    if a.run:
        cmd = [sys.executable, "-m", "harness.cli", "run", "--robots", "zoo", "--solvers", a.solvers, "--suites",
               a.suite, "--n", str(a.n), "--tol", "strict", "--out", str(run)]
        if subprocess.run(cmd).returncode != 0:
            return 1
    elif not a.dir:
        p.error("give a run directory, or --run DIR")
    Path(a.out).write_text(table(run, a.suite, a.note))
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
