"""Small run directories (summary.csv, trials.csv, run.json) for the compare and gate tests.

The summaries are computed from the trials the same way DESIGN.md defines them (the times of the
successes, the failures' apart), so a fixture is a consistent run, not a hand-written table.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from harness.rundir import SUMMARY_COLUMNS, TRIAL_COLUMNS

CALIBRATION_S = 0.002  # [s] the calibration workload's time in these fixtures
CALL_FLOOR_S = 1e-5  # [s] one calibration call at the run's fastest


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of k successes in n trials."""
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def group(robot="panda", solver="dls", suite="reachable", n=20, successes=20, iters=12, time_s=1e-3,
          slowdown=1.0, machine=1.0, norm=True) -> dict:
    """A robot x solver x suite with n trials: times spread 0.5..1.5 x time_s, scaled by
    ``slowdown`` (the code) and ``machine`` (the host, also seen by the calibration)."""
    return dict(robot=robot, solver=solver, suite=suite, n=n, successes=successes, iters=iters, time_s=time_s,
                slowdown=slowdown, machine=machine, norm=norm)


def make_run(directory: Path, groups: list[dict], seed: int = 0, args: dict | None = None,
             call_floor: float | None = CALL_FLOOR_S, trials: bool = True) -> Path:
    """Write trials.csv (unless not ``trials``), summary.csv and run.json for ``groups`` into ``directory``.

    ``call_floor`` is run.json's calibration.call_floor_s [s] (None: no calibration record).
    """
    directory.mkdir(parents=True, exist_ok=True)
    rows_of_trials, summary = [], []
    for g in groups:
        n = g["n"]
        times = g["time_s"] * np.linspace(0.5, 1.5, n) * g["slowdown"] * g["machine"]
        calib = CALIBRATION_S * g["machine"]
        succ = [i < g["successes"] for i in range(n)]
        for i in range(n):
            rows_of_trials.append({
                "robot": g["robot"], "solver": g["solver"], "suite": g["suite"], "trial": i, "seed": seed + i,
                "success": int(succ[i]), "pose_ok": int(succ[i]), "status": "converged" if succ[i] else "max_iters",
                "iterations": g["iters"], "searches": 1, "pos_err": 1e-5, "rot_err": 1e-4,
                "time_s": repr(float(times[i])), "time_per_iter_s": repr(float(times[i] / g["iters"])),
                "time_norm": repr(float(times[i] / calib)) if g["norm"] else "", "max_dq_norm": 0.3,
                "min_manipulability": 0.05, "limit_violation": 0})
        lo, hi = wilson(g["successes"], n)
        ok, fail = times[np.array(succ, bool)], times[~np.array(succ, bool)]
        summary.append({
            "robot": g["robot"], "solver": g["solver"], "family": "differential", "suite": g["suite"], "n": n,
            "success_rate": g["successes"] / n, "success_ci_low": lo, "success_ci_high": hi,
            "pose_ok_rate": g["successes"] / n, "iters_median": g["iters"], "searches_median": 1,
            "time_median_s": float(np.median(ok)) if ok.size else "",
            "time_p95_s": float(np.percentile(ok, 95)) if ok.size else "",
            "time_fail_median_s": float(np.median(fail)) if fail.size else "",
            "time_norm_median": float(np.median(ok / calib)) if g["norm"] and ok.size else "",
            "pos_err_median": 1e-5, "pos_err_p95": 1e-5, "pos_err_p99": 1e-5, "rot_err_median": 1e-4,
            "rot_err_p95": 1e-4, "rot_err_p99": 1e-4, "max_dq_norm_p95": 0.3, "limit_violations": 0})
    files = [("summary.csv", SUMMARY_COLUMNS, summary)]
    if trials:
        files.append(("trials.csv", TRIAL_COLUMNS, rows_of_trials))
    for name, cols, rows in files:
        with open(directory / name, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            w.writerows([[r.get(c, "") for c in cols] for r in rows])
    meta = {"seed": seed, "args": args or {"tol_pos": 1e-4, "tol_rot": 1e-3, "strict": False, "n": 20, "seed": seed,
                                           "start": "random"},
            "machine": {"cpu": "fixture"}, "git_commit": "0" * 40}
    if call_floor is not None:
        meta["calibration"] = {"call_floor_s": call_floor, "median_s": CALIBRATION_S}
    (directory / "run.json").write_text(json.dumps(meta))
    return directory


def standard_groups(over: dict | None = None) -> list[dict]:
    """Two robots x two solvers x two suites; ``over`` maps (robot, solver, suite) to group() overrides."""
    over = over or {}
    out = []
    for robot in ("panda", "ur5e"):
        for solver, t in (("dls", 1e-3), ("lm", 2e-3)):
            for suite, k, it in (("reachable", 20, 12), ("unreachable", 0, 200)):
                kw = dict(robot=robot, solver=solver, suite=suite, successes=k, iters=it, time_s=t * it / 12)
                kw.update(over.get((robot, solver, suite), {}))
                out.append(group(**kw))
    return out
