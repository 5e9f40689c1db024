"""``ikbench report DIR --paired A,B``: two solvers of one run compared target by target.

Every solver of a run gets the same targets and starts: trial i of a robot and suite has the same
seed for every solver. So A and B can be compared on pairs: for each robot x suite, the trials both
ran are split into both solved, A alone, B alone and neither. The difference in success rests on the
discordant pairs (A alone: b, B alone: c); the exact McNemar test gives the probability of a split at
least as uneven as b : c if the two solvers were equally reliable
(:func:`harness.rundir.stats.mcnemar_exact`). Speed is compared on the targets both solved: the
median of the per-target ratios time_A / time_B, with a 95% bootstrap interval
(:func:`harness.rundir.stats.median_ratio_ci`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

from robots.errors import RunError

from ..rundir.reader import RunDir
from ..rundir.schema import TRIALS
from ..rundir.stats import mcnemar_exact, median_ratio_ci
from .fmt import text_table


@dataclass(frozen=True)
class Pairs:
    """Two solvers on the same trials of one robot x suite."""

    robot: str
    suite: str
    n: int
    both: int
    a_only: int
    b_only: int
    neither: int
    p: float
    ratio: tuple[float, float, float]  # median time_A / time_B on the targets both solved, and its 95% CI
    ratio_n: int


def parse_pair(text: str) -> tuple[str, str]:
    """``"A,B"`` -> (A, B); RunError for anything else."""
    parts = [p.strip() for p in str(text).split(",")] if text is not None else []
    if len(parts) != 2 or not all(parts) or parts[0] == parts[1]:
        raise RunError(f"--paired {text!r}: give two different solver labels of the run, as A,B")
    return parts[0], parts[1]


def _key_trials(d: RunDir, labels) -> dict:
    """(robot, suite) -> {solver: {trial: (seed, success, time_s)}} for the solvers in ``labels``."""
    out: dict = {}
    with open(d.file(TRIALS), newline="") as f:
        for r in csv.DictReader(f):
            if r["solver"] not in labels:
                continue
            t = r["time_s"]
            out.setdefault((r["robot"], r["suite"]), {}).setdefault(r["solver"], {})[int(r["trial"])] = (
                r["seed"], r["success"] == "1", float(t) if t else None)
    return out


def paired(run_dir, a: str, b: str) -> list[Pairs]:
    """The paired comparison of solvers ``a`` and ``b`` in each robot x suite of the run that has both.

    Raises:
        RunError: a label that is not a solver of the run, or no robot x suite with both.
    """
    d = RunDir.open(run_dir)
    known = sorted({r["solver"] for r in d.summary_dicts()})
    for x in (a, b):
        if x not in known:
            raise RunError(f"--paired: {x!r} is not a solver of {d.path}; its solvers: {', '.join(known)}")
    out = []
    for (robot, suite), by in sorted(_key_trials(d, {a, b}).items()):
        if a not in by or b not in by:
            continue
        A, B = by[a], by[b]
        common = sorted(set(A) & set(B))
        bad = [t for t in common if A[t][0] != B[t][0]]
        if bad:
            raise RunError(f"--paired: {robot} {suite} trial {bad[0]} has another seed for {a} than for {b}; "
                           f"the trials are not the same targets")
        both = sum(1 for t in common if A[t][1] and B[t][1])
        a_only = sum(1 for t in common if A[t][1] and not B[t][1])
        b_only = sum(1 for t in common if B[t][1] and not A[t][1])
        solved = [t for t in common if A[t][1] and B[t][1] and A[t][2] and B[t][2]]
        ratio = median_ratio_ci([A[t][2] for t in solved], [B[t][2] for t in solved])
        out.append(Pairs(robot, suite, len(common), both, a_only, b_only, len(common) - both - a_only - b_only,
                         mcnemar_exact(a_only, b_only), ratio, len(solved)))
    if not out:
        raise RunError(f"--paired: no robot x suite of {d.path} has both {a} and {b}")
    return out


def format_paired(run_dir, a: str, b: str) -> str:
    """The paired table as text, with a line on how to read it."""
    rows = []
    for p in paired(run_dir, a, b):
        med, lo, hi = p.ratio
        rows.append((p.robot, p.suite, str(p.n), str(p.both), str(p.a_only), str(p.b_only), str(p.neither),
                     f"{p.p:.3g}", "-" if p.ratio_n == 0 else f"{med:.3g}",
                     "-" if p.ratio_n == 0 else f"{lo:.3g}-{hi:.3g}", str(p.ratio_n)))
    head = ("robot", "suite", "pairs", "both", f"{a} only", f"{b} only", "neither", "McNemar p",
            f"time {a}/{b}", "95% CI", "both solved")
    table = text_table(head, rows, right=set(range(2, len(head))), rule=True)
    return (f"paired: {a} against {b} on the same targets and starts (trial by trial)\n{table}\n"
            f"McNemar p: exact two-sided test on the targets only one solved; time {a}/{b}: median of the "
            f"per-target time ratios on the targets both solved, 95% bootstrap interval")
