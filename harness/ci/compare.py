"""``ikbench compare BASE NEW``: is NEW worse than BASE, beyond noise?

Both runs are read from their ``summary.csv`` (one row per robot x solver x suite). For
every group present in both, two questions are asked, each with a rule chosen so that
the noise of a shared machine does not count as a regression:

**Comparable runs only.** Two runs are judged only when they were made under the same rules:
the same n, seed, start, protocol (and its searches or budget), per-search iteration cap,
timeout, tolerances, sim mode, suites and plugins (run.json ``args`` and ``plugins``). Any
difference is refused in one line (exit 2): a change of protocol or budget is not a regression of
the code. Runs given as bare summary.csv files carry no rules; the table says they were not checked.

**Reliability.** When both runs have trials.csv and drew the same targets (the same seed and
start: trial i is the same target in both), the runs are **paired**: of the n trials of the
group, b succeeded in BASE alone and c in NEW alone. The drop is d = (b - c) / n and its 95%
interval is taken conditional on the b + c discordant trials, (b + c) / n (2 pi - 1) at the ends
of the Wilson interval of pi = b / (b + c); the exact McNemar p of b : c is shown beside it.
Unchanged deterministic code gives b = c = 0 and d = 0 exactly. Otherwise, with p_b, p_n the
success rates and [l_b, u_b], [l_n, u_n] their 95% Wilson intervals (the ``success_ci_*``
columns), the 95% interval of the drop d = p_b - p_n is Newcombe's hybrid score interval
(Newcombe 1998, method 10), built from the two Wilson intervals::

    L = d - sqrt((p_b - l_b)^2 + (u_n - p_n)^2)
    U = d + sqrt((u_b - p_b)^2 + (p_n - l_n)^2)

Either way the group is **less reliable** when L > max_success_drop / 100: the drop is larger
than the tolerated drop even at the optimistic end of its interval. A difference that the sample
sizes cannot tell from chance (20/20 against 16/20, for example) is quiet.

**Iterations.** A time per iteration cannot see a solver that does more iterations per solve.
So the iterations are judged too: with trials.csv on both sides, the ratio of NEW's total
iterations to BASE's over the trials both ran (the same targets when paired), else the ratio of
``iters_median``; the group is **slower** when it exceeds max_slowdown. Iterations are
deterministic for a seed on one CPU model; on another, a few trials may differ by an iteration
or two, far inside the threshold.

**Speed.** The time basis is, in order of preference:

1. ``time_floor_norm``, when both runs have trials.csv and a calibration in run.json. Per
   trial, ``time_per_iter_s`` (trials with at least one iteration) divided by one call of
   the calibration workload at the run's fastest (run.json ``calibration.call_floor_s``,
   harness.run.timing): "one iteration costs k FK+Jacobian+6x6-solve calls". The group's
   ``time_floor_norm`` is the smallest over its trials. The ratio r compared with the
   threshold pairs the runs by trial: trials are cut into blocks of ``FLOOR_BLOCK`` (20)
   consecutive indices, the same seed giving the same targets the same indices; in each
   block r_b = (smallest NEW value) / (smallest BASE value) over the trials present in
   both; r = median over the blocks of r_b. Runs drawn with another seed or start
   (run.json ``args``) are not paired: r = ratio of the two groups' smallest values.
2. ``time_norm_median`` (r = NEW / BASE), when every compared group with successes in both runs
   has it.
3. ``time_median_s`` (r = NEW / BASE).

The medians are those of the successes; a group without a success on a side is judged on
``time_fail_median_s`` instead, in units of each run's calibration call floor except on basis 3.

The group is **slower** when r > max_slowdown (a ratio, default 1.25). Why floors and not
medians: the noise of a shared machine only ever adds time (preemptions, a busy host
behind the virtual CPU, which inflates CPU-time clocks too), and it comes in windows of
about a second that slow a whole run of consecutive trials. The fastest iteration of a
block is the cost of an undisturbed iteration, and the calibration's fastest call that
of an undisturbed workload call, so their ratio stays put while any median swings with
the load. Why paired blocks and not one floor per group: a solver's iterations may cost
more on some targets than on others (lm's stuck searches iterate cheaper), and a single
floor then depends on whether those few targets met a quiet moment; pairing the same
targets and taking the median over blocks removes that. The default 1.25 sits near the geometric middle of 1.0 (unchanged) and 1.5 (a 50% slowdown);
the ratio's measured noise is in docs/ci.md.

What floors cannot see: a slowdown that hits only some targets, or a cost per solve
rather than per iteration; medians and p95 are shown for those, and more iterations show
in ``iters med`` (deterministic for a given seed: gate on it). A floor needs many
iterations per group to find quiet moments: with 20 trials of a few iterations each
(``--quick``) it is as noisy as a median, so gate timing on n = 200.

**Re-measuring** (``--confirm N``, default 3): a group slower on the time floor is run again
from NEW's run.json arguments before it is called slower (:mod:`harness.ci.remeasure`).

A group's verdict is ``ok``, or ``REGRESSION`` with the reasons; groups in only one of
the runs are listed and not judged. Exit status: 1 if any group regressed, else 0;
bad input raises :class:`robots.errors.RunError` (exit 2), and so does a group present in
both runs that cannot be judged (no success rate or interval, no time on any basis, a
trials.csv that lacks trials the summary counts): a check not made is never a pass.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace

from robots.errors import RunError

from ..reports.fmt import num, text_table, time_text
from ..rundir.stats import mcnemar_exact, newcombe_drop_interval, paired_drop_interval
from .remeasure import DEFAULT_CONFIRM, check_attempts, reruns
from .runs import FLOOR_METRIC, Run, load_run, same_trials, time_ratio
# Arguments of `ikbench run` that change what is measured: runs that differ in any of them are not comparable.
RULE_ARGS = ("n", "sim_n", "seed", "start", "protocol", "max_iters", "timeout", "tol_pos", "tol_rot", "sim",
             "allow_collisions")
PROTOCOL_ARGS = {"searches": ("searches",), "time": ("budget_ms",)}  # and those of its protocol

DEFAULT_MAX_SLOWDOWN = 1.25
DEFAULT_MAX_SUCCESS_DROP = 1.0  # [percentage points]


BASIS_NAMES = {FLOOR_METRIC: "time floor", "time_norm_median": "normalised median",
               "time_median_s": "median time"}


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
    iters_ratio: float | None = None  # NEW's iterations per solve over BASE's
    pairs: tuple[int, int, int, float] | None = None  # paired: (n, BASE alone, NEW alone, McNemar p)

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
        basis = BASIS_NAMES.get(self.basis, self.basis)
        if self.remeasured:
            return f"ok ({basis} x{self.first_ratio:.2f} re-measured: x{self.time_ratio:.2f})"
        if self.time_ratio is None:
            return f"ok (no {basis} to judge the time on)"
        return f"ok ({basis} x{self.time_ratio:.2f})"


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


def rule_differences(base: Run, new: Run) -> list[str]:
    """What differs between the rules the two runs were made under (run.json), one phrase each; empty when
    they agree or when either run does not record its rules (a rule one of them does not record is not
    compared)."""
    ab, an = base.meta.args, new.meta.args
    if not (ab and an):
        return []
    # a run from before collisions were checked succeeded without them: it was made under --allow-collisions
    ab, an = ({"allow_collisions": True, **a} for a in (ab, an))
    keys = RULE_ARGS + PROTOCOL_ARGS.get(ab.get("protocol"), ()) + tuple(
        k for k in PROTOCOL_ARGS.get(an.get("protocol"), ()) if k not in PROTOCOL_ARGS.get(ab.get("protocol"), ()))
    out = [f"{k} ({base.label} {ab[k]!r}, {new.label} {an[k]!r})" for k in keys
           if k in ab and k in an and ab[k] != an[k]]
    pb, pn = sorted(base.meta.data.get("plugins") or []), sorted(new.meta.data.get("plugins") or [])
    if "plugins" in base.meta.data and "plugins" in new.meta.data and pb != pn:
        out.append(f"plugins ({base.label} {', '.join(pb) or 'none'}, {new.label} {', '.join(pn) or 'none'})")
    return out


def check_comparable(base: Run, new: Run) -> None:
    """Raise RunError when the runs cover different suites or were made under different rules."""
    if base.suites != new.suites:
        raise RunError(f"runs of different suites: {base.label} has {', '.join(sorted(base.suites))}; "
                       f"{new.label} has {', '.join(sorted(new.suites))}")
    diffs = rule_differences(base, new)
    if diffs:
        more = f" (and {len(diffs) - 1} more)" if len(diffs) > 1 else ""
        raise RunError(f"runs made under different rules are not compared: {diffs[0]}{more}; re-run one with "
                       f"the other's arguments")
    if not set(base.rows) & set(new.rows):
        raise RunError(f"no robot x solver x suite in common between {base.label} and {new.label}")


def _paired_outcomes(base: Run, new: Run, key) -> list[tuple] | None:
    """The trials of ``key`` in both runs as (base (seed, success, iterations), new ...) pairs, when both have
    trials.csv and drew the same targets; None otherwise."""
    a, b = base.outcomes.get(key), new.outcomes.get(key)
    if not a or not b or not same_trials(base, new):
        return None
    common = sorted(set(a) & set(b))
    if not common or any(a[t][0] != b[t][0] for t in common):
        return None
    return [(a[t], b[t]) for t in common]


def _iters_ratio(base: Run, new: Run, key, b: dict, n: dict) -> float | None:
    """NEW's iterations per solve over BASE's: summed over the trials both have, else iters_median's ratio."""
    x, y = base.outcomes.get(key), new.outcomes.get(key)
    if x and y:
        common = [t for t in set(x) & set(y) if x[t][2] is not None and y[t][2] is not None]
        sb, sn = sum(x[t][2] for t in common), sum(y[t][2] for t in common)
        return sn / sb if sb > 0 else (None if sn == 0 else math.inf)
    return _ratio(n["iters_median"], b["iters_median"])


def confirm_slower(c: Comparison, attempts: int, log=None) -> Comparison:
    """Re-measure NEW's groups that are slower on the time floor, up to ``attempts`` times each
    (:func:`harness.ci.remeasure.reruns`).

    After each rerun the paired ratio of NEW pooled with its reruns against BASE is taken again.
    A group whose pooled ratio comes within ``c.max_slowdown`` loses its "time" reason (its
    verdict shows the first and the final ratio); one that stays above keeps it, with every
    ratio. Only the paired time-floor basis is re-measured, and only when NEW's run.json can be
    repeated; otherwise the reason says why it was not. ``log`` (stderr) gets a line per rerun.
    """
    slow = [g for g in c.groups if c.basis == FLOOR_METRIC and g.time_ratio is not None
            and g.time_ratio > c.max_slowdown]
    if not slow or attempts == 0:
        return c
    by_key = {g.key: g for g in c.groups}
    for g in slow:
        others = tuple(r for r in g.reasons if not r.startswith("time x"))
        ratios: list[float | None] = []
        try:
            for _rerun, pooled in reruns(c.new, g.key, attempts,
                                         f"compare: {'/'.join(g.key)} is slower (x{g.time_ratio:.2f})", log):
                ratios.append(time_ratio(c.base, pooled, g.key))
                if ratios[-1] is not None and ratios[-1] <= c.max_slowdown:
                    break
        except RunError as e:
            if ratios:
                raise
            by_key[g.key] = replace(g, reasons=(*others, f"time x{g.time_ratio:.2f} > {c.max_slowdown:g} "
                                                           f"(not re-measured: {e})"))
            continue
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
             for k in common if base.rows[k]["time_median_s"] is not None and new.rows[k]["time_median_s"] is not None):
        basis = "time_norm_median"  # every group with successes on both sides has it
    else:
        basis = "time_median_s"
    groups = []
    cannot: list[str] = []
    for key in sorted(set(base.rows) | set(new.rows)):
        b, n = base.rows.get(key), new.rows.get(key)
        if b is None or n is None:
            groups.append(GroupComparison(key, b, n, basis))
            continue
        reasons = []
        drop_pp = interval = None
        pb, pn = b["success_rate"], n["success_rate"]
        missing = [f"{label} {c}" for label, row in ((base.label, b), (new.label, n))
                   for c in ("success_rate", "success_ci_low", "success_ci_high") if row[c] is None]
        if missing:
            cannot.append(f"{'/'.join(key)}: no {', '.join(missing)} (empty or nan) to judge reliability by")
        pairs = _paired_outcomes(base, new, key)
        paired = None
        if pairs is not None:
            only_b = sum(1 for x, y in pairs if x[1] and not y[1])
            only_n = sum(1 for x, y in pairs if y[1] and not x[1])
            d, lo, hi = paired_drop_interval(only_b, only_n, len(pairs))
            drop_pp, interval = 100.0 * d, (100.0 * lo, 100.0 * hi)
            paired = (len(pairs), only_b, only_n, mcnemar_exact(only_b, only_n))
        elif pb is not None and pn is not None:
            drop_pp = 100.0 * (pb - pn)
            cis = (b["success_ci_low"], b["success_ci_high"], n["success_ci_low"], n["success_ci_high"])
            if None not in cis:
                lo, hi = newcombe_drop_interval(pb, cis[0], cis[1], pn, cis[2], cis[3])
                interval = (100.0 * lo, 100.0 * hi)
        if interval is not None and interval[0] > max_success_drop:
            how = (f"paired: {paired[1]} targets solved in {base.label} alone, {paired[2]} in {new.label} alone, "
                   f"McNemar p {paired[3]:.2g}; " if paired else "")
            reasons.append(f"success -{drop_pp:.1f} pp ({how}95% interval of the drop "
                           f"{interval[0]:.1f}..{interval[1]:.1f} > {max_success_drop:g})")
        ir = _iters_ratio(base, new, key, b, n)
        if ir is not None and ir > max_slowdown:
            reasons.append(f"iterations per solve x{ir:.2f} > {max_slowdown:g}")
        if basis == FLOOR_METRIC:
            r = time_ratio(base, new, key)
        else:
            r = _ratio(n[basis], b[basis])
        if r is None:  # no time floor for this group (no trial with iterations): its medians
            r = _ratio(n["time_norm_median"], b["time_norm_median"]) or _ratio(n["time_median_s"], b["time_median_s"])
        if r is None:  # no success on one side: what the failures cost, in calibration calls where both have them
            fb, fn = base.meta.call_floor_s, new.meta.call_floor_s
            r = (_ratio(n["time_fail_median_s"] / fn, b["time_fail_median_s"] / fb)
                 if basis != "time_median_s" and fb and fn and None not in (n["time_fail_median_s"],
                                                                            b["time_fail_median_s"])
                 else _ratio(n["time_fail_median_s"], b["time_fail_median_s"]))
        if r is None:
            cannot.append(f"{'/'.join(key)}: no time in both runs to judge speed by")
        if r is not None and r > max_slowdown:
            reasons.append(f"time x{r:.2f} > {max_slowdown:g}")
        groups.append(GroupComparison(key, b, n, basis, drop_pp, interval, r,
                                      _ratio(n["time_p95_s"], b["time_p95_s"]), tuple(reasons), iters_ratio=ir,
                                      pairs=paired))
    if cannot:  # a check that cannot be made is not a pass
        raise RunError(f"cannot compare {base.label} and {new.label}: {cannot[0]}"
                       + (f" (and {len(cannot) - 1} more)" if len(cannot) > 1 else ""))
    return Comparison(base, new, basis, max_slowdown, max_success_drop, tuple(groups))


def _get(d: dict | None, col: str) -> float | None:
    return None if d is None else d[col]


def format_table(c: Comparison) -> str:
    """The comparison as a fixed-width text table, one line per group, then the rules and a verdict line.

    Each cell shows BASE -> NEW; "d" columns the change (percentage points, iterations) and
    "x" columns the ratio NEW / BASE.
    """
    head = ("robot", "solver", "suite", "success %", "d pp", "only B/N", "iters med", "d", "iters x", "time med",
            "x", "time p95", "x", "norm med", "x", "floor", "x", "verdict")
    lines = []
    for g in c.groups:
        b, n = g.base, g.new
        sb, sn = _get(b, "success_rate"), _get(n, "success_rate")
        ib, inew = _get(b, "iters_median"), _get(n, "iters_median")
        lines.append((
            *g.key,
            f"{num(None if sb is None else 100 * sb, '.1f')} -> {num(None if sn is None else 100 * sn, '.1f')}",
            num(None if g.success_drop_pp is None else 0.0 - g.success_drop_pp, "+.1f"),
            "-" if g.pairs is None else f"{g.pairs[1]}/{g.pairs[2]}",
            f"{num(ib, 'g')} -> {num(inew, 'g')}",
            num(None if ib is None or inew is None else inew - ib, "+g"),
            num(g.iters_ratio, ".2f"),
            f"{time_text(_get(b, 'time_median_s'))} -> {time_text(_get(n, 'time_median_s'))}",
            num(_ratio(_get(n, "time_median_s"), _get(b, "time_median_s")), ".2f"),
            f"{time_text(_get(b, 'time_p95_s'))} -> {time_text(_get(n, 'time_p95_s'))}",
            num(g.p95_ratio, ".2f"),
            f"{num(_get(b, 'time_norm_median'), '.4g')} -> {num(_get(n, 'time_norm_median'), '.4g')}",
            num(_ratio(_get(n, "time_norm_median"), _get(b, "time_norm_median")), ".2f"),
            f"{num(_get(b, FLOOR_METRIC), '.4g')} -> {num(_get(n, FLOOR_METRIC), '.4g')}",
            num(g.time_ratio if g.basis == FLOOR_METRIC else
                 _ratio(_get(n, FLOOR_METRIC), _get(b, FLOOR_METRIC)), ".2f"),
            g.verdict))
    out = [text_table(head, lines)]
    judged = sum(1 for g in c.groups if g.base is not None and g.new is not None)
    bad = len(c.regressions)
    out.append("")
    out.append(f"{c.base.label} {c.base.path} -> {c.new.label} {c.new.path}")
    basis = ("time_floor_norm ratio (paired by blocks of trials)" if c.basis == FLOOR_METRIC
             else f"{c.basis} ratio")
    paired = any(g.pairs is not None for g in c.groups)
    out.append(f"rules: slower when the {basis} or the iterations per solve > {c.max_slowdown:g}; less reliable "
               f"when the 95% interval of the success drop lies above {c.max_success_drop:g} pp"
               + ("; paired on the same targets (only B/N: targets solved in BASE alone / NEW alone)" if paired
                  else ""))
    if not (c.base.meta.args and c.new.meta.args):
        out.append("note: a run without run.json: the rules it was made under were not checked")
    out.append(f"{bad} of {judged} groups regressed" if bad else f"no regression in {judged} groups")
    return "\n".join(out)


def run_compare(base_path: str, new_path: str, max_slowdown: float = DEFAULT_MAX_SLOWDOWN,
                max_success_drop: float = DEFAULT_MAX_SUCCESS_DROP, out=None, attempts: int = DEFAULT_CONFIRM) -> int:
    """Load, compare, re-measure NEW's slower groups up to ``attempts`` times (:func:`confirm_slower`),
    print the table to ``out`` (stdout); return the exit status (0 or 1)."""
    check_thresholds(max_slowdown, max_success_drop)
    check_attempts(attempts)
    c = compare(load_run(base_path, "BASE"), load_run(new_path, "NEW"), max_slowdown, max_success_drop)
    c = confirm_slower(c, attempts)
    print(format_table(c), file=out or sys.stdout)
    return 1 if c.regressions else 0
