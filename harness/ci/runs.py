"""A run as compare and gate judge it: its summary values and its per-trial time floors.

``time_floor_norm`` of a group is the smallest over its trials of time_per_iter_s divided by
the run's calibration call floor (run.json ``calibration.call_floor_s``,
:mod:`harness.run.timing`): "one iteration costs k calibration calls". Two runs are compared
on it trial by trial (:func:`time_ratio`, the paired floor ratio of
:func:`harness.rundir.stats.paired_floor_ratio`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from robots.errors import RunError

from ..rundir.meta import RunMeta
from ..rundir.reader import RunDir
from ..rundir.schema import NUMERIC_SUMMARY_COLUMNS, SUMMARY
from ..rundir.stats import paired_floor_ratio

FLOOR_METRIC = "time_floor_norm"  # derived from trials.csv and run.json
METRICS = NUMERIC_SUMMARY_COLUMNS + (FLOOR_METRIC,)

Key = tuple[str, str, str]


@dataclass(frozen=True)
class Run:
    """A run's summary as compare and gate read it.

    Attributes:
        label: how messages name it ("BASE", "NEW", "baseline").
        path: the summary.csv it was read from.
        rows: (robot, solver, suite) -> {column: float or None (empty cell)}, time_floor_norm included.
        meta: its run.json (empty when there is none).
        has_floor: trials.csv and a calibration in run.json: time_floor_norm computed.
        per_iter: key -> {trial: time_per_iter_s / call_floor_s}.
        outcomes: key -> {trial: (seed, success, iterations or None)} from trials.csv (empty without it).
    """

    label: str
    path: Path
    rows: dict[Key, dict[str, float | None]]
    meta: RunMeta = field(default_factory=RunMeta)
    has_floor: bool = False
    per_iter: dict = field(default_factory=dict)
    outcomes: dict = field(default_factory=dict)

    @property
    def suites(self) -> set[str]:
        return {k[2] for k in self.rows}


def load_run(path: str | Path, label: str) -> Run:
    """Read a run directory (its summary.csv, and trials.csv and run.json when present) or a summary.csv.

    Raises:
        RunError: not a run directory, columns other than summary.csv's, a malformed value, a
            repeated group, or no rows.
    """
    d = RunDir.open(path, label, require=(SUMMARY,))
    rows = d.summary_values()
    counts: dict = {}
    outcomes: dict = {}
    per_trial = d.trial_times(counts, outcomes)
    if per_trial is not None:  # trials.csv must hold every trial the summary counts, or its times mislead
        for key, values in rows.items():
            n = values.get("n")
            if n is not None and counts.get(key, 0) != n:
                raise RunError(f"{label} {d.file('trials.csv')}: {counts.get(key, 0)} rows of {'/'.join(key)}, "
                               f"but summary.csv says n={n:g} (a cut or edited file)")
    unit = d.meta.call_floor_s
    has_floor = per_trial is not None and unit is not None
    per_iter = {k: {t: v / unit for t, v in x.items()} for k, x in per_trial.items()} if has_floor else {}
    for key, values in rows.items():
        x = per_iter.get(key)
        values[FLOOR_METRIC] = min(x.values()) if x else None
    return Run(label, d.summary_path, rows, d.meta, has_floor, per_iter, outcomes)


def same_trials(base: Run, new: Run) -> bool:
    """True when run.json says both runs drew their trials alike (seed and start), so index i is the same target."""
    ab, an = base.meta.args, new.meta.args
    if not (ab and an):
        return False
    return all(k in ab and k in an and ab[k] == an[k] for k in ("seed", "start"))


def time_ratio(base: Run, new: Run, key: Key) -> float | None:
    """NEW's time floor over BASE's for one group, paired by blocks of trials.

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


def pool(run: Run, rerun: Run, key: Key) -> Run:
    """``run`` with group ``key``'s per-trial times replaced by the faster of ``run``'s and ``rerun``'s.

    Noise only ever adds time, so the faster of two measurements of one trial is the better one,
    and the pooled floor is the floor of all of them: a window that slowed some blocks of trials
    in the run and others in a rerun leaves none slowed. A slower solver is slower in every
    measurement, so pooling cannot hide it. Both sides are put in units of the smaller of the
    two fastest calibration calls (each an estimate of one undisturbed call on this machine; a
    rerun of one group calibrates for a second, so its own floor alone is higher and would make
    it look faster than it is). Without floors on both sides, ``run`` is returned unchanged.
    """
    ua, ub = run.meta.call_floor_s, rerun.meta.call_floor_s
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
    return replace(run, rows=rows, meta=run.meta.with_call_floor(unit), per_iter=per_iter)
