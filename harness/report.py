"""The run's files: their columns, how values are written, the summary, and ``ikbench report``.

Files of a run directory (all written atomically: a temporary file, then ``os.replace``):
    trials.csv: one row per trial (``TRIAL_COLUMNS``), sorted by robot, solver, suite, trial.
    summary.csv: one row per robot x solver x suite (``SUMMARY_COLUMNS``), computed from trials.csv.
    histories.csv: per-iteration errors of a sample of trials (``HISTORY_COLUMNS``).
    frames.csv: per-frame errors of the trajectory trials (``FRAME_COLUMNS``).
    run.json: versions, machine, arguments, seed, times, skipped combinations, calibration.

Values: floats are written by ``repr`` (the shortest string that reads back to the same
float), booleans as 1/0, an unknown value (no q from a solver that raised) as an empty cell.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from robots.errors import RunError

TRIAL_COLUMNS = ("robot", "solver", "suite", "trial", "seed", "success", "status", "iterations", "pos_err",
                 "rot_err", "time_s", "time_per_iter_s", "time_norm", "max_dq_norm", "min_manipulability",
                 "limit_violation", "error")
SUMMARY_COLUMNS = ("robot", "solver", "suite", "n", "success_rate", "success_ci_low", "success_ci_high",
                   "iters_median", "time_median_s", "time_p95_s", "time_norm_median", "pos_err_median",
                   "rot_err_median", "max_dq_norm_p95", "limit_violations")
HISTORY_COLUMNS = ("robot", "solver", "suite", "trial", "iter", "pos_err", "rot_err", "dq_norm")
FRAME_COLUMNS = ("robot", "solver", "suite", "trial", "frame", "pos_err", "rot_err", "dq_norm", "manipulability")
TIME_COLUMNS = ("time_s", "time_per_iter_s", "time_norm")  # trials.csv columns that vary between reruns
SUMMARY_TIME_COLUMNS = ("time_median_s", "time_p95_s", "time_norm_median")
LIMIT_TOL = 1e-9  # [rad] a joint further than this outside its limits counts as a violation
WILSON_Z = 1.959963984540054  # two-sided 95 %
RUN_FILES = ("run.json", "trials.csv", "summary.csv")


def fmt(v) -> str:
    """A value as written to the CSVs (see the module docstring)."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def csv_line(values) -> str:
    """One CSV line (with its newline) of ``values``."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([fmt(v) for v in values])
    return buf.getvalue()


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


def _floats(rows, col) -> np.ndarray:
    return np.array([float(r[col]) for r in rows if r[col] != ""], dtype=float)


def _median(a):
    return float(np.median(a)) if a.size else None


def _p95(a):
    return float(np.percentile(a, 95)) if a.size else None


def summarize(rows: list[dict]) -> dict:
    """The summary row of one robot x solver x suite from its trials.csv rows (dicts of strings).

    success_rate = successes / n, where error and timeout trials count as failures; the
    medians and p95 are over the trials that have the value; limit_violations counts trials
    with limit_violation > LIMIT_TOL.
    """
    if not rows:
        raise ValueError("summarize needs at least one trial")
    n = len(rows)
    k = sum(1 for r in rows if r["success"] == "1")
    lo, hi = wilson(k, n)
    lv = _floats(rows, "limit_violation")
    first = rows[0]
    return {
        "robot": first["robot"], "solver": first["solver"], "suite": first["suite"], "n": n,
        "success_rate": k / n, "success_ci_low": lo, "success_ci_high": hi,
        "iters_median": _median(_floats(rows, "iterations")),
        "time_median_s": _median(_floats(rows, "time_s")),
        "time_p95_s": _p95(_floats(rows, "time_s")),
        "time_norm_median": _median(_floats(rows, "time_norm")),
        "pos_err_median": _median(_floats(rows, "pos_err")),
        "rot_err_median": _median(_floats(rows, "rot_err")),
        "max_dq_norm_p95": _p95(_floats(rows, "max_dq_norm")),
        "limit_violations": int(np.sum(lv > LIMIT_TOL)),
    }


class AtomicWriter:
    """A text file written to a temporary file beside its path and moved into place on commit.

    Use as a context manager: the file appears (``os.replace``) only when the block ends
    without an exception; otherwise the temporary file is removed.
    """

    def __init__(self, path):
        self.path = Path(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        self.tmp = Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; a result file is as readable as any other
        self.file = os.fdopen(fd, "w", newline="")

    def __enter__(self):
        return self.file

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                self.file.flush()
                os.fsync(self.file.fileno())
            self.file.close()
            if exc_type is None:
                os.replace(self.tmp, self.path)
        finally:
            if self.tmp.exists():
                self.tmp.unlink()
        return False


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    with AtomicWriter(path) as f:
        json.dump(obj, f, indent=2, sort_keys=False, default=str)
        f.write("\n")


def read_csv(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def summaries_from_trials(trials_csv) -> list[dict]:
    """Recompute summary.csv's rows (as dicts of values) from a trials.csv."""
    groups: dict[tuple, list] = {}
    for r in read_csv(trials_csv):
        groups.setdefault((r["robot"], r["solver"], r["suite"]), []).append(r)
    return [summarize(groups[k]) for k in sorted(groups)]


def check_run_dir(d) -> Path:
    """The run directory as a Path, or RunError saying why it is not a run."""
    p = Path(d)
    if not p.exists():
        raise RunError(f"not a run directory: {d} does not exist")
    if not p.is_dir():
        raise RunError(f"not a run directory: {d} is not a directory")
    missing = [f for f in RUN_FILES if not (p / f).is_file()]
    if missing:
        if (p / "run.json").is_file():
            try:
                meta = json.loads((p / "run.json").read_text())
            except (OSError, ValueError):
                meta = {}
            if isinstance(meta, dict) and meta.get("status") in ("running", "interrupted"):
                raise RunError(f"run {d} is not finished ({meta['status']}); continue it with "
                               f"ikbench run --resume {d}")
        raise RunError(f"not a run directory: {d} has no {', '.join(missing)}")
    try:
        with open(p / "summary.csv", newline="") as f:
            header = next(csv.reader(f), [])
    except (OSError, UnicodeDecodeError) as e:
        raise RunError(f"not a run directory: cannot read {p / 'summary.csv'}: {e}") from None
    if tuple(header) != SUMMARY_COLUMNS:
        raise RunError(f"not a run directory: {p / 'summary.csv'} does not have the summary columns")
    return p


def _cell(v, kind):
    if v in ("", None):
        return "-"
    x = float(v)
    if kind == "pct":
        return f"{100 * x:.1f}"
    if kind == "int":
        return f"{x:.0f}"
    if kind == "time":
        return f"{x * 1e3:.3g}"
    return f"{x:.2g}"


REPORT_COLUMNS = (  # (header, summary column, kind)
    ("robot", "robot", "str"), ("solver", "solver", "str"), ("suite", "suite", "str"), ("n", "n", "int"),
    ("success %", "success_rate", "pct"), ("95% CI", None, "ci"), ("iters", "iters_median", "int"),
    ("time ms", "time_median_s", "time"), ("p95 ms", "time_p95_s", "time"), ("norm", "time_norm_median", "g"),
    ("pos err m", "pos_err_median", "g"), ("rot err rad", "rot_err_median", "g"),
    ("max|dq| p95", "max_dq_norm_p95", "g"), ("limit viol.", "limit_violations", "int"),
)


def format_summary(rows: list[dict]) -> str:
    """The summary table as text, sorted by robot, then success rate (highest first), solver, suite."""
    rows = sorted(rows, key=lambda r: (r["robot"], -float(r["success_rate"]), r["solver"], r["suite"]))
    table = [[h for h, _, _ in REPORT_COLUMNS]]
    for r in rows:
        line = []
        for _, col, kind in REPORT_COLUMNS:
            if kind == "ci":
                line.append(f"{100 * float(r['success_ci_low']):.0f}-{100 * float(r['success_ci_high']):.0f}")
            elif kind == "str":
                line.append(str(r[col]))
            else:
                line.append(_cell(r[col], kind))
        table.append(line)
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    out = []
    for j, row in enumerate(table):
        cells = [c.ljust(w) if REPORT_COLUMNS[i][2] == "str" else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))]
        out.append("  ".join(cells).rstrip())
        if j == 0:
            out.append("  ".join("-" * w for w in widths))
    return "\n".join(out)


def report(run_dir) -> str:
    """The text ``ikbench report DIR`` prints: a header line and the summary table."""
    d = check_run_dir(run_dir)
    rows = read_csv(d / "summary.csv")
    try:
        meta = json.loads((d / "run.json").read_text())
    except ValueError as e:
        raise RunError(f"not a run directory: {d / 'run.json'} is not valid JSON: {e}") from None
    args = meta.get("args", {}) if isinstance(meta, dict) else {}
    head = (f"run {d}: seed {args.get('seed', '?')}, n {args.get('n', '?')}, start {args.get('start', '?')}, "
            f"tol_pos {args.get('tol_pos', '?')} m, tol_rot {args.get('tol_rot', '?')} rad")
    notes = []
    for s in meta.get("skipped", []) if isinstance(meta, dict) else []:
        notes.append(f"skipped {s.get('solver')} on {s.get('robot')}: {s.get('reason')}")
    text = head + "\n" + format_summary(rows)
    if notes:
        text += "\n" + "\n".join(notes)
    return text
