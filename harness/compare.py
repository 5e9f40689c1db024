"""``ikbench compare BASE NEW``: is NEW worse than BASE, beyond noise?

Both runs are read from their ``summary.csv`` (one row per robot x solver x suite). For
every group present in both, two questions are asked, each with a rule chosen so that
the noise of a shared machine does not count as a regression:

**Reliability.** With p_b, p_n the success rates and [l_b, u_b], [l_n, u_n] their 95%
Wilson intervals (the ``success_ci_*`` columns), the 95% interval of the drop
d = p_b - p_n is Newcombe's hybrid score interval (Newcombe 1998, method 10), built from
the two Wilson intervals::

    L = d - sqrt((p_b - l_b)^2 + (u_n - p_n)^2)
    U = d + sqrt((u_b - p_b)^2 + (p_n - l_n)^2)

The group is **less reliable** when L > max_success_drop / 100: the drop is larger than
the tolerated drop even at the optimistic end of its interval. A difference that the
sample sizes cannot tell from chance (20/20 against 16/20, for example) is quiet; the
same seed gives the same targets, so unchanged deterministic code gives d = 0 exactly.

**Speed.** The time basis is, in order of preference:

1. ``time_floor_norm``, when both runs have trials.csv and a calibration in run.json. Per
   trial, ``time_per_iter_s`` (trials with at least one iteration) divided by one call of
   the calibration workload at the run's fastest (run.json ``calibration.call_floor_s``,
   harness/timing.py): "one iteration costs k FK+Jacobian+6x6-solve calls". The group's
   ``time_floor_norm`` is the smallest over its trials. The ratio r compared with the
   threshold pairs the runs by trial: trials are cut into blocks of ``FLOOR_BLOCK`` (20)
   consecutive indices, the same seed giving the same targets the same indices; in each
   block r_b = (smallest NEW value) / (smallest BASE value) over the trials present in
   both; r = median over the blocks of r_b. Runs drawn with another seed or start
   (run.json ``args``) are not paired: r = ratio of the two groups' smallest values.
2. ``time_norm_median`` (r = NEW / BASE), when every compared group of both runs has it.
3. ``time_median_s`` (r = NEW / BASE).

The group is **slower** when r > max_slowdown (a ratio, default 1.25). Why floors and not
medians: the noise of a shared machine only ever adds time (preemptions, a busy host
behind the virtual CPU, which inflates CPU-time clocks too), and it comes in windows of
about a second that slow a whole run of consecutive trials. The fastest iteration of a
block is the cost of an undisturbed iteration, and the calibration's fastest call that
of an undisturbed workload call, so their ratio stays put while any median swings with
the load. Why paired blocks and not one floor per group: a solver's iterations may cost
more on some targets than on others (lm's stuck searches iterate cheaper), and a single
floor then depends on whether those few targets met a quiet moment; pairing the same
targets and taking the median over blocks removes that. Measured on this 2-core machine
under load average 4-9 from other jobs (4 groups of 200 trials per solver; 36 pairs of 9
reruns of unchanged code, and 40 reruns against a base and the committed baseline):
r in 0.87..1.16 for dls and 0.73..1.30 for lm, against 0.4..4.1 for ratios of
time_norm_median or time_median_s; with dls slowed 1.5x, r in 1.32..2.22 for dls. The default 1.25 sits near the
geometric middle of 1.0 (unchanged) and 1.5 (a 50% slowdown): sqrt(1.5) = 1.22.

What floors cannot see: a slowdown that hits only some targets, or a cost per solve
rather than per iteration; medians and p95 are shown for those, and more iterations show
in ``iters med`` (deterministic for a given seed: gate on it). A floor needs many
iterations per group to find quiet moments: with 20 trials of a few iterations each
(``--quick``) it is as noisy as a median, so gate timing on n = 200.

**Re-measuring** (``--confirm N``, default 3). Floors cannot see past a window in which a
co-tenant slows a whole group (a CI run measured x1.43 on panda/dls/near-singular while
the same solver gave x0.995 on the other suite). So a group slower on the time floor is run
again from NEW's run.json arguments (same seed, same targets, the code installed here,
local workers, a temporary directory), up to N times. After each rerun, every trial keeps
its fastest measurement so far (:func:`pool`; noise only adds time) and the paired ratio is
taken again; the group stays slower only when it is above the line after all N reruns. A
real slowdown is in the code, so it is in every measurement and pooling cannot hide it. NEW made at another
git commit than the code here is not re-measured (the reason says so).

A group's verdict is ``ok``, or ``REGRESSION`` with the reasons; groups in only one of
the runs are listed and not judged. Exit status: 1 if any group regressed, else 0;
bad input raises :class:`robots.errors.RunError` (exit 2).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from robots.errors import RunError

from .report import SUMMARY_COLUMNS  # DESIGN.md's columns, one definition

KEY_COLUMNS = ("robot", "solver", "suite")
NUMERIC_COLUMNS = tuple(c for c in SUMMARY_COLUMNS if c not in KEY_COLUMNS)
FLOOR_METRIC = "time_floor_norm"  # derived from trials.csv and run.json (see the module docstring)
FLOOR_BLOCK = 20  # trials per block of the paired floor ratio
DEFAULT_CONFIRM = 3  # reruns of NEW's slower group before it is called slower (compare and gate --confirm)
METRICS = NUMERIC_COLUMNS + (FLOOR_METRIC,)
# Arguments of `ikbench run` that change what a success is: runs that differ in them are not comparable.
TOLERANCE_ARGS = ("tol_pos", "tol_rot", "strict")

DEFAULT_MAX_SLOWDOWN = 1.25
DEFAULT_MAX_SUCCESS_DROP = 1.0  # [percentage points]


@dataclass(frozen=True)
class Run:
    """A run's summary as read from disk.

    Attributes:
        label: how messages name it ("BASE", "NEW", "baseline").
        path: the summary.csv it was read from.
        rows: (robot, solver, suite) -> {column: float or None (empty cell)}.
        meta: run.json next to the summary, or {} when there is none.
    """

    label: str
    path: Path
    rows: dict[tuple[str, str, str], dict[str, float | None]]
    meta: dict = field(default_factory=dict)
    has_floor: bool = False  # trials.csv and a calibration in run.json: time_floor_norm computed
    per_iter: dict = field(default_factory=dict)  # key -> {trial: time_per_iter_s / call_floor_s}

    @property
    def suites(self) -> set[str]:
        return {k[2] for k in self.rows}


def load_run(path: str | Path, label: str) -> Run:
    """Read a run directory (its summary.csv) or a summary.csv file.

    Args:
        path: a run directory or a summary.csv.
        label: the name used in error messages ("BASE", "NEW", ...).

    Raises:
        RunError: missing files, columns other than DESIGN.md's, a malformed value, a
            repeated group, or no rows.
    """
    p = Path(path)
    if not p.exists():
        raise RunError(f"{label} {path}: no such file or directory")
    if p.is_dir():
        summary = p / "summary.csv"
        if not summary.is_file():
            raise RunError(f"{label} {path}: not an ikbench run (no summary.csv)")
    else:
        summary = p
    try:
        with open(summary, newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            body = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise RunError(f"{label} {summary}: cannot read: {e}") from None
    if header is None:
        raise RunError(f"{label} {summary}: empty file (no header)")
    if tuple(header) != SUMMARY_COLUMNS:
        missing = [c for c in SUMMARY_COLUMNS if c not in header]
        unexpected = [c for c in header if c not in SUMMARY_COLUMNS]
        parts = []
        if missing:
            parts.append("missing " + ", ".join(missing))
        if unexpected:
            parts.append("unexpected " + ", ".join(unexpected))
        if not parts:
            parts.append("same names in another order")
        raise RunError(f"{label} {summary}: columns do not match summary.csv: {'; '.join(parts)}")
    rows: dict[tuple[str, str, str], dict[str, float | None]] = {}
    for lineno, cells in enumerate(body, start=2):
        if not cells:
            continue
        if len(cells) != len(SUMMARY_COLUMNS):
            raise RunError(f"{label} {summary} line {lineno}: {len(cells)} cells, expected {len(SUMMARY_COLUMNS)}")
        rec = dict(zip(SUMMARY_COLUMNS, cells))
        key = (rec["robot"], rec["solver"], rec["suite"])
        if key in rows:
            raise RunError(f"{label} {summary} line {lineno}: {'/'.join(key)} appears twice")
        values: dict[str, float | None] = {}
        for c in NUMERIC_COLUMNS:
            s = rec[c].strip()
            if s == "" or s.lower() == "nan":
                values[c] = None
                continue
            try:
                values[c] = float(s)
            except ValueError:
                raise RunError(f"{label} {summary} line {lineno}: {c}={s!r} is not a number") from None
        rows[key] = values
    if not rows:
        raise RunError(f"{label} {summary}: no rows")
    meta = {}
    run_json = summary.parent / "run.json"
    if run_json.is_file():
        try:
            meta = json.loads(run_json.read_text())
        except (OSError, ValueError) as e:
            raise RunError(f"{label} {run_json}: not valid JSON: {e}") from None
        if not isinstance(meta, dict):
            raise RunError(f"{label} {run_json}: not a JSON object")
    per_trial = trial_times(summary.parent / "trials.csv", label)
    unit = calibration_call_s(meta)
    has_floor = per_trial is not None and unit is not None
    per_iter = {k: {t: v / unit for t, v in d.items()} for k, d in per_trial.items()} if has_floor else {}
    for key, values in rows.items():
        d = per_iter.get(key)
        values[FLOOR_METRIC] = min(d.values()) if d else None
    return Run(label, summary, rows, meta, has_floor, per_iter)


def calibration_call_s(meta: dict) -> float | None:
    """One calibration call at the run's fastest [s] (run.json ``calibration.call_floor_s``), or None."""
    cal = meta.get("calibration")
    low = cal.get("call_floor_s") if isinstance(cal, dict) else None
    if not (isinstance(low, (int, float)) and not isinstance(low, bool) and math.isfinite(low) and low > 0):
        return None
    return float(low)


def trial_times(trials: Path, label: str) -> dict[tuple[str, str, str], dict[int, float]] | None:
    """Per group, trial -> time_per_iter_s [s] of its trials with at least one iteration; None without trials.csv.

    Raises:
        RunError: a trials.csv without the columns this needs, or a cell that is not a number.
    """
    if not trials.is_file():
        return None
    need = ("robot", "solver", "suite", "trial", "iterations", "time_per_iter_s")
    out: dict[tuple[str, str, str], dict[int, float]] = {}
    try:
        with open(trials, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in need if c not in (reader.fieldnames or ())]
            if missing:
                raise RunError(f"{label} {trials}: columns do not match trials.csv: missing {', '.join(missing)}")
            for lineno, r in enumerate(reader, start=2):
                it, tpi = r["iterations"].strip(), r["time_per_iter_s"].strip()
                if not it or not tpi:
                    continue
                try:
                    trial, it_n, tpi_s = int(r["trial"]), float(it), float(tpi)
                except ValueError:
                    raise RunError(f"{label} {trials} line {lineno}: trial={r['trial']!r}, iterations={it!r}, "
                                   f"time_per_iter_s={tpi!r} must be numbers") from None
                if it_n >= 1 and math.isfinite(tpi_s) and tpi_s > 0:
                    out.setdefault((r["robot"], r["solver"], r["suite"]), {})[trial] = tpi_s
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise RunError(f"{label} {trials}: cannot read: {e}") from None
    return out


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


def newcombe_drop_interval(p_b: float, lo_b: float, hi_b: float,
                           p_n: float, lo_n: float, hi_n: float) -> tuple[float, float]:
    """95% interval of the drop p_b - p_n from the two Wilson intervals (Newcombe's method 10).

    Returns:
        (L, U) with L = d - sqrt((p_b - lo_b)^2 + (hi_n - p_n)^2) and
        U = d + sqrt((hi_b - p_b)^2 + (p_n - lo_n)^2), d = p_b - p_n (fractions, not %).
    """
    d = p_b - p_n
    return (d - math.hypot(p_b - lo_b, hi_n - p_n), d + math.hypot(hi_b - p_b, p_n - lo_n))


@dataclass(frozen=True)
class GroupComparison:
    """One robot x solver x suite compared; ``None`` where a value is missing."""

    key: tuple[str, str, str]
    base: dict | None
    new: dict | None
    basis: str
    success_drop_pp: float | None = None
    drop_interval_pp: tuple[float, float] | None = None
    time_ratio: float | None = None
    p95_ratio: float | None = None
    reasons: tuple[str, ...] = ()
    remeasured: tuple[float | None, ...] = ()  # time ratios of NEW's reruns (--confirm), in order
    first_ratio: float | None = None  # the time ratio as first measured, when re-measured

    @property
    def regressed(self) -> bool:
        return bool(self.reasons)

    @property
    def verdict(self) -> str:
        if self.base is None:
            return "only in NEW"
        if self.new is None:
            return "only in BASE"
        if self.reasons:
            return "REGRESSION: " + "; ".join(self.reasons)
        if self.remeasured:
            return f"ok (time x{self.first_ratio:.2f} re-measured: x{self.time_ratio:.2f})"
        return "ok"


@dataclass(frozen=True)
class Comparison:
    base: Run
    new: Run
    basis: str
    max_slowdown: float
    max_success_drop: float
    groups: tuple[GroupComparison, ...]

    @property
    def regressions(self) -> list[GroupComparison]:
        return [g for g in self.groups if g.regressed]


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not b > 0 or not math.isfinite(a) or not math.isfinite(b):
        return None
    return a / b


def check_thresholds(max_slowdown: float, max_success_drop: float) -> None:
    """Raise RunError unless max_slowdown >= 1 and 0 <= max_success_drop <= 100 (finite)."""
    if not (isinstance(max_slowdown, (int, float)) and math.isfinite(max_slowdown) and max_slowdown >= 1):
        raise RunError(f"--max-slowdown must be a ratio >= 1 (1.25 = 25% slower), got {max_slowdown}")
    if not (isinstance(max_success_drop, (int, float)) and 0 <= max_success_drop <= 100):
        raise RunError(f"--max-success-drop must be in percentage points between 0 and 100, got {max_success_drop}")


def check_comparable(base: Run, new: Run) -> None:
    """Raise RunError when the runs cover different suites or used different tolerances."""
    if base.suites != new.suites:
        raise RunError(f"runs of different suites: {base.label} has {', '.join(sorted(base.suites))}; "
                       f"{new.label} has {', '.join(sorted(new.suites))}")
    ab, an = base.meta.get("args"), new.meta.get("args")
    if isinstance(ab, dict) and isinstance(an, dict):
        for k in TOLERANCE_ARGS:
            if k in ab and k in an and ab[k] != an[k]:
                raise RunError(f"runs with different {k}: {base.label} has {ab[k]}, {new.label} has {an[k]}")
    if not set(base.rows) & set(new.rows):
        raise RunError(f"no robot x solver x suite in common between {base.label} and {new.label}")


def time_ratio(base: Run, new: Run, key: tuple[str, str, str]) -> float | None:
    """NEW's time floor over BASE's for one group, paired by blocks of trials (:func:`paired_floor_ratio`).

    The per-trial times are already divided by each run's calibration call floor, so this
    is machine-independent. None when either run lacks trials.csv or calibration, or the
    group has no trial with iterations in both.
    """
    a, b = base.per_iter.get(key), new.per_iter.get(key)
    if not a or not b:
        return None
    if not same_trials(base, new):  # the same index is another target: compare the plain floors
        return min(b.values()) / min(a.values())
    return paired_floor_ratio(a, b)


def rerun_config(run: Run, key: tuple[str, str, str]):
    """The RunConfig that re-measures one robot x solver x suite of ``run``: its run.json arguments
    (seed, start, n, tolerances, iteration cap, batch, workers), that group alone, local workers.

    Raises:
        RunError: run.json has no usable arguments, or it was made at another git commit than
            the code here (a rerun would measure different code).
    """
    from .runner import RunConfig, _git_commit

    args = run.meta.get("args")
    if not isinstance(args, dict) or not all(k in args for k in ("robots", "solvers", "suites", "seed", "n")):
        raise RunError("run.json has no run arguments to repeat")
    git = run.meta.get("git")
    made_at = git.get("commit") if isinstance(git, dict) else None
    here = _git_commit().get("commit")
    if made_at and here and made_at != here:
        raise RunError(f"the run was made at commit {made_at[:12]}, the code here is {here[:12]}")
    d = dict(args, robots=[key[0]], solvers=[key[1]], suites=[key[2]], executor="local", scheduler=None)
    try:
        return RunConfig.from_dict(d)
    except (TypeError, ValueError) as e:
        raise RunError(f"run.json's arguments cannot be repeated: {e}") from None


def remeasure(cfg, out: Path, label: str) -> Run:
    """Run ``cfg`` (from :func:`rerun_config`) into the new directory ``out`` and load it."""
    from . import runner

    runner.run(cfg, out, progress=False)
    return load_run(out, label)


def pool(run: Run, rerun: Run, key: tuple[str, str, str]) -> Run:
    """``run`` with group ``key``'s per-trial times replaced by the faster of ``run``'s and ``rerun``'s.

    Noise only ever adds time, so the faster of two measurements of one trial is the better one,
    and the pooled floor is the floor of all of them: a window that slowed some blocks of trials
    in the run and others in a rerun leaves none slowed. A slower solver is slower in every
    measurement, so pooling cannot hide it. Both sides are put in units of the smaller of the
    two fastest calibration calls (each an estimate of one undisturbed call on this machine; a
    rerun of one group calibrates for a second, so its own floor alone is higher and would make
    it look faster than it is: measured, a 1.5x slower dls rerun at x1.035 with it, x1.55 without).
    Without floors on both sides, ``run`` is returned unchanged.
    """
    ua, ub = calibration_call_s(run.meta), calibration_call_s(rerun.meta)
    a, b = run.per_iter.get(key), rerun.per_iter.get(key)
    if not (run.has_floor and rerun.has_floor and ua and ub and a and b):
        return run
    unit = min(ua, ub)
    merged = {t: v * ua / unit for t, v in a.items()}
    for t, v in b.items():
        merged[t] = min(merged.get(t, math.inf), v * ub / unit)
    per_iter = {k: ({t: v * ua / unit for t, v in d.items()} if k != key else merged)
                for k, d in run.per_iter.items()}
    rows = {k: dict(v, **{FLOOR_METRIC: min(per_iter[k].values()) if per_iter.get(k) else None})
            for k, v in run.rows.items()}
    meta = dict(run.meta, calibration=dict(run.meta["calibration"], call_floor_s=unit))
    return replace(run, rows=rows, meta=meta, per_iter=per_iter)


def confirm_slower(c: Comparison, attempts: int, log=None) -> Comparison:
    """Re-measure NEW's groups that are slower on the time floor, up to ``attempts`` times each.

    After each rerun the group's trials are pooled with NEW's and the earlier reruns' (:func:`pool`:
    per trial the fastest measurement) and the paired ratio against BASE is taken again. A group
    whose pooled ratio comes within ``c.max_slowdown`` loses its "time" reason (its verdict shows
    the first and the final ratio); one that stays above keeps it, with every ratio. Only the
    paired time-floor basis is re-measured (the reruns have trials.csv and a calibration, like
    NEW), and only when NEW's run.json can be repeated (see :func:`rerun_config`); otherwise
    the reason says why it was not. ``log`` (stderr) gets a line per rerun.
    """
    import sys
    import tempfile

    log = log or sys.stderr
    slow = [g for g in c.groups if c.basis == FLOOR_METRIC and g.time_ratio is not None
            and g.time_ratio > c.max_slowdown]
    if not slow or attempts == 0:
        return c
    by_key = {g.key: g for g in c.groups}
    with tempfile.TemporaryDirectory(prefix="ikbench-compare-") as tmp:
        for g in slow:
            others = tuple(r for r in g.reasons if not r.startswith("time x"))
            try:
                cfg = rerun_config(c.new, g.key)
            except RunError as e:
                by_key[g.key] = replace(g, reasons=(*others, f"time x{g.time_ratio:.2f} > {c.max_slowdown:g} "
                                                               f"(not re-measured: {e})"))
                continue
            ratios: list[float | None] = []
            pooled = c.new
            for attempt in range(1, attempts + 1):
                print(f"compare: {'/'.join(g.key)} is slower (x{g.time_ratio:.2f}); re-measuring NEW "
                      f"(rerun {attempt} of {attempts})", file=log, flush=True)
                rerun = remeasure(cfg, Path(tmp) / f"{attempt}-{'-'.join(g.key)}",
                                  f"rerun {attempt} of {'/'.join(g.key)}")
                pooled = pool(pooled, rerun, g.key)
                ratios.append(time_ratio(c.base, pooled, g.key))
                if ratios[-1] is not None and ratios[-1] <= c.max_slowdown:
                    break
            final = next((r for r in reversed(ratios) if r is not None), g.time_ratio)
            tried = ", ".join("-" if r is None else f"{r:.2f}" for r in [g.time_ratio, *ratios])
            if final <= c.max_slowdown:
                by_key[g.key] = replace(g, reasons=others, time_ratio=final, remeasured=tuple(ratios),
                                        first_ratio=g.time_ratio)
            else:
                by_key[g.key] = replace(g, reasons=(*others, f"time x{final:.2f} > {c.max_slowdown:g} in NEW "
                                                               f"and {len(ratios)} reruns (x{tried})"),
                                        time_ratio=final, remeasured=tuple(ratios), first_ratio=g.time_ratio)
    return replace(c, groups=tuple(by_key[g.key] for g in c.groups))


def same_trials(base: Run, new: Run) -> bool:
    """True when run.json says both runs drew their trials alike (seed and start), so index i is the same target."""
    ab, an = base.meta.get("args"), new.meta.get("args")
    if not (isinstance(ab, dict) and isinstance(an, dict)):
        return False
    return all(k in ab and k in an and ab[k] == an[k] for k in ("seed", "start"))


def compare(base: Run, new: Run, max_slowdown: float = DEFAULT_MAX_SLOWDOWN,
            max_success_drop: float = DEFAULT_MAX_SUCCESS_DROP) -> Comparison:
    """Compare two runs group by group with the rules of this module's docstring.

    Args:
        base, new: the runs (see :func:`load_run`).
        max_slowdown: the largest tolerated ratio of median times, new / base.
        max_success_drop: the largest tolerated drop of success rate [percentage points].

    Raises:
        RunError: thresholds out of range, or runs that are not comparable.
    """
    check_thresholds(max_slowdown, max_success_drop)
    check_comparable(base, new)
    common = sorted(set(base.rows) & set(new.rows))
    if base.has_floor and new.has_floor:
        basis = FLOOR_METRIC
    elif all(base.rows[k]["time_norm_median"] is not None and new.rows[k]["time_norm_median"] is not None
             for k in common):
        basis = "time_norm_median"
    else:
        basis = "time_median_s"
    groups = []
    for key in sorted(set(base.rows) | set(new.rows)):
        b, n = base.rows.get(key), new.rows.get(key)
        if b is None or n is None:
            groups.append(GroupComparison(key, b, n, basis))
            continue
        reasons = []
        drop_pp = interval = None
        pb, pn = b["success_rate"], n["success_rate"]
        if pb is not None and pn is not None:
            drop_pp = 100.0 * (pb - pn)
            cis = (b["success_ci_low"], b["success_ci_high"], n["success_ci_low"], n["success_ci_high"])
            if None not in cis:
                lo, hi = newcombe_drop_interval(pb, cis[0], cis[1], pn, cis[2], cis[3])
                interval = (100.0 * lo, 100.0 * hi)
                if interval[0] > max_success_drop:
                    reasons.append(f"success -{drop_pp:.1f} pp (95% interval of the drop "
                                   f"{interval[0]:.1f}..{interval[1]:.1f} > {max_success_drop:g})")
        if basis == FLOOR_METRIC:
            r = time_ratio(base, new, key)
        else:
            r = _ratio(n[basis], b[basis])
        if r is not None and r > max_slowdown:
            reasons.append(f"time x{r:.2f} > {max_slowdown:g}")
        groups.append(GroupComparison(key, b, n, basis, drop_pp, interval, r,
                                      _ratio(n["time_p95_s"], b["time_p95_s"]), tuple(reasons)))
    return Comparison(base, new, basis, max_slowdown, max_success_drop, tuple(groups))


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def _time_fmt(x: float | None) -> str:
    """Seconds with 3 significant digits in ns, us, ms or s, whichever keeps the number under 1000."""
    if x is None:
        return "-"
    for unit, scale in (("ns", 1e-9), ("us", 1e-6), ("ms", 1e-3)):
        if abs(x) / scale < 999.5:
            return f"{x / scale:.3g}{unit}"
    return f"{x:.3g}s"


def _get(d: dict | None, col: str) -> float | None:
    return None if d is None else d[col]


def format_table(c: Comparison) -> str:
    """The comparison as a fixed-width text table, one line per group, then the rules and a verdict line.

    Each cell shows BASE -> NEW; "d" columns the change (percentage points, iterations) and
    "x" columns the ratio NEW / BASE.
    """
    head = ("robot", "solver", "suite", "success %", "d pp", "iters med", "d", "time med", "x",
            "time p95", "x", "norm med", "x", "floor", "x", "verdict")
    lines = []
    for g in c.groups:
        b, n = g.base, g.new
        sb, sn = _get(b, "success_rate"), _get(n, "success_rate")
        ib, inew = _get(b, "iters_median"), _get(n, "iters_median")
        lines.append((
            *g.key,
            f"{_num(None if sb is None else 100 * sb, '.1f')} -> {_num(None if sn is None else 100 * sn, '.1f')}",
            _num(None if g.success_drop_pp is None else 0.0 - g.success_drop_pp, "+.1f"),
            f"{_num(ib, 'g')} -> {_num(inew, 'g')}",
            _num(None if ib is None or inew is None else inew - ib, "+g"),
            f"{_time_fmt(_get(b, 'time_median_s'))} -> {_time_fmt(_get(n, 'time_median_s'))}",
            _num(_ratio(_get(n, "time_median_s"), _get(b, "time_median_s")), ".2f"),
            f"{_time_fmt(_get(b, 'time_p95_s'))} -> {_time_fmt(_get(n, 'time_p95_s'))}",
            _num(g.p95_ratio, ".2f"),
            f"{_num(_get(b, 'time_norm_median'), '.4g')} -> {_num(_get(n, 'time_norm_median'), '.4g')}",
            _num(_ratio(_get(n, "time_norm_median"), _get(b, "time_norm_median")), ".2f"),
            f"{_num(_get(b, FLOOR_METRIC), '.4g')} -> {_num(_get(n, FLOOR_METRIC), '.4g')}",
            _num(g.time_ratio if g.basis == FLOOR_METRIC else
                 _ratio(_get(n, FLOOR_METRIC), _get(b, FLOOR_METRIC)), ".2f"),
            g.verdict))
    widths = [max(len(h), *(len(r[i]) for r in lines)) for i, h in enumerate(head)]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip()]
    out += ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in lines]
    judged = sum(1 for g in c.groups if g.base is not None and g.new is not None)
    bad = len(c.regressions)
    out.append("")
    out.append(f"{c.base.label} {c.base.path} -> {c.new.label} {c.new.path}")
    basis = ("time_floor_norm ratio (paired by blocks of trials)" if c.basis == FLOOR_METRIC
             else f"{c.basis} ratio")
    out.append(f"rules: slower when the {basis} > {c.max_slowdown:g}; less reliable when the 95% "
               f"interval of the success drop lies above {c.max_success_drop:g} pp")
    out.append(f"{bad} of {judged} groups regressed" if bad else f"no regression in {judged} groups")
    return "\n".join(out)


def run_compare(base_path: str, new_path: str, max_slowdown: float = DEFAULT_MAX_SLOWDOWN,
                max_success_drop: float = DEFAULT_MAX_SUCCESS_DROP, out=None, attempts: int = DEFAULT_CONFIRM) -> int:
    """Load, compare, re-measure NEW's slower groups up to ``attempts`` times (:func:`confirm_slower`),
    print the table to ``out`` (stdout); return the exit status (0 or 1)."""
    import sys

    check_thresholds(max_slowdown, max_success_drop)
    if not isinstance(attempts, int) or isinstance(attempts, bool) or attempts < 0:
        raise RunError(f"--confirm must be an integer >= 0 (reruns of a slower group), got {attempts!r}")
    c = compare(load_run(base_path, "BASE"), load_run(new_path, "NEW"), max_slowdown, max_success_drop)
    c = confirm_slower(c, attempts)
    print(format_table(c), file=out or sys.stdout)
    return 1 if c.regressions else 0


def _float_arg(text: str, option: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise RunError(f"{option} must be a number, got {text!r}") from None


def add_subcommand(sub) -> None:
    """Register ``ikbench compare`` on the CLI's subparsers (harness/cli.py calls this)."""
    p = sub.add_parser("compare", help="compare two runs; exit 1 on a regression beyond the thresholds",
                       description="Compare NEW against BASE per robot x solver x suite; exit 1 if NEW is slower "
                                   "or less reliable beyond the thresholds (rules: harness/compare.py).")
    p.add_argument("base", metavar="BASE", help="run directory or summary.csv of the reference run")
    p.add_argument("new", metavar="NEW", help="run directory or summary.csv of the run under test")
    p.add_argument("--max-slowdown", type=str, default=str(DEFAULT_MAX_SLOWDOWN), metavar="F",
                   help="largest tolerated time ratio NEW/BASE: of paired per-iteration time floors when both "
                        "runs have trials.csv, else of time_norm_median or time_median_s "
                        f"(default {DEFAULT_MAX_SLOWDOWN})")
    p.add_argument("--max-success-drop", type=str, default=str(DEFAULT_MAX_SUCCESS_DROP), metavar="P",
                   help="largest tolerated success-rate drop in percentage points, beyond the 95%% interval "
                        f"(default {DEFAULT_MAX_SUCCESS_DROP})")
    p.add_argument("--confirm", type=confirm_count, default=DEFAULT_CONFIRM, metavar="N",
                   help="re-measure a group of NEW that is slower up to N times, with NEW's run.json arguments "
                        "and the code here, before calling it slower (a noisy moment is not a regression; "
                        f"default {DEFAULT_CONFIRM}; 0: judge as measured)")
    p.set_defaults(func=lambda a: run_compare(a.base, a.new, _float_arg(a.max_slowdown, "--max-slowdown"),
                                              _float_arg(a.max_success_drop, "--max-success-drop"),
                                              attempts=a.confirm))


def confirm_count(text: str) -> int:
    """argparse type of ``--confirm`` (compare and gate): an integer >= 0."""
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer (reruns of a slower group), got {text!r}")
    return v
