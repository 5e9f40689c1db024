"""The statistics of a run: the summary row, Wilson and Newcombe intervals, the paired floor ratio."""

from __future__ import annotations

import math

import numpy as np

from .schema import LIMIT_TOL, SIM_COLUMNS


def _is_sim(suite: str) -> bool:
    from ..task.suites import is_sim

    return is_sim(suite)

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
    return max(0.0, min(p, mid - half)), min(1.0, max(p, mid + half))  # k = 0 gives 0 exactly, not 3e-17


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


HOLD_VALUES = 1 << 15  # values of a column held in memory; beyond, they go to a temporary file in chunks
_SIGN = np.uint64(1 << 63)
_DIGIT_BITS = 16  # a radix-select pass settles 16 bits of the 64 of a float's key


def _keys(a: np.ndarray) -> np.ndarray:
    """float64 -> uint64 keys in the same order (negative floats flipped, positive ones with the sign bit set)."""
    u = a.view(np.uint64)
    return np.where(u >> np.uint64(63), ~u, u | _SIGN)


def _value(key: int) -> float:
    u = key & ~(1 << 63) if key >> 63 else ~key & ((1 << 64) - 1)
    return float(np.array([u], dtype=np.uint64).view(np.float64)[0])


def order_statistics(chunks, ranks) -> dict[int, float]:
    """The values at 0-based ``ranks`` of the sorted concatenation of the float64 arrays that ``chunks()``
    yields (NaN-free), exactly, holding one chunk at a time: a most-significant-digit radix select on the
    floats' order-preserving 64-bit keys, one pass over the chunks per 16 bits (four passes)."""
    todo = {r: (0, r) for r in set(ranks)}  # rank -> (key prefix settled so far, its rank among that prefix)
    for p in range(64 // _DIGIT_BITS):
        shift = np.uint64(64 - _DIGIT_BITS * (p + 1))
        hists = {prefix: np.zeros(1 << _DIGIT_BITS, dtype=np.int64) for prefix, _ in todo.values()}
        for a in chunks():
            k = _keys(np.ascontiguousarray(a, dtype=np.float64))
            top = k >> (shift + np.uint64(_DIGIT_BITS)) if p else None
            for prefix, hist in hists.items():
                sel = k if p == 0 else k[top == np.uint64(prefix)]
                hist += np.bincount(((sel >> shift) & np.uint64((1 << _DIGIT_BITS) - 1)).astype(np.intp),
                                    minlength=1 << _DIGIT_BITS)
        for r, (prefix, rank) in todo.items():
            cum = np.cumsum(hists[prefix])
            d = int(np.searchsorted(cum, rank, side="right"))
            todo[r] = ((prefix << _DIGIT_BITS) | d, rank - (int(cum[d - 1]) if d else 0))
    return {r: _value(key) for r, (key, _) in todo.items()}


class Column:
    """The values of one trials.csv column of a combination, for its exact median and percentiles in bounded
    memory: up to ``hold`` values in memory, the rest in a temporary file in ``spill_dir``.

    The results are numpy's (``np.median``, ``np.percentile`` with linear interpolation) over all the values;
    any NaN makes them NaN, as in numpy. With more than ``hold`` values the two order statistics around each
    quantile are found by :func:`order_statistics` and interpolated as numpy does.
    """

    def __init__(self, spill_dir=None, hold: int = HOLD_VALUES):
        self.hold = max(1, hold)
        self.spill_dir = spill_dir
        self.buf: list[float] = []
        self.file = None
        self.m = 0  # values stored (NaN excluded)
        self.nan = False

    def add(self, v: float) -> None:
        if v != v:
            self.nan = True
            return
        self.buf.append(v)
        self.m += 1
        if len(self.buf) >= self.hold:
            if self.file is None:
                import tempfile

                self.file = tempfile.TemporaryFile(prefix=".summary-", dir=self.spill_dir)
            np.asarray(self.buf, dtype=np.float64).tofile(self.file)
            self.buf.clear()

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None

    def _chunks(self):
        if self.file is not None:
            self.file.flush()
            self.file.seek(0)
            while True:
                a = np.fromfile(self.file, dtype=np.float64, count=self.hold)
                if not a.size:
                    break
                yield a
        if self.buf:
            yield np.asarray(self.buf, dtype=np.float64)

    def _stats(self, ranks):
        return order_statistics(self._chunks, ranks)

    def median(self) -> float | None:
        if not self.m:
            return None if not self.nan else float("nan")
        if self.nan:
            return float("nan")
        if self.file is None:
            with np.errstate(invalid="ignore"):  # inf - inf is NaN, as it should be; no warning on stderr
                return float(np.median(np.asarray(self.buf, dtype=np.float64)))
        m = self.m
        if m % 2:
            return self._stats([m // 2])[m // 2]
        v = self._stats([m // 2 - 1, m // 2])
        return float((np.float64(v[m // 2 - 1]) + np.float64(v[m // 2])) / np.float64(2.0))

    def percentile(self, q: float) -> float | None:
        if not self.m:
            return None if not self.nan else float("nan")
        if self.nan:
            return float("nan")
        if self.file is None:
            with np.errstate(invalid="ignore"):
                return float(np.percentile(np.asarray(self.buf, dtype=np.float64), q))
        m = self.m
        virtual = (m - 1) * float(np.true_divide(q, 100))  # numpy's "linear" method, step by step
        prev = math.floor(virtual)
        nxt = prev + 1
        if virtual >= m - 1:
            prev = nxt = m - 1
        gamma = virtual - prev
        v = self._stats([prev, nxt])
        a, b = v[prev], v[nxt]
        diff = b - a
        return float(b - diff * (1 - gamma)) if gamma >= 0.5 else float(a + diff * gamma)


def _f(s: str) -> float | None:
    return float(s) if s != "" else None


class Summary:
    """The summary row of one robot x solver x suite, built from its trials.csv rows one at a time in bounded
    memory (see :func:`summarize` for what each value is).

    Args:
        spill_dir: where columns longer than ``hold`` values keep the rest (temporary files, removed by
            :meth:`close`); None for the system's temporary directory.
        hold: values per column held in memory.
    """

    MEDIAN = ("iterations", "searches", "time_s", "time_fail", "time_norm", "pos_err", "pos_err_excess", "rot_err",
              "solutions")
    P95 = ("time_s", "pos_err", "rot_err", "max_dq_norm", "max_dq_raw")
    P99 = ("pos_err", "rot_err")

    SUCCESS_ONLY = ("time_s", "time_norm")  # the headline times are those of the successes
    FAIL_ONLY = ("time_fail",)  # time_s of the trials that did not succeed

    def __init__(self, spill_dir=None, hold: int = HOLD_VALUES, family: str = ""):
        names = set(self.MEDIAN) | set(self.P95) | set(SIM_COLUMNS)
        self.cols = {c: Column(spill_dir, hold) for c in sorted(names)}
        self.family = family
        self.key = None
        self.n = self.k = self.pose_ok = self.violations = self.unstable = 0
        self.branches: set[str] = set()  # at most the closed forms' 8 labels
        self.wrong = [0, 0]  # trials with a solution set: with a wrong solution, in all
        self.missing = [0, 0]  # trials with a solution set and a truth: missing a solution, in all
        self.collided = [0, 0]  # trials with a collision check: in collision, in all

    def add(self, row: dict) -> None:
        """One trial's row (its trials.csv cells by column name, as strings)."""
        if self.key is None:
            self.key = (row["robot"], row["solver"], row["suite"])
        self.n += 1
        ok = row["success"] == "1"
        self.k += ok
        self.pose_ok += row["pose_ok"] == "1"
        for c, col in self.cols.items():
            if (c in self.SUCCESS_ONLY and not ok) or (c in self.FAIL_ONLY and ok):
                continue
            v = _f(row["time_s" if c == "time_fail" else c])
            if v is not None:
                col.add(v)
        self.unstable += row.get("status") == "unstable"
        lv = _f(row["limit_violation"])
        if lv is not None and lv > LIMIT_TOL:
            self.violations += 1
        if row.get("branch", "") != "":
            self.branches.add(row["branch"])
        if row.get("wrong", "") != "":
            self.wrong[0] += int(row["wrong"]) > 0
            self.wrong[1] += 1
        if row.get("missing", "") != "":
            self.missing[0] += int(row["missing"]) > 0
            self.missing[1] += 1
        if row.get("collision_ok", "") != "":
            self.collided[0] += row["collision_ok"] == "0"
            self.collided[1] += 1

    def close(self) -> None:
        for col in self.cols.values():
            col.close()

    def result(self) -> dict:
        if not self.n:
            raise ValueError("summarize needs at least one trial")
        n, k, c = self.n, self.k, self.cols
        lo, hi = wilson(k, n)
        return {
            "robot": self.key[0], "solver": self.key[1], "family": self.family, "suite": self.key[2], "n": n,
            "success_rate": k / n, "success_ci_low": lo, "success_ci_high": hi,
            "pose_ok_rate": self.pose_ok / n,
            "iters_median": c["iterations"].median(),
            "searches_median": c["searches"].median(),
            "time_median_s": c["time_s"].median(),
            "time_p95_s": c["time_s"].percentile(95),
            "time_fail_median_s": c["time_fail"].median(),
            "time_norm_median": c["time_norm"].median(),
            "pos_err_median": c["pos_err"].median(), "pos_err_p95": c["pos_err"].percentile(95),
            "pos_err_p99": c["pos_err"].percentile(99),
            "pos_err_excess_median": c["pos_err_excess"].median(),
            "rot_err_median": c["rot_err"].median(), "rot_err_p95": c["rot_err"].percentile(95),
            "rot_err_p99": c["rot_err"].percentile(99),
            "max_dq_norm_p95": c["max_dq_norm"].percentile(95),
            "max_dq_raw_p95": c["max_dq_raw"].percentile(95),
            "limit_violations": self.violations,
            "branches": len(self.branches) or None,
            "solutions_median": c["solutions"].median(),
            "wrong_rate": self.wrong[0] / self.wrong[1] if self.wrong[1] else None,
            "missing_rate": self.missing[0] / self.missing[1] if self.missing[1] else None,
            "collision_rate": self.collided[0] / self.collided[1] if self.collided[1] else None,
            **{f"{x}_{stat}": (c[x].median() if stat == "median" else c[x].percentile(95))
               for x in SIM_COLUMNS for stat in ("median", "p95")},
            "unstable": self.unstable if _is_sim(self.key[2]) else None,
        }


def summarize(rows, spill_dir=None, hold: int = HOLD_VALUES, family: str = "") -> dict:
    """The summary row of one robot x solver x suite from its trials.csv rows (dicts of strings), its
    solver of ``family``.

    success_rate = successes / n, where error and timeout trials count as failures (a success is
    the pose within tolerance and q inside the joint limits); pose_ok_rate the same for the pose alone;
    the medians and percentiles (numpy's, linear interpolation) are over the trials that have the
    value; time_median_s, time_p95_s and time_norm_median are over the successes (empty without
    one), time_fail_median_s over the trials that did not succeed;
    limit_violations counts trials with limit_violation > LIMIT_TOL; branches the distinct values of
    branch (empty when no trial has one: no closed form, the trajectory suite, or no success);
    solutions_median the median of solutions, wrong_rate and missing_rate the fractions of the trials
    with a solution set (a missing count) that have at least one wrong (missing) solution, as IKFast's
    test reports them (empty for solvers that return one answer). Memory is bounded whatever the
    number of rows (:class:`Summary`).
    """
    acc = Summary(spill_dir, hold, family)
    try:
        for r in rows:
            acc.add(r)
        return acc.result()
    finally:
        acc.close()


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p of ``b`` and ``c`` discordant pairs: under no difference each discordant
    pair falls either way with probability 1/2, so p = min(1, 2 P(X <= min(b, c))), X ~ Binomial(b + c, 1/2).
    1 when there is no discordant pair."""
    if b < 0 or c < 0:
        raise ValueError("discordant counts must be >= 0")
    m = b + c
    if m == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(m, i) for i in range(k + 1))
    return min(1.0, float(2 * tail / (2 ** m)) if m < 1000 else math.exp(math.log(2 * tail) - m * math.log(2)))


def paired_drop_interval(b: int, c: int, n: int, z: float = WILSON_Z) -> tuple[float, float, float]:
    """(drop, low, high) of the success rate from A to B over n paired trials, b of them solved by A alone
    and c by B alone: drop = (b - c) / n, and its 95% interval conditional on the b + c discordant pairs,
    (b + c) / n (2 pi - 1) at the ends of the Wilson interval of pi = b / (b + c). [0, 0] when no pair is
    discordant: unchanged deterministic code on the same targets differs in none."""
    if n <= 0:
        raise ValueError("paired_drop_interval needs n >= 1")
    m = b + c
    if m == 0:
        return 0.0, 0.0, 0.0
    lo, hi = wilson(b, m, z)
    f = m / n
    return (b - c) / n, f * (2 * lo - 1), f * (2 * hi - 1)


BOOTSTRAP = 2000  # resamples of a bootstrap interval
BOOTSTRAP_SEED = 0


def median_ratio_ci(a, b, resamples: int = BOOTSTRAP, seed: int = BOOTSTRAP_SEED) -> tuple[float, float, float]:
    """(median, low, high) of the paired ratios a_i / b_i (positive, finite) with a 95% percentile bootstrap
    interval over ``resamples`` resamples of the pairs (seeded: the same data give the same interval).
    NaNs without a pair."""
    r = np.asarray(a, dtype=float) / np.asarray(b, dtype=float)
    r = r[np.isfinite(r) & (r > 0)]
    m = r.size
    if m == 0:
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    meds = np.empty(resamples)
    step = max(1, (1 << 22) // m)  # resamples per chunk: at most ~4M indices in memory
    for i in range(0, resamples, step):
        k = min(step, resamples - i)
        meds[i:i + k] = np.median(r[rng.integers(0, m, size=(k, m))], axis=1)
    lo, hi = np.percentile(meds, [2.5, 97.5])
    return float(np.median(r)), float(lo), float(hi)
