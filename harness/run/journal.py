"""The journal: rows streamed to disk as trials finish, so memory stays bounded and a run can be resumed."""

from __future__ import annotations

import csv
import heapq
import io
import math
import tempfile
import time
from pathlib import Path

from ..rundir import cells
from ..rundir.cells import FRAME_CELLS, HISTORY_CELLS, CellError, parse_row
from ..rundir.io import AtomicWriter, csv_line, open_append
from ..rundir.schema import FRAME_COLUMNS, HISTORY_COLUMNS, TRIAL_COLUMNS
from ..task import suites

JOURNAL = ".journal"
FLUSH_EVERY = 0.5  # [s] journal flush period
SORT_ROWS = 20_000  # trial rows sorted in memory at the end; a combination with more is merged from files
MERGE_FAN_IN = 16  # sorted runs merged at once
NTRIAL = len(TRIAL_COLUMNS)
JOURNAL_TRIAL_CELLS = NTRIAL + 2  # a journal trial line: the trials.csv row, then its history and frame row counts


class Done:
    """The trial indices of a combination already in the journal: one bit per trial."""

    def __init__(self, n: int = 0):
        self.n = n
        self.bits = bytearray((n + 7) // 8)
        self.count = 0

    def add(self, i: int) -> bool:
        """Mark trial ``i``; False when it was marked already."""
        if i in self:
            return False
        self.bits[i >> 3] |= 1 << (i & 7)
        self.count += 1
        return True

    def __contains__(self, i) -> bool:
        return 0 <= i < self.n and bool(self.bits[i >> 3] & (1 << (i & 7)))

    def __len__(self) -> int:
        return self.count

    def __iter__(self):
        return (i for i in range(self.n) if i in self)

    def __eq__(self, other) -> bool:
        return set(self) == set(other)


def _decoded_rows(path: Path):
    """The CSV rows of a journal file, each with a flag: False for a row that is not valid UTF-8."""
    text = path.read_bytes().decode("utf-8", errors="surrogateescape")
    reader = csv.reader(io.StringIO(text, newline=""))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error:  # the rest of the file cannot be parsed: its trials run again
            yield None, False
            return
        try:
            "".join(row).encode("utf-8")
            yield row, True
        except UnicodeEncodeError:
            yield row, False


def _int(s: str, lo: int, hi: int) -> int | None:
    try:
        v = int(s)
    except ValueError:
        return None
    return v if lo <= v < hi else None


def _step_rows(rows_ok, key: tuple[str, str, str], kind: str, limit: int) -> tuple[dict, list[str]]:
    """Valid history or frame rows: trial -> {step: row}; and the reasons of the dropped ones."""
    columns, cells = (HISTORY_COLUMNS, HISTORY_CELLS) if kind == "hist" else (FRAME_COLUMNS, FRAME_CELLS)
    out: dict[int, dict[int, list[str]]] = {}
    why: list[str] = []
    for row, ok in rows_ok:
        if not ok or row is None or len(row) != len(columns) or tuple(row[:3]) != key:
            why.append("malformed line")
            continue
        t, k = _int(row[3], 0, limit), _int(row[4], 0, 1 << 62)
        if t is None or k is None:
            why.append(f"trial {row[3]!r} or step {row[4]!r} out of range")
            continue
        try:
            parse_row(cells, columns, row)
        except CellError as e:
            why.append(f"trial {t}: {e}")
            continue
        out.setdefault(t, {}).setdefault(k, row)
    return out, why


def trial_row_problem(row: list[str], key: tuple[str, str, str], seed: int, n: int, tol_pos: float,
                      tol_rot: float = math.inf, allow_collisions: bool = False) -> str:
    """Why a journal trial row (without the counts) is not the trial it claims to be; "" when it is: it names
    its combination, its index is in range, its seed is the trial's, and the row as a whole is one the
    harness writes (:func:`harness.rundir.cells.trial_row_problem`: every cell by its column's declaration,
    and what the cells say together)."""
    if len(row) != NTRIAL:
        return f"{len(row)} cells, expected {NTRIAL}"
    v = dict(zip(TRIAL_COLUMNS, row))
    if (v["robot"], v["solver"], v["suite"]) != key:
        return f"names {v['robot']}/{v['solver']}/{v['suite']}"
    idx = _int(v["trial"], 0, n)
    if idx is None:
        return f"trial={v['trial']!r} is not an index 0..{n - 1}"
    want = suites.trial_seed(seed, key[0], key[2], idx)
    if v["seed"] != str(want):
        return f"trial {idx}: seed={v['seed']!r} is not the trial's seed {want}"
    why = cells.trial_row_problem(row, cells.RowContext(key[2], tol_pos, tol_rot, allow_collisions))
    return f"trial {idx}: {why}" if why else ""


class Journal:
    """Per-combination append-only CSV files (no header) under DIR/.journal, flushed in order.

    Lines are buffered in memory and written on :meth:`flush`, histories and frames before
    trials, so a trial row on disk always has its histories and frames on disk too. A trial
    line is the trials.csv row followed by the number of its history and frame rows, so a
    resume accepts it only with all of them (:meth:`check`). A line is complete when it ends
    with a newline; :meth:`recover` cuts a torn last line.
    """

    KINDS = ("hist", "frames", "trials")

    def __init__(self, out: Path):
        self.dir = out / JOURNAL
        self.dir.mkdir(parents=True, exist_ok=True)
        self.buf: dict[tuple[int, str], list[str]] = {}
        self.last = time.monotonic()

    def path(self, combo_index: int, kind: str) -> Path:
        return self.dir / f"c{combo_index:05d}.{kind}.csv"

    def add(self, combo_index: int, kind: str, rows) -> None:
        if rows:
            self.buf.setdefault((combo_index, kind), []).extend(csv_line(r) for r in rows)

    def add_trial(self, combo_index: int, row, histories=(), frames=()) -> None:
        """A trial's row with its history and frame rows."""
        self.add(combo_index, "hist", histories)
        self.add(combo_index, "frames", frames)
        self.add(combo_index, "trials", [list(row) + [len(histories), len(frames)]])

    def flush(self, force: bool = False) -> None:
        if not force and time.monotonic() - self.last < FLUSH_EVERY:
            return
        for kind in self.KINDS:
            for (ci, k), lines in list(self.buf.items()):
                if k != kind or not lines:
                    continue
                with open_append(self.path(ci, k)) as f:
                    f.write("".join(lines))
                lines.clear()
        self.buf.clear()
        self.last = time.monotonic()

    def recover(self) -> None:
        """Cut every journal file back to its last complete line."""
        for p in self.dir.glob("c*.csv"):
            data = p.read_bytes()
            end = data.rfind(b"\n") + 1
            if end != len(data):
                with open(p, "r+b") as f:
                    f.truncate(end)

    def check(self, combos, cfg) -> list[str]:
        """Keep only the trials that are whole and what they claim to be; the notes of what was dropped.

        A trial line is accepted when it is valid UTF-8, its cells parse, it names its combination,
        its index is in range, its seed is ``suites.trial_seed(seed, robot, suite, index)``, and every
        history and frame row it counts is in the journal. Everything else (and the history and
        frame rows of trials not accepted) is removed, so those trials run again. Each file is
        rewritten atomically.
        """
        notes = []
        for c in combos:
            paths = {k: self.path(c.index, k) for k in self.KINDS}
            if not any(p.exists() for p in paths.values()):
                continue
            drops: list[str] = []
            steps = {}
            n = cfg.n_for(c.suite)
            for kind, limit in (("hist", min(n, cfg.history_trials)), ("frames", n)):
                rows = _decoded_rows(paths[kind]) if paths[kind].exists() else iter(())
                steps[kind], why = _step_rows(rows, c.key, kind, limit)
                drops += why
            done = Done(n)
            kept = {"hist": [], "frames": []}
            tmp = AtomicWriter(paths["trials"])
            with tmp as f:
                for row, ok in (_decoded_rows(paths["trials"]) if paths["trials"].exists() else ()):
                    why = self._trial_problem(row, ok, c, cfg, steps)
                    if why:
                        drops.append(why)
                        continue
                    idx = int(row[3])
                    if not done.add(idx):
                        continue  # the same trial twice (a unit given out again): the first counts
                    for kind in ("hist", "frames"):
                        kept[kind].extend(steps[kind].get(idx, {}).values())
                    f.write(csv_line(row))
            for kind in ("hist", "frames"):
                if paths[kind].exists():
                    with AtomicWriter(paths[kind]) as f:
                        f.writelines(csv_line(r) for r in kept[kind])
            if drops:
                notes.append(f"note: dropped {len(drops)} journal line(s) of {c.robot} {c.solver} {c.suite} "
                             f"({drops[0]}); their trials run again")
        return notes

    @staticmethod
    def _trial_problem(row, ok, c, cfg, steps) -> str:
        if row is None or not ok:
            return "a line that is not valid UTF-8 CSV"
        if len(row) != JOURNAL_TRIAL_CELLS:
            return f"a line of {len(row)} cells, expected {JOURNAL_TRIAL_CELLS}"
        why = trial_row_problem(row[:NTRIAL], c.key, cfg.seed, cfg.n_for(c.suite), cfg.tol_pos, cfg.tol_rot,
                                cfg.allow_collisions)
        if why:
            return why
        idx = int(row[3])
        for kind, cell in (("hist", row[NTRIAL]), ("frames", row[NTRIAL + 1])):
            have = steps[kind].get(idx, {})
            if cell != str(len(have)) or sorted(have) != list(range(len(have))):
                return f"trial {idx}: {len(have)} of its {cell!r} {kind} rows in the journal"
        return ""

    def rows(self, combo_index: int, kind: str, ncols: int) -> list[list[str]]:
        """The rows of a journal file with ``ncols`` cells (trials: the trials.csv cells, counts cut off)."""
        p = self.path(combo_index, kind)
        if not p.exists():
            return []
        with open(p, newline="") as f:
            if kind == "trials" and ncols == NTRIAL:
                return [r[:NTRIAL] for r in csv.reader(f) if len(r) in (NTRIAL, JOURNAL_TRIAL_CELLS)]
            return [r for r in csv.reader(f) if len(r) == ncols]

    def sorted_trials(self, combo_index: int, n: int, hold: int = SORT_ROWS):
        """The trial rows of a combination (trials.csv cells) by trial index 0..n-1, the first of any index given
        twice, with memory bounded whatever n: runs of ``hold`` rows are sorted in memory and, when there is
        more than one, kept in temporary files of the journal and merged."""
        p = self.path(combo_index, "trials")
        if not p.exists():
            return
        runs: list = []
        try:
            chunk: list = []
            with open(p, newline="") as f:
                for r in csv.reader(f):
                    if len(r) not in (NTRIAL, JOURNAL_TRIAL_CELLS):
                        continue
                    i = int(r[3])
                    if 0 <= i < n:
                        chunk.append((i, r[:NTRIAL]))
                        if len(chunk) >= hold:
                            runs.append(self._sorted_run(chunk))
                            chunk = []
                            if len(runs) >= MERGE_FAN_IN:  # open files and their buffers stay bounded too
                                runs = [self._merged_run(runs)]
            chunk.sort(key=lambda x: x[0])  # stable: of the same index, the first journaled stays first
            if runs:
                runs.append(self._sorted_run(chunk))
                merged = heapq.merge(*(self._read_run(f) for f in runs), key=lambda x: x[0])
            else:
                merged = iter(chunk)
            last = -1
            for i, row in merged:
                if i != last:
                    last = i
                    yield row
        finally:
            for f in runs:
                f.close()

    def _sorted_run(self, chunk: list):
        """A temporary file (in the journal) of ``chunk`` sorted by index, rewound."""
        chunk.sort(key=lambda x: x[0])
        f = tempfile.TemporaryFile("w+", newline="", prefix=".sort-", dir=self.dir)
        csv.writer(f, lineterminator="\n").writerows(row for _, row in chunk)
        f.seek(0)
        return f

    def _merged_run(self, runs: list):
        """One temporary file of the sorted ``runs`` merged (they are closed), rewound."""
        f = tempfile.TemporaryFile("w+", newline="", prefix=".sort-", dir=self.dir)
        try:
            w = csv.writer(f, lineterminator="\n")
            w.writerows(row for _, row in heapq.merge(*(self._read_run(r) for r in runs), key=lambda x: x[0]))
        finally:
            for r in runs:
                r.close()
        f.seek(0)
        return f

    @staticmethod
    def _read_run(f):
        for r in csv.reader(f):
            yield int(r[3]), r

    def done(self, combo_index: int, n: int | None = None) -> Done:
        """The trials of a combination in the journal (one bit each; ``n``: the run's trials per combination)."""
        p = self.path(combo_index, "trials")
        if not p.exists():
            return Done(0)
        d = None if n is None else Done(n)
        idx = []
        with open(p, newline="") as f:
            for r in csv.reader(f):
                if len(r) in (NTRIAL, JOURNAL_TRIAL_CELLS):
                    if d is None:
                        idx.append(int(r[3]))
                    elif 0 <= int(r[3]) < n:
                        d.add(int(r[3]))
        if d is None:
            d = Done(max(idx, default=-1) + 1)
            for i in idx:
                d.add(i)
        return d
