"""The statistics of a run: the summary row, Wilson and Newcombe intervals, the paired floor ratio."""

from __future__ import annotations

import math

import numpy as np

from .schema import LIMIT_TOL, SIM_COLUMNS

WILSON_Z = 1.959963984540054  # two-sided 95 %
FLOOR_BLOCK = 20  # trials per block of the paired floor ratio


def wilson(k: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval of k successes in n trials:

    (p + z^2/2n -/+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), with p = k/n.
    """
    if n <= 0:
        raise ValueError("wilson interval needs n >= 1")
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def newcombe_drop_interval(p_b: float, lo_b: float, hi_b: float,
                           p_n: float, lo_n: float, hi_n: float) -> tuple[float, float]:
    """95% interval of the drop p_b - p_n from the two Wilson intervals (Newcombe's method 10).

    Returns:
        (L, U) with L = d - sqrt((p_b - lo_b)^2 + (hi_n - p_n)^2) and
        U = d + sqrt((hi_b - p_b)^2 + (p_n - lo_n)^2), d = p_b - p_n (fractions, not %).
    """
    d = p_b - p_n
    return (d - math.hypot(p_b - lo_b, hi_n - p_n), d + math.hypot(hi_b - p_b, p_n - lo_n))


def paired_floor_ratio(base: dict[int, float], new: dict[int, float], block: int = FLOOR_BLOCK) -> float | None:
    """Median over blocks of ``block`` consecutive trial indices of min(new) / min(base) in the block.

    Only trials present in both are used (the same seed gives the same trial the same index),
    so a block holds the same targets on both sides and a target with cheaper iterations than
    the rest cannot make one side look faster. None when no trial is shared.
    """
    blocks: dict[int, list[float]] = {}
    for t, b in base.items():
        n = new.get(t)
        if n is None:
            continue
        lo = blocks.setdefault(t // block, [math.inf, math.inf])
        lo[0] = min(lo[0], b)
        lo[1] = min(lo[1], n)
    if not blocks:
        return None
    ratios = sorted(n / b for b, n in blocks.values())
    m = len(ratios)
    return ratios[m // 2] if m % 2 else 0.5 * (ratios[m // 2 - 1] + ratios[m // 2])


def _floats(rows, col) -> np.ndarray:
    return np.array([float(r[col]) for r in rows if r[col] != ""], dtype=float)


def _median(a):
    return float(np.median(a)) if a.size else None


def _p95(a):
    return float(np.percentile(a, 95)) if a.size else None


def _p99(a):
    return float(np.percentile(a, 99)) if a.size else None


def summarize(rows: list[dict]) -> dict:
    """The summary row of one robot x solver x suite from its trials.csv rows (dicts of strings).

    success_rate = successes / n, where error and timeout trials count as failures (a success is
    the pose within tolerance and q inside the limits); pose_ok_rate the same for the pose alone;
    the medians and percentiles are over the trials that have the value; time_fail_median_s is
    the median time of the trials that did not succeed; limit_violations counts trials with
    limit_violation > LIMIT_TOL; branches the distinct values of branch (empty when no trial has one:
    no closed form, the trajectory suite, or no success).
    """
    if not rows:
        raise ValueError("summarize needs at least one trial")
    n = len(rows)
    k = sum(1 for r in rows if r["success"] == "1")
    lo, hi = wilson(k, n)
    lv = _floats(rows, "limit_violation")
    pos, rot = _floats(rows, "pos_err"), _floats(rows, "rot_err")
    first = rows[0]
    return {
        "robot": first["robot"], "solver": first["solver"], "suite": first["suite"], "n": n,
        "success_rate": k / n, "success_ci_low": lo, "success_ci_high": hi,
        "pose_ok_rate": sum(1 for r in rows if r["pose_ok"] == "1") / n,
        "iters_median": _median(_floats(rows, "iterations")),
        "searches_median": _median(_floats(rows, "searches")),
        "time_median_s": _median(_floats(rows, "time_s")),
        "time_p95_s": _p95(_floats(rows, "time_s")),
        "time_fail_median_s": _median(_floats([r for r in rows if r["success"] != "1"], "time_s")),
        "time_norm_median": _median(_floats(rows, "time_norm")),
        "pos_err_median": _median(pos), "pos_err_p95": _p95(pos), "pos_err_p99": _p99(pos),
        "pos_err_excess_median": _median(_floats(rows, "pos_err_excess")),
        "rot_err_median": _median(rot), "rot_err_p95": _p95(rot), "rot_err_p99": _p99(rot),
        "max_dq_norm_p95": _p95(_floats(rows, "max_dq_norm")),
        "max_dq_raw_p95": _p95(_floats(rows, "max_dq_raw")),
        "limit_violations": int(np.sum(lv > LIMIT_TOL)),
        "branches": len({r["branch"] for r in rows if r.get("branch", "") != ""}) or None,
        **{f"{c}_{stat}": f(_floats(rows, c)) for c in SIM_COLUMNS for stat, f in (("median", _median), ("p95", _p95))},
    }
