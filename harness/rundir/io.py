"""How a run directory's files are written: values, CSV lines, atomic files.

Every file of a run directory is written atomically (a temporary file beside it, then
``os.replace``), so a reader never sees half a file. Values: floats by ``repr`` (the
shortest string that reads back to the same float), booleans as 1/0, an unknown value (no
q from a solver that raised) as an empty cell.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np


def fmt(v) -> str:
    """A value as written to the CSVs."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def vector_cell(a) -> str:
    """A float vector (any shape, flattened in C order) as one CSV cell: each value by ``repr``, separated
    by spaces; empty for None."""
    if a is None:
        return ""
    return " ".join(map(repr, np.asarray(a, dtype=float).ravel().tolist()))


def vector_of(cell: str, width: int | None = None) -> np.ndarray | None:
    """The float vector of a :func:`vector_cell`; None for an empty cell. ValueError when a value is not a
    number, or when ``width`` is given and the length is not a positive multiple of it."""
    if cell == "":
        return None
    a = np.array([float(x) for x in cell.split(" ")], dtype=float)
    if width is not None and (a.size == 0 or a.size % width):
        raise ValueError(f"{a.size} values, expected a multiple of {width}")
    return a


def csv_line(values) -> str:
    """One CSV line (with its newline) of ``values``."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([fmt(v) for v in values])
    return buf.getvalue()


TMP_SUFFIX = ".tmp"


class AtomicWriter:
    """A file written to a temporary file beside its path and moved into place on commit.

    Use as a context manager: the file appears (``os.replace``) only when the block ends
    without an exception; otherwise the temporary file is removed. Text by default;
    ``binary=True`` for bytes (figures, GIFs).
    """

    def __init__(self, path, binary: bool = False):
        self.path = Path(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=TMP_SUFFIX, dir=self.path.parent)
        self.tmp = Path(tmp)
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; a result file is as readable as any other
            self.file = os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline="")
        except BaseException:
            os.close(fd)
            self.tmp.unlink(missing_ok=True)
            raise

    def __enter__(self):
        return self.file

    def __exit__(self, exc_type, exc, tb):
        try:
            try:
                if exc_type is None:
                    self.file.flush()
                    os.fsync(self.file.fileno())
            finally:
                try:
                    self.file.close()
                except OSError:
                    if exc_type is None:
                        raise
            if exc_type is None:
                os.replace(self.tmp, self.path)
        finally:
            if self.tmp.exists():
                self.tmp.unlink()
        return False


def write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with AtomicWriter(path, binary=True) as f:
        f.write(data)


def remove_stale_tmp(directory) -> list[Path]:
    """Remove the temporary files an atomic write left in ``directory`` when its process was killed."""
    gone = []
    d = Path(directory)
    if not d.is_dir():
        return gone
    for p in d.iterdir():
        if p.name.startswith(".") and p.name.endswith(TMP_SUFFIX) and p.is_file():
            try:
                p.unlink()
                gone.append(p)
            except OSError:
                pass
    return gone


class NoFile:
    """Stands in for an :class:`AtomicWriter` of a file that is not written."""

    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    with AtomicWriter(path) as f:
        json.dump(obj, f, indent=2, sort_keys=False, default=str)
        f.write("\n")


def read_csv(path) -> list[dict]:
    """The rows of a CSV file as dicts of strings."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
