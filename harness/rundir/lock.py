"""The lock of a run directory: one ``ikbench run`` at a time reads or writes it.

``DIR/.lock`` is held with ``flock`` for the whole of a run (a start or a resume), from before
anything in DIR is read (is it empty? what does its run.json say?) until the last file is
written, and it holds the pid and host of that run. A second run (or a ``--resume`` of a run
still going) is refused at once, naming that process. The kernel releases the lock of a process
that is gone however it ended (SIGKILL included), so a lock left by a killed run is taken over;
the file is only a name tag. A process holds a directory's lock once: a nested :class:`RunLock`
of a directory it already holds (the command line's, then the run loop's) is a no-op.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
import time
from pathlib import Path

from robots.errors import RunError

LOCK = ".lock"
ATTEMPTS = 20  # a lock that is busy for a moment (another process only looking at it) is tried again
RETRY_S = 0.01  # [s]

_HELD: dict[str, "RunLock"] = {}  # real path of a directory -> the lock this process holds on it


def _key(directory) -> str:
    return os.path.realpath(os.fspath(directory))


def _open(path: Path, create: bool) -> int:
    """The lock file's descriptor (never through a symbolic link, never a FIFO)."""
    flags = os.O_RDWR | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | (os.O_CREAT if create else 0)
    fd = os.open(path, flags, 0o644)
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OSError(errno.EINVAL, "not a regular file", str(path))
    return fd


def _locked_by_other(fd: int) -> bool:
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    fcntl.flock(fd, fcntl.LOCK_UN)
    return False


def holder(directory) -> str | None:
    """Who holds the lock of ``directory`` ("pid 123", "pid 123 on host h"), or None when nobody does."""
    d = Path(directory)
    if _key(d) in _HELD:
        return f"pid {os.getpid()}"
    p = d / LOCK
    try:
        fd = _open(p, create=False)
    except OSError:
        return None
    try:
        held = _locked_by_other(fd)
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace")
    except OSError:
        return None
    finally:
        os.close(fd)
    try:
        data = json.loads(text)
        pid, host = int(data["pid"]), str(data.get("host", ""))
    except (ValueError, KeyError, TypeError):
        return "a process that is starting" if held else None
    if host and host != socket.gethostname():
        return f"pid {pid} on host {host}"  # another machine's lock (a shared file system): its flock is not ours
    return f"pid {pid}" if held else None


def in_use(directory, what: str, who: str | None = None) -> RunError:
    who = who or holder(directory) or "a process that is starting"
    return RunError(f"{what} {directory}: in use by another ikbench run ({who}); wait for it to end "
                    f"or stop it (a lock whose process is gone is taken over)")


class RunLock:
    """Hold ``DIR/.lock`` for the duration of a ``with`` block.

    Args:
        directory: the run directory.
        what: the option that named it, for messages ("--out", "--resume").
        create: make ``directory`` (and its parents) when missing; the ones made are removed again
            when the block ends with nothing written into them, so a refused run leaves nothing.

    Raises:
        RunError: another live process holds it, or the lock cannot be made (a read-only or full disk).
    """

    def __init__(self, directory, what: str = "--out", create: bool = True):
        self.dir = Path(directory)
        self.path = self.dir / LOCK
        self.what = what
        self.create = create
        self.held = False
        self.nested = False
        self.fd: int | None = None
        self.made: list[Path] = []  # directories this lock made, deepest first

    def _fail(self, e: OSError) -> RunError:
        return RunError(f"{self.what} {self.dir}: cannot write its lock {self.path} ({e.strerror or e})")

    def _mkdirs(self) -> None:
        missing = []
        d = self.dir
        while not d.exists() and not d.is_symlink():
            missing.append(d)
            if d.parent == d:
                break
            d = d.parent
        for m in reversed(missing):
            try:
                m.mkdir()
            except FileExistsError:
                continue
            except OSError as e:
                self._remove_made()
                raise RunError(f"{self.what} {self.dir}: not writable ({m.parent}: {e.strerror or e})") from None
            self.made.insert(0, m)

    def _remove_made(self) -> None:
        for m in self.made:
            try:
                m.rmdir()  # only when empty: what a run wrote stays
            except OSError:
                break
        self.made = []

    def __enter__(self) -> "RunLock":
        key = _key(self.dir)
        if key in _HELD:
            self.nested = True
            return self
        if self.create:
            self._mkdirs()
        try:
            self._take()
        except BaseException:
            self._remove_made()
            raise
        _HELD[key] = self
        self.held = True
        return self

    def _take(self) -> None:
        for attempt in range(ATTEMPTS):
            try:
                fd = _open(self.path, create=True)
            except OSError as e:
                raise self._fail(e) from None
            locked = False
            try:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    who = holder(self.dir)
                    if who is None and attempt + 1 < ATTEMPTS:  # only looked at, or just released
                        os.close(fd)
                        time.sleep(RETRY_S)
                        continue
                    raise in_use(self.dir, self.what, who) from None
                try:  # the file locked must still be the one at the path (a run that ended removes it)
                    same = os.stat(self.path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
                except FileNotFoundError:
                    same = False
                if not same:
                    os.close(fd)
                    continue
                who = holder_text(os.pread(fd, 4096, 0))
                if who is not None:  # a lock of a run on another machine sharing this file system
                    raise in_use(self.dir, self.what, who)
                locked = True
                data = json.dumps({"pid": os.getpid(), "host": socket.gethostname()}).encode()
                os.ftruncate(fd, 0)
                if os.pwrite(fd, data, 0) != len(data):
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            except BaseException as e:
                if locked:  # no half-written lock is left behind (a full disk)
                    try:
                        self.path.unlink(missing_ok=True)
                    except OSError:
                        pass
                os.close(fd)
                if isinstance(e, OSError):
                    raise self._fail(e) from None
                raise
            self.fd = fd
            return
        raise in_use(self.dir, self.what)

    def __exit__(self, *exc) -> bool:
        if self.nested or not self.held:
            return False
        _HELD.pop(_key(self.dir), None)
        try:
            self.path.unlink(missing_ok=True)  # while still holding it: a waiting run then makes a new file
        except OSError:
            pass
        finally:
            os.close(self.fd)
            self.fd = None
            self.held = False
        self._remove_made()
        return False


def holder_text(raw: bytes) -> str | None:
    """The holder a lock file's text names when it is another machine's run, else None."""
    try:
        data = json.loads(raw.decode("utf-8", "replace"))
        pid, host = int(data["pid"]), str(data.get("host", ""))
    except (ValueError, KeyError, TypeError):
        return None
    return f"pid {pid} on host {host}" if host and host != socket.gethostname() else None
