"""Every file ikbench writes: by rename, only over a regular file or nothing, whole whatever signal comes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from harness.rundir import io as rio
from robots.errors import InputError

TESTS = Path(__file__).resolve().parent


def _kinds(tmp_path: Path) -> dict[str, Path]:
    """Paths that are not regular files: a FIFO, symbolic links (to a file, to a device, dangling, a loop), a
    socket and, as root, a character device of its own."""
    import socket

    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    out = {}
    os.mkfifo(tmp_path / "fifo")
    out["fifo"] = tmp_path / "fifo"
    for name, to in (("link-to-file", target), ("link-to-dev-null", Path("/dev/null")),
                     ("dangling-link", tmp_path / "nowhere")):
        (tmp_path / name).symlink_to(to)
        out[name] = tmp_path / name
    (tmp_path / "loop-a").symlink_to(tmp_path / "loop-b")
    (tmp_path / "loop-b").symlink_to(tmp_path / "loop-a")
    out["link-loop"] = tmp_path / "loop-a"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(tmp_path / "sock"))
    s.close()
    out["socket"] = tmp_path / "sock"
    if os.geteuid() == 0:
        os.mknod(tmp_path / "null", 0o666 | 0o020000, os.makedev(1, 3))  # a /dev/null of our own
        out["char-device"] = tmp_path / "null"
    return out


def test_an_atomic_write_replaces_only_a_regular_file_or_nothing(tmp_path):
    """A FIFO, a socket, a device and every kind of symbolic link are refused, named, and left as they were."""
    for name, p in _kinds(tmp_path).items():
        before = os.lstat(p)
        with pytest.raises(InputError, match=f"cannot write {p}: it is a .*; ikbench writes only over a regular "
                                             f"file or where there is none"):
            with rio.AtomicWriter(p) as f:
                f.write("x")
        after = os.lstat(p)
        assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino), name
    assert (tmp_path / "precious.txt").read_text() == "keep me"
    assert not [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]
    rio.write_bytes(tmp_path / "precious.txt", b"new")  # a regular file is replaced
    rio.write_bytes(tmp_path / "fresh.bin", b"new")  # and nothing is written anew
    assert (tmp_path / "precious.txt").read_bytes() == (tmp_path / "fresh.bin").read_bytes() == b"new"


def test_a_file_swapped_for_a_link_while_written_is_not_replaced(tmp_path):
    """The target is checked again when the file is moved into place."""
    p = tmp_path / "out.csv"
    with pytest.raises(InputError, match="it is a symbolic link"):
        with rio.AtomicWriter(p) as f:
            f.write("x")
            p.symlink_to("/dev/null")
    assert p.is_symlink() and not [q for q in tmp_path.iterdir() if q.name.endswith(".tmp")]


def test_appends_go_only_to_a_regular_file(tmp_path):
    """The journal and the solvers' log: never through a link, never blocked on a FIFO."""
    for name, p in _kinds(tmp_path).items():
        with pytest.raises(InputError, match=f"cannot write {p}: it is a "):
            rio.open_append(p).close()
    with rio.open_append(tmp_path / "log") as f:
        f.write("a\n")
    with rio.open_append(tmp_path / "log") as f:
        f.write("b\n")
    assert (tmp_path / "log").read_text() == "a\nb\n"


@pytest.mark.slow
def test_bench_csv_over_a_device_fifo_or_link_is_refused_before_measuring(tmp_path):
    """``ikbench bench --csv PATH`` with a FIFO or a link at PATH: one line, exit 2, and PATH as it was."""
    for name, p in _kinds(tmp_path).items():
        if name in ("link-loop",):
            continue
        before = os.lstat(p)
        r = subprocess.run([sys.executable, "-m", "harness.cli", "bench", "--robots", "planar2", "--solvers",
                            "lm-fast", "--n", "2", "--csv", str(p)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, (name, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"ikbench: error: --csv {p}: it is a "), (name, r.stderr)
        assert "ikbench writes only over a regular file" in lines[0]
        after = os.lstat(p)
        assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino), name
        assert r.stdout == ""  # refused before anything was measured


def _fd_count() -> int:
    return len(os.listdir("/proc/self/fd"))


def _signal_at_line(k: int, fn) -> tuple[int, BaseException | None]:
    """Run ``fn`` with SIGTERM (whose handler raises KeyboardInterrupt, as a run's does) sent at the k-th line
    event in harness/rundir/io.py; (line events seen, the exception fn ended with). An interruption is then
    handled as ``ikbench`` handles one (``discard_pending``)."""
    seen = [0]
    where = rio.__file__

    def local(frame, event, arg):
        if event == "line":
            seen[0] += 1
            if seen[0] == k:
                os.kill(os.getpid(), signal.SIGTERM)
        return local

    def tracer(frame, event, arg):
        return local if frame.f_code.co_filename == where else None

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    caught = None
    sys.settrace(tracer)
    try:
        fn()
    except BaseException as e:  # noqa: BLE001 (what the test looks at)
        caught = e
    finally:
        sys.settrace(None)
        signal.signal(signal.SIGTERM, old)
    if isinstance(caught, KeyboardInterrupt):
        rio.discard_pending()
    return seen[0], caught


def test_a_signal_at_any_line_of_an_atomic_write_leaves_the_old_file_or_the_new_and_no_temporary(tmp_path):
    """SIGTERM delivered at each line of the writer in turn (what a Ctrl-C or kill during the final write does):
    afterwards the file is whole (old or new content), no .tmp file is left, no descriptor leaks or is closed
    twice, and the only exception is the interruption itself."""
    p = tmp_path / "trials.csv"
    old, new = "old,content\n" * 50, "new,content\n" * 5000

    def write():
        with rio.AtomicWriter(p) as f:
            for i in range(0, len(new), 4096):
                f.write(new[i:i + 4096])

    k = 1
    while True:
        p.write_text(old)
        fds = _fd_count()
        seen, caught = _signal_at_line(k, write)
        assert caught is None or isinstance(caught, KeyboardInterrupt), (k, repr(caught))
        assert p.read_text() in (old, new), k
        assert not [q.name for q in tmp_path.iterdir() if q.name.endswith(rio.TMP_SUFFIX)], k
        assert _fd_count() == fds, k
        if seen < k:  # the signal was never sent: every line has had its turn
            break
        k += 1
    assert k > 10


def test_signals_held_act_after_the_block(tmp_path):
    """A SIGTERM inside the block is acted on (KeyboardInterrupt) after it has run to its end."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    done = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with rio.signals_held():
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):
                    pass
                done.append(1)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert done == [1]


def test_a_generated_urdf_never_writes_through_a_planted_link(tmp_path, monkeypatch):
    """The URDF made for a peer goes to a private folder (0700, this user's) by a temporary file of an
    unguessable name and a rename: a symbolic link planted at its name is replaced, its target untouched;
    a locked built-in arm gets a URDF of its own joints, not the shipped one."""
    import tempfile

    import robots
    from robots.urdf import urdf_path

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    r = robots.load("panda", lock=["joint7"])
    first = urdf_path(r)
    assert first.parent == tmp_path / f"ikbench-urdf-{os.getuid()}" and first.read_text().count('"revolute"') == 6
    assert oct(first.parent.stat().st_mode & 0o777) == "0o700"
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    first.unlink()
    first.symlink_to(victim)
    again = urdf_path(r)
    assert again == first and not again.is_symlink() and victim.read_text() == "keep me"
    os.chmod(first.parent, 0o777)
    with pytest.raises(robots.ModelError, match="is not a private directory of this user"):
        urdf_path(r)
