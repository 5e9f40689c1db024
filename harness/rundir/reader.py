"""The one reader of a run directory: ``RunDir.open(path)`` -> summary, trials, histories, frames, meta.

``ikbench report``, ``compare``, ``gate``, ``plot`` and the HTML page all read through it,
so a directory that is not a run gets the same one-line verdict from every command:
``not a run directory: PATH <why>``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

from robots.errors import RunError

from .cells import summary_row_problem
from .meta import RunMeta
from .schema import (FRAME_COLUMNS, FRAMES, HISTORIES, HISTORY_COLUMNS, NUMERIC_SUMMARY_COLUMNS, RUN_FILES,
                     RUN_JSON, SUMMARY, SUMMARY_COLUMNS, TRIAL_COLUMNS, TRIALS)

Key = tuple[str, str, str]
SUMMARY_ALWAYS = ("n", "success_rate", "success_ci_low", "success_ci_high")  # never empty in a run's summary.csv


def not_a_run(path, why: str, label: str | None = None) -> RunError:
    """The one error for a path that is not a (finished) run directory."""
    return RunError(f"{label + ': ' if label else ''}not a run directory: {path} {why}")


@dataclass
class RunDir:
    """A finished run directory.

    Attributes:
        path: the directory.
        label: how messages name it ("BASE", "NEW", "baseline", or None).
        meta: its run.json (empty when the directory has none and it was not required).
    """

    path: Path
    label: str | None = None
    meta: RunMeta = field(default_factory=RunMeta)
    summary_path: Path | None = None

    @classmethod
    def open(cls, path, label: str | None = None, require=RUN_FILES) -> "RunDir":
        """Open ``path`` as a run directory holding every file of ``require``.

        ``path`` may also be a summary.csv file when ``require`` is just summary.csv (compare and
        gate accept one). The summary's header is checked here; the rows when read.

        Raises:
            RunError: the one "not a run directory" message, or "not finished" for a run whose
                run.json says it is still running or was interrupted.
        """
        p = Path(path)
        if not p.exists():
            raise not_a_run(path, "does not exist", label)
        summary = p / SUMMARY
        if p.is_file() and p.name.endswith(".csv") and tuple(require) == (SUMMARY,):
            summary, p = p, p.parent
        elif not p.is_dir():
            raise not_a_run(path, "is not a directory", label)
        missing = [f for f in require if not (p / f).is_file()]
        meta = RunMeta()
        if (p / RUN_JSON).is_file():
            try:
                meta = RunMeta.read(p / RUN_JSON)
            except RunError as e:
                raise not_a_run(path, f"({e})", label) from None
        if missing:
            if meta.status in ("running", "interrupted", "failed"):
                why = f"failed: {meta.reason}" if meta.status == "failed" and meta.reason else meta.status
                raise RunError(f"run {path} is not finished ({why}); continue it with "
                               f"ikbench run --resume {path}")
            raise not_a_run(path, f"has no {', '.join(missing)}", label)
        run = cls(p, label, meta, summary)
        run._check_header(run.summary_path, SUMMARY_COLUMNS)
        return run

    def _where(self, f: Path) -> str:
        return f"{self.label + ' ' if self.label else ''}{f}"

    def _check_header(self, f: Path, columns: tuple[str, ...]) -> None:
        try:
            with open(f, newline="") as fh:
                header = next(csv.reader(fh), None)
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise RunError(f"{self._where(f)}: cannot read: {e}") from None
        if header is None:
            raise RunError(f"{self._where(f)}: empty file (no header)")
        if tuple(header) != columns:
            missing = [c for c in columns if c not in header]
            unexpected = [c for c in header if c not in columns]
            parts = (["missing " + ", ".join(missing)] if missing else []) + \
                    (["unexpected " + ", ".join(unexpected)] if unexpected else [])
            raise RunError(f"{self._where(f)}: columns do not match {f.name}: "
                           f"{'; '.join(parts) or 'same names in another order'}")

    def file(self, name: str) -> Path:
        return self.path / name

    def has(self, name: str) -> bool:
        return (self.path / name).is_file()

    # --- summary.csv -------------------------------------------------------------------------

    def summary_dicts(self) -> list[dict]:
        """summary.csv's rows as dicts of strings, as written."""
        with open(self.summary_path, newline="") as f:
            return [r for r in csv.DictReader(f)]

    def summary_families(self) -> dict[Key, str]:
        """summary.csv's solver family of each group, as written."""
        return {(r["robot"], r["solver"], r["suite"]): r.get("family", "") for r in self.summary_dicts()}

    def summary_values(self) -> dict[Key, dict[str, float | None]]:
        """summary.csv parsed: (robot, solver, suite) -> {column: float, or None for an empty cell}.

        Raises:
            RunError: a short row, a value that is not a number, a repeated group, or no rows.
        """
        f = self.summary_path
        with open(f, newline="") as fh:
            body = list(csv.reader(fh))[1:]
        rows: dict[Key, dict[str, float | None]] = {}
        for lineno, cells in enumerate(body, start=2):
            if not cells:
                continue
            if len(cells) != len(SUMMARY_COLUMNS):
                raise RunError(f"{self._where(f)} line {lineno}: {len(cells)} cells, expected {len(SUMMARY_COLUMNS)}")
            rec = dict(zip(SUMMARY_COLUMNS, cells))
            key = (rec["robot"], rec["solver"], rec["suite"])
            if key in rows:
                raise RunError(f"{self._where(f)} line {lineno}: {'/'.join(key)} appears twice")
            values: dict[str, float | None] = {}
            for c in NUMERIC_SUMMARY_COLUMNS:
                s = rec[c].strip()
                if s == "" or s.lower() == "nan":
                    values[c] = None
                    continue
                try:
                    values[c] = float(s)
                except ValueError:
                    raise RunError(f"{self._where(f)} line {lineno}: {c}={s!r} is not a number") from None
            rows[key] = values
        if not rows:
            raise RunError(f"{self._where(f)}: no rows")
        return rows

    def check_summary(self) -> None:
        """RunError in one line unless summary.csv parses, every row has its count and success interval (a run
        always writes them; an empty one is a cut or edited file), and every row is one a run writes
        (:func:`harness.rundir.cells.summary_row_problem`: a count of at least 1, rates in [0, 1] inside their
        interval, and so on)."""
        for key, values in self.summary_values().items():
            empty = [c for c in SUMMARY_ALWAYS if values[c] is None]
            if empty:
                raise RunError(f"{self._where(self.summary_path)}: {'/'.join(key)} has no {', '.join(empty)} "
                               f"(an empty or nan cell; a run always writes it)")
        f = self.summary_path
        with open(f, newline="") as fh:
            for lineno, cells in enumerate(list(csv.reader(fh))[1:], start=2):
                why = summary_row_problem(cells) if cells else ""
                if why:
                    raise RunError(f"{self._where(f)} line {lineno}: {why}")

    # --- trials.csv --------------------------------------------------------------------------

    def trial_times(self, counts: dict | None = None, outcomes: dict | None = None) -> dict[Key, dict[int, float]] | None:
        """Per group, trial -> time_per_iter_s [s] of its trials with at least one iteration; None
        without trials.csv. ``counts``, when given, gets the number of rows of each group; ``outcomes``,
        per group, trial -> (seed, success, iterations or None) of every trial.

        Raises:
            RunError: a trials.csv without the columns this needs, or a cell that is not a number
                (a time that is not finite included: the runner never writes one).
        """
        f = self.file(TRIALS)
        if not f.is_file():
            return None
        need = ("robot", "solver", "suite", "trial", "iterations", "time_per_iter_s")
        out: dict[Key, dict[int, float]] = {}
        try:
            with open(f, newline="") as fh:
                reader = csv.DictReader(fh)
                missing = [c for c in need if c not in (reader.fieldnames or ())]
                if missing:
                    raise RunError(f"{self._where(f)}: columns do not match trials.csv: missing {', '.join(missing)}")
                for lineno, r in enumerate(reader, start=2):
                    if None in r or any(v is None for v in r.values()):
                        have = sum(v is not None for k, v in r.items() if k is not None) + len(r.get(None) or ())
                        raise RunError(f"{self._where(f)} line {lineno}: {have} cells where "
                                       f"{len(reader.fieldnames)} are expected (a cut or edited file)")
                    if counts is not None:
                        k = (r["robot"], r["solver"], r["suite"])
                        counts[k] = counts.get(k, 0) + 1
                    it, tpi = r["iterations"].strip(), r["time_per_iter_s"].strip()
                    if outcomes is not None:
                        try:
                            rec = (r["seed"], r["success"] == "1", float(it) if it else None)
                            outcomes.setdefault((r["robot"], r["solver"], r["suite"]), {})[int(r["trial"])] = rec
                        except ValueError:
                            raise RunError(f"{self._where(f)} line {lineno}: trial={r['trial']!r}, "
                                           f"iterations={it!r} must be numbers") from None
                    if not it or not tpi:
                        continue
                    try:
                        trial, it_n, tpi_s = int(r["trial"]), float(it), float(tpi)
                    except ValueError:
                        raise RunError(f"{self._where(f)} line {lineno}: trial={r['trial']!r}, iterations={it!r}, "
                                       f"time_per_iter_s={tpi!r} must be numbers") from None
                    if not math.isfinite(tpi_s):
                        raise RunError(f"{self._where(f)} line {lineno}: time_per_iter_s={tpi!r} is not a "
                                       f"finite number") from None
                    if it_n >= 1 and tpi_s > 0:
                        out.setdefault((r["robot"], r["solver"], r["suite"]), {})[trial] = tpi_s
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise RunError(f"{self._where(f)}: cannot read: {e}") from None
        return out

    # --- as tables (pandas) --------------------------------------------------------------------

    def table(self, name: str, columns: tuple[str, ...] | None = None):
        """A CSV of the run as a pandas DataFrame (None when the file is absent), checked for ``columns``.

        Raises:
            RunError: the file is empty, unreadable, or lacks one of ``columns``.
        """
        import pandas as pd

        f = self.file(name)
        if not f.is_file():
            return None
        try:
            df = pd.read_csv(f)
        except pd.errors.EmptyDataError:
            raise not_a_run(self.path, f"({name} is empty)", self.label) from None
        except (pd.errors.ParserError, UnicodeDecodeError) as e:
            raise RunError(f"cannot read {f}: {' '.join(str(e).split())}") from None
        missing = [c for c in (columns or ()) if c not in df.columns]
        if missing:
            raise not_a_run(self.path, f"({name} lacks column(s) {', '.join(missing)})", self.label)
        return df

    def trials(self):
        return self.table(TRIALS, TRIAL_COLUMNS)

    def summary(self):
        return self.table(SUMMARY, SUMMARY_COLUMNS)

    def histories(self):
        return self.table(HISTORIES, HISTORY_COLUMNS)

    def frames(self):
        return self.table(FRAMES, FRAME_COLUMNS)
