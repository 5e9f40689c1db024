"""Reading a file a user names: only a regular file, never more than a bound, never blocked on a FIFO.

A FIFO given as a model file, an included MJCF or a benchmark file blocks a reader for ever; a symbolic
link to ``/dev/zero`` never ends; a symbolic link loop is no "file not found". :func:`kind_problem` says
what is wrong with such a path in words, and :func:`read_regular` reads a regular file of at most
``limit`` bytes or raises with that reason.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from .errors import InputError

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def kind_problem(path) -> str:
    """Why ``path`` is not a readable regular file ("does not exist", "is a FIFO", "is a symbolic link loop",
    "is a character device (through a symbolic link)"), or "" when it is one."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            return f"is a symbolic link to {os.readlink(path)}, which does not exist"
        return "does not exist"
    except OSError as e:
        if e.errno == errno.ELOOP:
            return "is a symbolic link loop"
        return f"cannot be read ({e.strerror or e})"
    if stat.S_ISREG(st.st_mode):
        return ""
    via = " (through a symbolic link)" if os.path.islink(path) else ""
    for test, kind in _KINDS:
        if test(st.st_mode):
            return f"is {kind}{via}, not a regular file"
    return f"is not a regular file{via}"


def read_regular(path, limit: int, error=InputError, what: str = "") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Args:
        path: the file.
        limit: the largest size read [bytes].
        error: the exception type raised.
        what: how the message names the file (default: its path).

    Raises:
        error: it is not a regular file (:func:`kind_problem`), cannot be read, or is larger than ``limit``.
    """
    name = what or str(path)
    why = kind_problem(path)
    if why:
        raise error(f"{name} {why}")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # replaced by a FIFO meanwhile: no wait
    except OSError as e:
        raise error(f"{name} cannot be read ({e.strerror or e})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise error(f"{name} is not a regular file")
        os.set_blocking(fd, True)
        chunks, size = [], 0
        while size <= limit:
            b = os.read(fd, min(1 << 20, limit + 1 - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
    except OSError as e:
        raise error(f"{name} cannot be read ({e.strerror or e})") from None
    finally:
        os.close(fd)
    if size > limit:
        raise error(f"{name} is larger than {_size(limit)}, the most ikbench reads of it")
    return b"".join(chunks)


def _size(n: int) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale and n % scale == 0:
            return f"{n // scale} {unit}"
    return f"{n} bytes"


def is_regular(path) -> bool:
    return kind_problem(Path(path)) == ""
