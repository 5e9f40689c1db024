"""``ikbench run --executor dask``: the trials of a run on a Dask distributed cluster.

How a run goes on Dask:

1. :class:`DaskExecutor` connects to the scheduler at ``--scheduler ADDR`` (or
   ``$DASK_SCHEDULER_ADDRESS``) within CONNECT_TIMEOUT, or, with no address, starts a
   LocalCluster of ``--workers`` processes with one thread each. That happens before
   anything is written, so a bad address is one line and exit code 2.
2. The trials are cut into the runner's units (one robot x solver x suite, a run of at most
   ``harness.run.plan.UNIT_MAX`` trial indices) and submitted as tasks of :func:`run_chunk`, at most a few
   per worker thread at a time (so memory stays bounded for any n).
3. On a worker, :func:`run_chunk` keeps one :class:`harness.run.worker.WorkerState` per run and
   worker thread in a module-level cache: the plugins are imported, the calibration workload
   timed, and the robots, solvers and trials built once per worker process, as in a local
   worker; a unit runs through the same code (``WorkerState.run_unit``) as locally.
4. Results stream back as the tasks finish (``as_completed``) and go through the same
   journal as a local run, so ``ikbench run --resume DIR`` works the same (the run's
   executor and scheduler address are in its run.json), and finalize writes the same files.
   Each worker's calibration is recorded in run.json as a local worker's is; run.json's
   ``dask`` entry names the scheduler and the worker processes.

Faults: a task whose worker process dies is run again by the scheduler on another worker
(Dask reschedules the tasks of a lost worker), so killing a worker loses no trials. A task
that kills ``allowed-failures + 1`` workers (the scheduler's ``KilledWorker``; on our own
LocalCluster at once, since each worker runs one task at a time and so the task it ran is the one
to blame) is split into one task per trial; a single trial that still kills its workers is
recorded as an error row (its time_s the wall time of its last attempt), so a trial that crashes
its worker costs only itself and a few worker restarts, and the run finishes. On ikbench's own
LocalCluster the nannies restart their workers however often they die (see LOCAL_CONFIG); should the
cluster still be left without a worker, the run stops with the resume command. A solve that
ignores its deadline past the hard limit (timeout + max(grace, timeout), as locally) is
abandoned by its task, recorded with status ``timeout``, and its worker process restarted
(``Client.restart_workers``; the worker needs a nanny, the default of ``dask worker``).

Determinism: the rows depend only on (seed, robot, suite, index), as in a local run; the
same arguments give the same trials.csv apart from the time columns on either executor.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import signal
import threading
import time
import uuid

from robots.errors import RunError

from .. import messages as msg
from ..config import RunConfig
from ..machine import versions
from ..plan import Combo
from ..timing import one_line
from ..worker import WorkerState
from .base import Session, Watch

ADDRESS_ENV = "DASK_SCHEDULER_ADDRESS"
CONNECT_TIMEOUT = 3.0  # [s] to reach the scheduler before giving up with exit code 2
LOCAL_ALLOWED_FAILURES = 0  # a task that loses a worker of our own LocalCluster is KilledWorker at once (see run())
SINGLE_ATTEMPTS = 2  # submissions of a lone trial that ends in KilledWorker before it is recorded as an error
# One task in flight per worker thread (scheduler-side queuing), so that a worker that dies had only the
# task it was running: Dask then blames that task alone (it marks every task processing on a lost worker).
# The LocalCluster (a SpecCluster) hard-closes the nanny of a worker that has not registered again within
# lost-worker-timeout of its death (meant for batch-job workers); a worker that a solver kills over and over
# is often restarting just then, and the run would lose its workers one by one and wait for ever. Our nannies
# restart their workers themselves, so they are never closed for it. The setting is read when a worker is
# lost, so it stays in force while the cluster runs.
LOCAL_CONFIG = {"distributed.scheduler.allowed-failures": LOCAL_ALLOWED_FAILURES,
                "distributed.scheduler.worker-saturation": 1.0,
                "distributed.deploy.lost-worker-timeout": "3650d"}
WORKERLESS_LIMIT = 20.0  # [s] our LocalCluster without a worker while trials wait: the run stops with a message
WORKER_WAIT = 10.0  # [s] for a first worker to join a scheduler given by address, before anything is written
EXTERNAL_WORKERLESS_LIMIT = 60.0  # [s] a scheduler given by address without a worker while trials wait
IN_FLIGHT_PER_THREAD = 2  # tasks submitted per worker thread at a time
POOL_CLOSED = "ConnectionPool is closed"  # distributed's error of a worker that closes while its nanny restarts it
NETWORK_SCHEMES = ("tcp", "tls", "ws", "wss")  # the schemes of a scheduler in another process
INSTALL_HINT = "pip install 'ikbench[distributed]'"


WORKER_SITE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "worker_site")


def worker_environ() -> dict:
    """Make the worker processes of our LocalCluster ignore Ctrl-C from their first import: its folder
    ``worker_site`` first on PYTHONPATH, and ``IKBENCH_DASK_WORKER=1`` (what its sitecustomize looks for),
    in this process's environment, which the nannies' spawned workers inherit. Returns the environment as it
    was (``close`` puts it back)."""
    old = dict(os.environ)
    os.environ["PYTHONPATH"] = os.pathsep.join([WORKER_SITE] + [p for p in old.get("PYTHONPATH", "").split(
        os.pathsep) if p])
    os.environ["IKBENCH_DASK_WORKER"] = "1"
    return old


@contextlib.contextmanager
def sigint_held():
    """Ctrl-C held for the duration of the block (what starts our LocalCluster must not be interrupted half-way:
    its atexit handler then closes a half-made cluster with a traceback), then acted on.

    The handler only records the signal while the block runs; the recorded Ctrl-C is raised when it ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if got and callable(old):
            old(signal.SIGINT, None)


def require():
    """The ``distributed`` module.

    Raises:
        RunError: dask.distributed is not installed (the message names the pip command).
    """
    try:
        import distributed
    except ImportError:
        raise RunError(f"--executor dask needs dask.distributed, which is not installed: {INSTALL_HINT}") from None
    return distributed


def scheduler_address(cfg: RunConfig, environ=None) -> tuple[str | None, str]:
    """(address, where it came from) of the scheduler: ``--scheduler``, else ``$DASK_SCHEDULER_ADDRESS``,
    else (None, "LocalCluster")."""
    environ = os.environ if environ is None else environ
    if cfg.scheduler:
        return cfg.scheduler, "--scheduler"
    env = environ.get(ADDRESS_ENV, "").strip()
    if env:
        return env, f"${ADDRESS_ENV}"
    return None, "LocalCluster"


def _short(text: str, limit: int = 160) -> str:
    return text if len(text) <= limit else text[:limit].rsplit(" ", 1)[0] + " ..."


def check_address(address: str, source: str = "--scheduler") -> None:
    """Parse a scheduler address (scheme, host and port) without connecting.

    Raises:
        RunError: a malformed address or an unknown scheme, with distributed's reason.
    """
    import warnings

    from distributed.comm.addressing import parse_address
    from distributed.comm.registry import get_backend

    try:
        scheme, loc = parse_address(address)
        if scheme == "inproc":
            raise ValueError("inproc:// names a scheduler inside one process, which ikbench cannot reach; "
                             f"use {' or '.join(s + '://host:port' for s in NETWORK_SCHEMES)}")
        with warnings.catch_warnings():  # a removed protocol (ucx://) warns, then raises its FutureWarning
            warnings.simplefilter("ignore")
            get_backend(scheme).get_address_host(loc)
    except (ValueError, TypeError) as e:
        raise RunError(f"bad Dask scheduler address {address!r} (from {source}): {' '.join(str(e).split())}") from None
    except Exception as e:  # noqa: BLE001 (a backend that is gone or broken: ucx:// without distributed-ucxx)
        raise RunError(f"bad Dask scheduler address {address!r} (from {source}): its protocol {scheme}:// cannot be "
                       f"used here ({_short(one_line(e))}); use "
                       f"{' or '.join(s + '://host:port' for s in NETWORK_SCHEMES)}") from None


def connect(distributed, address: str, source: str):
    """A Client of the scheduler at ``address``, within CONNECT_TIMEOUT whatever answers there.

    The connection is made in a thread of its own: a listener that accepts and never answers (or a
    service that is not a Dask scheduler) must not hold ikbench longer than a closed port does.

    Raises:
        RunError: in one line, for any failure (a closed port, no TLS configuration, a non-Dask service).
    """
    if address.startswith(("tls://", "wss://")):
        import dask

        tls = dask.config.get("distributed.comm.tls", {}) or {}
        if not (tls.get("ca-file") or (tls.get("client") or {}).get("cert")):
            raise RunError(f"cannot connect to the Dask scheduler at {address} (from {source}): "
                           f"{address.split(':')[0]}:// needs the TLS settings of dask's config "
                           f"(distributed.comm.tls: ca-file, client cert and key)")
    box: dict = {}
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.CRITICAL)  # its reports of the failure: ours is one line

    async def identity():
        from distributed.comm import connect as comm_connect

        comm = await comm_connect(address, timeout=CONNECT_TIMEOUT)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    def probe():  # is it a Dask scheduler? asked without a Client, which a broken peer leaves half-made
        import asyncio

        try:
            box["identity"] = asyncio.run(asyncio.wait_for(identity(), CONNECT_TIMEOUT))
        except BaseException as e:  # noqa: BLE001 (reported below, in one line)
            box["error"] = e

    t = threading.Thread(target=probe, name="ikbench-dask-probe", daemon=True)
    t.start()
    t.join(CONNECT_TIMEOUT + 0.5)
    hint = "; start one with: dask scheduler"
    ident = box.get("identity")
    try:
        if isinstance(ident, dict) and ident.get("type") == "Scheduler":
            try:
                return distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
            except (OSError, TimeoutError) as e:
                box["error"] = e
        elif ident is not None:
            box["error"] = ValueError(f"it says it is {str(ident)[:80]}")
    finally:
        log.setLevel(level)
    e = box.get("error")
    if e is None:
        raise RunError(f"no Dask scheduler answered at {address} (from {source}) within {CONNECT_TIMEOUT:g} s "
                       f"(something else listens there?){hint}")
    if isinstance(e, (OSError, TimeoutError)) and not isinstance(e, ConnectionResetError):
        why = ""
    elif isinstance(e, (MemoryError, OverflowError)):  # a frame length read from bytes that are no Dask message
        why = ": what answered is not a Dask scheduler (it sent no Dask message)"
    else:
        why = f": what answered is not a Dask scheduler ({_short(one_line(e))})"
    raise RunError(f"cannot reach a Dask scheduler at {address} (from {source}) within {CONNECT_TIMEOUT:g} s"
                   f"{why}{hint}")


# --- on a worker ---------------------------------------------------------------------------------

def dask_setup(worker) -> None:
    """The preload of our LocalCluster's workers, which share the terminal of the run:

    - Ctrl-C reaches every process of the terminal's group, and the parent alone handles it (it stops the run
      and the cluster); a worker would print a KeyboardInterrupt traceback.
    - The worker's own logs stay below CRITICAL for its whole life: ``silence_logs`` holds only until the
      worker starts to close, and a worker closed while its nanny restarts it logs its failed close at ERROR.
    - That close (distributed's ``Worker.close`` telling its nanny through a connection pool that is already
      closed, "ConnectionPool is closed") ends the worker as a clean close would; it no longer escapes to
      the worker process's top level, where multiprocessing prints it as a traceback on the terminal.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    close = worker.close

    async def close_closing(*args, **kwargs):
        try:
            return await close(*args, **kwargs)
        except RuntimeError as e:
            if str(e) != POOL_CLOSED:
                raise
            return None

    worker.close = close_closing


OUTPUT_MAX = 1 << 20  # [characters] of a solver's prints a chunk returns; beyond, they are cut with a mark


class _Captured:
    """What the solvers of one unit thread print, kept for the run directory's log (at most OUTPUT_MAX)."""

    def __init__(self):
        self.parts: list[str] = []
        self.size = 0
        self.cut = False

    def write(self, text: str) -> None:
        if self.size + len(text) > OUTPUT_MAX:
            text = text[:max(0, OUTPUT_MAX - self.size)]
            self.cut = True
        self.parts.append(text)
        self.size += len(text)

    def text(self) -> str:
        return "".join(self.parts) + ("\n[ikbench: more output of this chunk was cut]\n" if self.cut else "")


class _ThreadRouted:
    """sys.stdout or sys.stderr of a Dask worker process: what a unit thread writes is captured for the run's
    log (never the worker's, so never ikbench's, output); every other thread writes through as before."""

    def __init__(self, stream):
        self._stream = stream

    def __getattr__(self, name):
        return getattr(self._stream, name)

    def write(self, text):
        cap = _CAPTURE.get(threading.get_ident())
        if cap is None:
            return self._stream.write(text)
        cap.write(str(text))
        return len(text)

    def flush(self):
        if threading.get_ident() not in _CAPTURE:
            self._stream.flush()


_CAPTURE: dict[int, _Captured] = {}  # unit thread id -> its capture, in each worker process


def _route_output() -> None:
    """Install the thread-routed sys.stdout and sys.stderr in this worker process (once)."""
    import sys

    with _STATES_LOCK:
        for name in ("stdout", "stderr"):
            stream = getattr(sys, name)
            if not isinstance(stream, _ThreadRouted):
                setattr(sys, name, _ThreadRouted(stream))


_STATES: dict = {}  # (run key, thread id) -> (WorkerState, sessions seen), in each worker process
_STATES_LOCK = threading.Lock()


def _run_key(cfg_dict: dict, modules: list[str]) -> tuple[str, int]:
    return json.dumps([cfg_dict, modules], sort_keys=True), threading.get_ident()


def _state(cfg_dict: dict, modules: list[str], session: str) -> tuple[WorkerState, bool]:
    """This worker thread's state for the run (built on first use, dropping older runs' states), and
    whether ``session`` is new to it (its calibration is then reported)."""
    key = _run_key(cfg_dict, modules)
    with _STATES_LOCK:
        entry = _STATES.get(key)
    if entry is None:
        entry = (WorkerState(RunConfig.from_dict(cfg_dict), modules), set())
        with _STATES_LOCK:
            for k in [k for k in _STATES if k[1] == key[1]]:
                del _STATES[k]
            _STATES[key] = entry
    st, sessions = entry
    new = session not in sessions
    sessions.add(session)
    return st, new


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not on a Dask worker (called directly)
        return "local"


def run_chunk(cfg_dict: dict, modules: list[str], combo: tuple, indices: list[int], session: str = "") -> dict:
    """A Dask task: run one unit of trials on this worker with the runner's own code.

    The unit runs in a thread of its own while this task watches the solves: one that overruns
    the hard limit (timeout + max(grace, timeout), as in a local run) and ignores its deadline is
    abandoned; the task returns what was done, and the parent restarts this worker process.

    Args:
        cfg_dict: ``RunConfig.to_dict()`` of the run.
        modules: modules to import on the worker (plugins, the solvers' modules).
        combo: (index, robot, solver, suite) of the combination.
        indices: its trial indices to run.
        session: a token of the run session: the worker's calibration is returned with the first
            chunk of each session (a warm worker of an existing cluster keeps its state across runs).

    Returns:
        {"worker": name of this worker process and thread, "address": the worker's address,
        "calibration": a calibration floor [s] to record (the first of this worker, or a recalibration)
        or None, "call_floors": the call floors sampled after the unit, "rows": [messages.Row],
        "lost": [messages.Lost], "hung":
        (index, seconds) of an abandoned solve or None, "rest": indices not run because of it, "output": what
        the solvers printed (for the run directory's log)}.
    """
    _route_output()
    captured = _Captured()
    _CAPTURE[threading.get_ident()] = captured  # the plugins' imports and the calibration print here too
    try:
        st, new_session = _state(cfg_dict, modules, session)
    finally:
        del _CAPTURE[threading.get_ident()]
    floor_s = st.recalibrate_if_due()
    if new_session:
        floor_s = st.floor_s
    cfg = st.cfg
    msgs: queue.SimpleQueue = queue.SimpleQueue()
    end = object()

    def work():
        _CAPTURE[threading.get_ident()] = captured
        reported: set = set()

        def send(m):
            if isinstance(m, (msg.Row, msg.Lost)):
                reported.add(m.index)
            msgs.put(m)

        try:
            st.run_unit(Combo(*combo), indices, send, lambda: msgs.put(msg.Tick()))
        except BaseException as e:  # noqa: BLE001 (whatever ends the unit thread costs only its own trials)
            text = f"harness error: {one_line(e)}"
            for idx in indices:
                if idx not in reported:
                    msgs.put(msg.Lost(idx, text))
        finally:
            msgs.put(end)
            del _CAPTURE[threading.get_ident()]

    threading.Thread(target=work, name="ikbench-unit", daemon=True).start()
    rows, lost, hung, floors, notes = [], [], None, [], []
    watch = Watch()
    while True:
        try:
            m = msgs.get(timeout=0.05)
        except queue.Empty:
            if watch.overran(cfg.hard_limit):
                hung = (watch.current[0], watch.elapsed())
                with _STATES_LOCK:  # the abandoned thread keeps its objects; the next task builds anew
                    _STATES.pop(_run_key(cfg_dict, modules), None)
                break
            continue
        if m is end:
            break
        if isinstance(m, msg.Warming):
            watch.start(m.index, warming=True)
        elif isinstance(m, msg.Note):
            notes.append(m)
        elif isinstance(m, msg.Start):
            watch.start(m.index)
        elif isinstance(m, msg.Tick):
            watch.tick()
        elif isinstance(m, msg.Row):
            rows.append(m)
            watch.clear()
        elif isinstance(m, msg.Lost):
            lost.append(m)
        elif isinstance(m, msg.Floor):
            floors.append(m.seconds)
    done = {r.index for r in rows} | {x.index for x in lost} | ({hung[0]} if hung else set())
    address = _worker_address()
    return {"worker": f"{address} pid {os.getpid()} thread {threading.get_ident()}", "address": address,
            "calibration": floor_s, "call_floors": floors, "rows": rows, "lost": lost, "hung": hung, "notes": notes,
            "rest": [i for i in indices if i not in done], "output": captured.text()}


# --- in the parent ---------------------------------------------------------------------------------

class DaskExecutor:
    """Runs the units of a run on a Dask cluster (an :class:`harness.run.executors.base.Executor`).

    Connects (or starts the LocalCluster) on construction, so that a bad address fails before
    the run writes anything; :meth:`close` disconnects (and stops a LocalCluster it started).

    Raises:
        RunError: distributed is not installed, or the scheduler cannot be reached.
    """

    def __init__(self, cfg: RunConfig):
        self.cfg = cfg
        distributed = require()
        self.cluster = None
        self._config = None
        # The client logs a lost scheduler with tracebacks; the run reports it in one line itself.
        self._client_log = logging.getLogger("distributed.client")
        self._client_level = self._client_log.level
        self.address, self.source = scheduler_address(cfg)
        if self.address is None:
            import dask

            self._config = dask.config.set(LOCAL_CONFIG)  # restored by close()
            self._environ = worker_environ()  # restored by close()
            try:
                with sigint_held():
                    # Its scheduler and nannies log a worker that a solver killed (a closed stream, with a
                    # traceback) at ERROR; the run records that trial as an error row of its own.
                    self.cluster = distributed.LocalCluster(n_workers=cfg.workers, threads_per_worker=1,
                                                            processes=True, dashboard_address=":0",
                                                            silence_logs=logging.CRITICAL,
                                                            preload=[__name__])  # dask_setup, in every worker
                    self.client = distributed.Client(self.cluster, set_as_default=False)
            except BaseException:  # a failure, or the Ctrl-C held while the cluster started: close it, quietly
                with sigint_held():
                    self._client_log.setLevel(logging.CRITICAL)
                    try:
                        self.close()
                    except Exception:  # noqa: BLE001 (the interruption or the failure is what is reported)
                        pass
                raise
            self.address = self.cluster.scheduler_address
            self._client_log.setLevel(logging.CRITICAL)
            return
        check_address(self.address, self.source)
        self.client = connect(distributed, self.address, self.source)
        self._client_log.setLevel(logging.CRITICAL)
        self._wait_for_a_worker()

    def _wait_for_a_worker(self) -> None:
        """RunError (before anything is written) when no worker joins the scheduler within WORKER_WAIT: its
        tasks would wait for ever, without a line."""
        deadline = time.monotonic() + WORKER_WAIT
        while not self._has_workers():
            if time.monotonic() > deadline:
                self.close()
                raise RunError(f"the Dask scheduler at {self.address} (from {self.source}) has no workers (none "
                               f"joined within {WORKER_WAIT:g} s); start some with: dask worker {self.address}")
            time.sleep(0.2)

    def _has_workers(self) -> bool:
        """Whether the cluster has a worker now (a scheduler that cannot be asked counts as having one: its
        loss is reported by the tasks)."""
        if self.cluster is not None:
            return bool(self.cluster.scheduler_info.get("workers"))
        try:
            return bool(self.client.nthreads())
        except Exception:  # noqa: BLE001
            return True

    def close(self) -> None:
        """Disconnect, and stop the LocalCluster if this executor started it."""
        try:
            client, self.client = getattr(self, "client", None), None
            if client is not None:
                client.close()
        finally:
            try:
                if self.cluster is not None:
                    self.cluster.close()
                    self.cluster = None
            finally:
                if self._config is not None:
                    self._config.__exit__(None, None, None)
                    self._config = None
                if getattr(self, "_environ", None) is not None:
                    os.environ.clear()
                    os.environ.update(self._environ)
                    self._environ = None
                self._client_log.setLevel(self._client_level)

    def restart(self, address: str) -> str:
        """Restart the worker process at ``address`` (its nanny starts a fresh one); what was done, for the row."""
        try:
            status = self.client.restart_workers([address], raise_for_error=False).get(address)
        except Exception as e:  # noqa: BLE001 (a worker without a nanny, a scheduler that refuses)
            status = one_line(e)
        if status == "OK":
            return "worker killed and replaced"
        return f"abandoned on its worker, which could not be restarted ({status})"

    def threads(self) -> int:
        """Worker threads in the cluster now (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    def _completed(self, finished, s: Session):
        """The futures of ``finished`` as they complete; a RunError (with the resume command) when the cluster
        has had no worker while trials wait for WORKERLESS_LIMIT (our own LocalCluster) or
        EXTERNAL_WORKERLESS_LIMIT (a scheduler given by address, after a note), rather than a wait for ever."""
        since = None
        own = self.cluster is not None
        limit = WORKERLESS_LIMIT if own else EXTERNAL_WORKERLESS_LIMIT
        while not finished.is_empty():
            if finished.has_ready():
                yield from finished.next_batch(block=False)
                since = None
                continue
            with finished.thread_condition:  # notified as each future completes
                if not finished.has_ready():
                    finished.thread_condition.wait(0.5)
            if finished.has_ready():
                continue
            if self._has_workers():
                since = None
            elif since is None:
                since = time.monotonic()
                if not own:
                    s.note(f"workerless {since}", f"note: the Dask scheduler at {self.address} has no workers; the "
                                                  f"run waits up to {limit:g} s for one (dask worker {self.address})")
            elif time.monotonic() - since > limit:
                what = ("the Dask LocalCluster has had no worker for {:g} s (its worker processes die and are not "
                        "restarted)" if own else f"the Dask scheduler at {self.address} has had no worker for {{:g}} s")
                raise RunError(f"{what.format(limit)}; continue with: ikbench run --resume {s.meta_path.parent}")

    def run(self, s: Session) -> None:
        """Submit the units, journal the rows as tasks finish, retry what a dead worker lost."""
        from distributed import KilledWorker, as_completed

        cfg, units, meta = self.cfg, s.units, s.meta
        if not units:
            return
        nthreads = self.threads()
        if self.cluster is None:  # chunk for the cluster's threads, not for this machine's --workers
            units = units.recut(nthreads)
        cfg_dict = cfg.to_dict()
        session = meta.session
        dask_session = meta.dask_session({"session": session, "scheduler": self.address, "from": self.source,
                                          "threads": nthreads, "workers": {}})
        names: dict[str, int] = {}
        token = uuid.uuid4().hex
        finished = as_completed(loop=self.client.loop)
        pending: dict = {}  # future -> (combo, indices, attempts)
        limit = max(4, IN_FLIGHT_PER_THREAD * nthreads)

        def lost(why: str) -> RunError:
            return RunError(f"lost the Dask scheduler at {self.address} ({why}); once it is back, continue with: "
                            f"ikbench run --resume {s.meta_path.parent}")

        def submit(combo, indices, attempts=0):
            t_submit = time.monotonic()
            try:
                f = self.client.submit(run_chunk, cfg_dict, s.modules,
                                       (combo.index, combo.robot, combo.solver, combo.suite), list(indices), token,
                                       pure=False)
            except OSError as e:  # distributed's CommClosedError is one
                raise lost(one_line(e)) from None
            pending[f] = (combo, list(indices), attempts, t_submit)
            finished.add(f)

        def refill():
            while units and len(pending) < limit:
                submit(*units.popleft())

        refill()
        try:
            for f in self._completed(finished, s):
                combo, indices, attempts, t_submit = pending.pop(f)
                if f.status == "finished":
                    try:
                        res = f.result()
                    except OSError as e:
                        raise lost(one_line(e)) from None
                    for note in res.get("notes", ()):
                        s.note(note.key, note.text)
                    if res.get("output"):
                        s.solver_output(res["output"])
                    for r in res["rows"]:
                        s.add_row(combo, r.row, r.histories, r.frames)
                    for x in res["lost"]:
                        s.lost(combo, x.index, x.text, "error", 0.0)
                    if res["hung"] is not None:
                        idx, seconds = res["hung"]
                        note = self.restart(res["address"])
                        s.lost(combo, idx, f"solve overran --timeout {cfg.timeout:g} s and ignored its deadline; {note}",
                               "timeout", seconds)
                        if res["rest"]:
                            submit(combo, res["rest"])
                    for floor_s in res["call_floors"]:
                        s.floor(floor_s)
                    if res["calibration"] is not None:
                        wid = names.setdefault(res["worker"], len(names))
                        dask_session["workers"][str(wid)] = res["worker"]
                        s.calibrated(wid, res["calibration"])
                elif f.status in ("lost", "pending"):  # its result was lost with its worker before we had it
                    submit(combo, indices, attempts)
                elif f.status == "cancelled":
                    raise lost("the run's tasks were cancelled")
                else:
                    exc = f.exception()
                    if not isinstance(exc, KilledWorker):
                        raise RunError(f"a Dask worker could not run a chunk of trials ({one_line(exc)}); "
                                       f"do the workers have this ikbench ({versions().get('ikbench', '?')}) "
                                       f"installed? once fixed, continue with: ikbench run --resume "
                                       f"{s.meta_path.parent}")
                    if len(indices) > 1:  # find the trial that kills its workers: one task per trial
                        for idx in indices:
                            submit(combo, [idx])
                    elif attempts + 1 < SINGLE_ATTEMPTS:  # it may have been queued behind the culprit
                        submit(combo, indices, attempts + 1)
                    else:
                        s.lost(combo, indices[0], "worker process died while running this trial, "
                                                  "on every worker Dask retried it on",
                               time_s=time.monotonic() - t_submit)
                s.journal.flush()
                refill()
        finally:
            if pending:
                self.client.cancel(list(pending))
            s.save_meta()

