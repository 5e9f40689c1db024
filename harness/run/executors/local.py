"""The local executor: worker processes on this machine, replaced when they die or hang.

Each worker process holds a :class:`harness.run.worker.WorkerState` and runs the units the
parent sends it. Faults cost only their own trials: a worker that dies costs the trial it was
running (the rest of its unit is handed out again); a solve that ignores its deadline past the
hard limit (``RunConfig.hard_limit``) is killed with its worker, recorded as a timeout, and the
worker replaced.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from collections import deque
from multiprocessing.connection import wait as mp_wait

from robots.errors import RunError

from ...rundir.io import append_fd
from .. import messages as msg
from ..config import RunConfig
from ..plan import Combo
from ..timing import one_line
from ..worker import WorkerState
from .base import Session, Watch

STOP_GRACE = 2.0  # [s] for the workers to exit at the end before they are killed
START_FAILURES = 3  # worker processes that die before they are ready, in a row, before the run gives up


def _redirect_output(log_path: str | None) -> None:
    """Send this process's stdout and stderr (a solver's prints) to ``log_path``, not to ikbench's output."""
    if not log_path:
        return
    try:
        fd = append_fd(log_path)  # a regular file, never a link or FIFO
    except (OSError, ValueError):
        fd = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    sys.stdout = open(1, "w", buffering=1, closefd=False)
    sys.stderr = open(2, "w", buffering=1, closefd=False)


def _start_ignoring_sigint(proc) -> None:
    """Start ``proc`` with Ctrl-C ignored from its first instruction (the disposition is inherited): the parent
    handles it, and a worker still importing would print a KeyboardInterrupt traceback."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        proc.start()
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc.start()
    finally:
        signal.signal(signal.SIGINT, old)


def _worker_main(conn, cfg_dict: dict, modules: list[str], log_path: str | None = None) -> None:
    """A local worker process: calibrate, then run the units the parent sends until it sends None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _redirect_output(log_path)
    try:
        state = WorkerState(RunConfig.from_dict(cfg_dict), modules)
        conn.send(msg.Ready(state.floor_s))
    except BaseException as e:  # noqa: BLE001
        try:
            conn.send(msg.Fatal(one_line(e)))
        finally:
            return

    def tick():
        conn.send(msg.Tick())

    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        try:
            floor_s = state.recalibrate_if_due()
            if floor_s is not None:
                conn.send(msg.Calibrated(floor_s))
            combo, indices = task
            state.run_unit(combo, indices, conn.send, tick)
            conn.send(msg.Done())
        except (OSError, EOFError):
            return  # the parent is gone


def exit_text(code) -> str:
    """A process's exit code in words."""
    if code is None:
        return "exit code unknown"
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class _Worker:
    """A worker process, its pipe, and the unit it runs."""

    def __init__(self, ctx, cfg_dict, modules, wid, log_path=None):
        parent, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, cfg_dict, modules, log_path), daemon=True,
                                name=f"ikbench-worker-{wid}")
        _start_ignoring_sigint(self.proc)
        child.close()
        self.conn = parent
        self.wid = wid
        self.ready = False
        self.unit: tuple[Combo, deque] | None = None  # the combo and the indices still to report
        self.watch = Watch()

    def kill(self):
        if self.proc.is_alive():
            os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.join(5)
        self.conn.close()

    def stop(self):
        try:
            self.conn.send(None)
        except OSError:
            pass


class LocalExecutor:
    """Runs the units on ``cfg.workers`` processes of this machine (spawned, not forked)."""

    def __init__(self, cfg: RunConfig):
        self.cfg = cfg

    def close(self) -> None:
        pass

    def run(self, s: Session) -> None:
        """Hand the units to worker processes, replace dead or hung workers, journal the rows."""
        units, cfg = s.units, self.cfg
        if not units:
            return
        ctx = mp.get_context("spawn")
        cfg_dict = cfg.to_dict()
        workers: list[_Worker] = []
        next_wid = 0
        start_failures = 0

        def spawn():
            nonlocal next_wid
            workers.append(_Worker(ctx, cfg_dict, s.modules, next_wid, str(s.output_log)))
            next_wid += 1

        def lose_current(w: _Worker, text: str, status: str, requeue: bool = True):
            """The trial in flight on w is lost: record it, and put the rest of its unit back.

            A worker that died between trials costs the next trial of its unit (the one it was
            about to start), so a fault outside any solve cannot loop forever.
            """
            combo, todo = w.unit
            if w.watch.current is None and todo:
                w.watch.start(todo[0])
            if w.watch.current is not None:
                idx = w.watch.current[0]
                s.lost(combo, idx, text, status, w.watch.elapsed())
                if todo and todo[0] == idx:
                    todo.popleft()
            w.watch.clear()
            if not requeue:
                return
            if todo:
                units.appendleft((combo, list(todo)))
            w.unit = None

        def handle(w: _Worker, m) -> None:
            nonlocal start_failures
            if isinstance(m, msg.Ready):
                w.ready = True
                start_failures = 0
                s.calibrated(w.wid, m.floor_s)
            elif isinstance(m, msg.Calibrated):
                s.calibrated(w.wid, m.floor_s)
            elif isinstance(m, msg.Floor):
                s.floor(m.seconds)
            elif isinstance(m, msg.Fatal):
                raise RunError(f"a worker process could not start: {m.text}")
            elif isinstance(m, msg.Warming):
                w.watch.start(m.index, warming=True)
            elif isinstance(m, msg.Note):
                s.note(m.key, m.text)
            elif isinstance(m, msg.Start):
                w.watch.start(m.index)
            elif isinstance(m, msg.Tick):
                w.watch.tick()
            elif isinstance(m, msg.Lost):
                w.watch.start(m.index)
                lose_current(w, m.text, "error", requeue=False)
            elif isinstance(m, msg.Row):
                combo, todo = w.unit
                s.add_row(combo, m.row, m.histories, m.frames)
                if todo and todo[0] == m.index:
                    todo.popleft()
                w.watch.clear()
            elif isinstance(m, msg.Done):
                w.unit = None
                w.watch.clear()

        for _ in range(min(cfg.workers, units.remaining)):
            spawn()
        try:
            while units or any(w.unit is not None for w in workers):
                for w in workers:
                    if w.ready and w.unit is None and units:
                        combo, indices = units.popleft()
                        w.unit = (combo, deque(indices))
                        w.conn.send((combo, list(indices)))
                ready = set(mp_wait([w.conn for w in workers] + [w.proc.sentinel for w in workers], timeout=0.1))
                for w in list(workers):
                    if w.conn not in ready and w.proc.sentinel not in ready:
                        continue
                    dead = False
                    try:
                        while w.conn.poll():
                            handle(w, w.conn.recv())
                    except (EOFError, OSError):
                        dead = True
                    if dead or not w.proc.is_alive():
                        w.proc.join(5)
                        code = w.proc.exitcode
                        workers.remove(w)
                        w.conn.close()
                        if not w.ready:
                            start_failures += 1
                            if start_failures >= START_FAILURES:
                                raise RunError(f"worker processes die at start ({exit_text(code)})")
                        elif w.unit is not None:
                            lose_current(w, f"worker process died ({exit_text(code)}) while running this trial",
                                         "error")
                        spawn()
                for w in list(workers):
                    if w.watch.overran(cfg.hard_limit):
                        w.kill()
                        workers.remove(w)
                        lose_current(w, f"solve overran --timeout {cfg.timeout:g} s and ignored its deadline; "
                                        f"worker killed and replaced", "timeout")
                        spawn()
                s.journal.flush()
        finally:
            for w in workers:
                w.stop()
            deadline = time.monotonic() + STOP_GRACE
            for w in workers:
                w.proc.join(max(0.0, deadline - time.monotonic()))
                if w.proc.is_alive():
                    w.kill()
            log = s.output_log
            try:
                if log.stat().st_size == 0:  # no solver printed anything: no file
                    log.unlink()
            except OSError:
                pass
