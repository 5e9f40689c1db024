"""How a run directory's files are written: values, CSV lines, atomic files.

Every file of a run directory is written atomically (a temporary file beside it, then
``os.replace``), so a reader never sees half a file, and only over a regular file or where there is
none (:func:`check_target`); the journal and the solvers' log are appended to the same way
(:func:`open_append`). Values: floats by ``repr`` (the
shortest string that reads back to the same float), booleans as 1/0, an unknown value (no
q from a solver that raised) as an empty cell.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import os
import signal
import stat
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from robots.errors import InputError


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
HELD_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM") if hasattr(signal, n))

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words ("a FIFO", "a regular file")."""
    for test, kind in _KINDS:
        if test(mode):
            return kind
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


REGULAR_ONLY = "ikbench writes only over a regular file or where there is none"


def check_target(path, label: str | None = None) -> None:
    """InputError unless ``path`` is a regular file or nothing: ikbench replaces no device, FIFO, socket,
    directory or symbolic link with a file of its own (a rename would replace the link itself, or
    ``/dev/full`` run as root). ``label`` starts the message (default "cannot write PATH")."""
    label = label or f"cannot write {path}"
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as e:
        raise InputError(f"{label}: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{label}: it is {file_kind(st.st_mode)}; {REGULAR_ONLY}")


@contextmanager
def signals_held():
    """Hold Ctrl-C and SIGTERM for the duration of the block, then act on the first one that came.

    A signal's Python handler runs between any two bytecodes, so without this a KeyboardInterrupt
    can land between creating a temporary file and remembering its name (the file is left behind),
    or between handing a descriptor to a file object and the cleanup that closes it (closed twice:
    "Bad file descriptor" later). The block runs to its end; the signal then has its usual effect.
    Outside the main thread (where no Python signal handler runs) the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list = []

    def hold(signum, frame):
        if not got:
            got.append((signum, frame))

    old = {}
    try:
        for s in HELD_SIGNALS:
            old[s] = signal.signal(s, hold)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            signum, frame = got[0]
            h = old.get(signum)
            if callable(h):
                h(signum, frame)
            elif h == signal.SIG_DFL:
                os.kill(os.getpid(), signum)


class AtomicWriter:
    """A file written to a temporary file beside its path and moved into place on commit.

    Use as a context manager: the temporary file is made when the block starts, and the file
    appears (``os.replace``) only when the block ends without an exception; otherwise the
    temporary file is removed. Both happen with Ctrl-C and SIGTERM held (:func:`signals_held`), so
    a signal at any moment leaves either the old file or the new one, and no temporary file. Text
    by default; ``binary=True`` for bytes (figures, GIFs).

    Raises:
        InputError: ``path`` exists and is not a regular file (:func:`check_target`), when made and
            again when the file is moved into place.
    """

    def __init__(self, path, binary: bool = False):
        self.path = Path(path)
        self.binary = binary
        self.tmp: Path | None = None
        self.file = None
        check_target(self.path)

    def __enter__(self):
        try:
            with signals_held():
                check_target(self.path)
                fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=TMP_SUFFIX, dir=self.path.parent)
                self.tmp = Path(tmp)
                _PENDING.add(self)
                try:
                    umask = os.umask(0)
                    os.umask(umask)
                    os.chmod(fd, 0o666 & ~umask)  # mkstemp makes it 0600; a result file is as readable as any other
                    self.file = os.fdopen(fd, "wb") if self.binary else os.fdopen(fd, "w", newline="")
                except BaseException:
                    os.close(fd)
                    raise
            return self.file
        except BaseException:  # a failure, or the signal held while the file was made: the block never runs
            with signals_held():
                self._discard()
            raise

    def _discard(self) -> None:
        """Close and remove the temporary file, if any (idempotent)."""
        f, self.file = self.file, None
        try:
            if f is not None:
                f.close()
        except OSError:
            pass
        finally:
            tmp, self.tmp = self.tmp, None
            if tmp is not None:
                try:
                    tmp.unlink(missing_ok=True)
                except OSError:
                    pass
            _PENDING.discard(self)

    def __exit__(self, exc_type, exc, tb):
        try:
            with signals_held():
                try:
                    if exc_type is None:
                        self.file.flush()
                        os.fsync(self.file.fileno())
                        f, self.file = self.file, None
                        f.close()
                        check_target(self.path)
                        os.replace(self.tmp, self.path)
                        self.tmp = None
                finally:
                    self._discard()
        except BaseException:  # the signal that came just before the block: nothing is left behind either
            with signals_held():
                self._discard()
            raise
        return False


_PENDING: set[AtomicWriter] = set()  # writers whose temporary file is neither moved into place nor removed yet


def discard_pending() -> None:
    """Close and remove the temporary file of every atomic write not finished: what is left when a second
    Ctrl-C lands in a writer's own cleanup. ``ikbench`` calls it when it stops on an interruption."""
    with signals_held():
        for w in list(_PENDING):
            w._discard()


def write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with AtomicWriter(path, binary=True) as f:
        f.write(data)


def append_fd(path) -> int:
    """A descriptor of ``path`` opened to append (made if missing), only when it is a regular file: a journal or
    a log of the run directory. Never follows a symbolic link, never blocks on a FIFO.

    Raises:
        InputError: it is a symbolic link, a FIFO, a device or anything else that is not a regular file.
    """
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise InputError(f"cannot write {path}: it is a symbolic link; {REGULAR_ONLY}") from None
        if e.errno == errno.ENXIO:  # a FIFO nobody reads
            raise InputError(f"cannot write {path}: it is a FIFO; {REGULAR_ONLY}") from None
        raise
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(f"cannot write {path}: it is {file_kind(mode)}; {REGULAR_ONLY}")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def open_append(path):
    """``path`` as a text file to append to, through :func:`append_fd` (a regular file only)."""
    fd = append_fd(path)
    try:
        return os.fdopen(fd, "a", newline="", encoding="utf-8", errors="replace")
    except BaseException:
        os.close(fd)
        raise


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
