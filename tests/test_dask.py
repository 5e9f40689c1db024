"""--executor dask: the same trials as a local run, nothing lost when a worker dies, clear errors.

Skipped when dask.distributed (the ``distributed`` extra) is not installed; the message for a
missing distributed is tested by hiding the module.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

distributed = pytest.importorskip("distributed", reason="dask.distributed not installed (pip install "
                                                        "'ikbench[distributed]')")

import dask  # noqa: E402

import faulty_solvers  # noqa: E402,F401  (fault-slow, fault-die; the workers import it by module name)
from harness import cli  # noqa: E402
from harness.run import config, journal, loop  # noqa: E402
from harness import rundir  # noqa: E402
from harness.run.executors import dask as dask_exec  # noqa: E402
from harness.task import suites  # noqa: E402
from robots.errors import RunError  # noqa: E402

pytestmark = pytest.mark.slow  # Dask clusters start in each test

ARGS = dict(robots=("planar2",), solvers=("dls", "fault-slow"), suites=("reachable", "trajectory"), n=8, seed=3,
            max_iters=100)


@pytest.fixture(scope="module", autouse=True)
def fault_solvers():
    """The test fault solvers, registered in this process for this module only (see tests/faulty_solvers.py)."""
    faulty_solvers.install()
    yield
    faulty_solvers.uninstall()


def _rows(path, drop=rundir.TIME_COLUMNS):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    idx = {rows[0].index(c) for c in drop if c in rows[0]}
    return [[v for i, v in enumerate(r) if i not in idx] for r in rows]


def _trials_by_solver(out) -> dict[str, dict[int, dict]]:
    """trials.csv of the run in ``out`` as {solver: {trial index: row}}."""
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    by: dict[str, dict[int, dict]] = {}
    for r in rows:
        by.setdefault(r["solver"], {})[int(r["trial"])] = r
    return by


def _assert_same_trials(out, ref):
    assert _rows(out / "trials.csv") == _rows(ref / "trials.csv")
    assert (out / "histories.csv").read_bytes() == (ref / "histories.csv").read_bytes()
    assert (out / "frames.csv").read_bytes() == (ref / "frames.csv").read_bytes()
    assert not (out / journal.JOURNAL).exists()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The run on the local executor, 2 worker processes."""
    out = tmp_path_factory.mktemp("dask") / "local"
    loop.run(config.RunConfig(**ARGS, workers=2), out, progress=False)
    return out


@pytest.fixture(scope="module")
def cluster():
    """An existing cluster: a LocalCluster of 2 worker processes (one thread each, one task each at a time);
    a task may lose one worker and be rescheduled, a second loss is KilledWorker."""
    with dask.config.set(dict(dask_exec.LOCAL_CONFIG, **{"distributed.scheduler.allowed-failures": 1})):
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                     silence_logs=logging.ERROR)
    client = distributed.Client(c, set_as_default=False)
    try:
        yield c, client
    finally:
        client.close()
        c.close()


def test_dask_local_cluster_gives_the_local_trials(reference, tmp_path, capsys):
    """`ikbench run --executor dask --workers 2` (its own LocalCluster): trials.csv identical to the local
    executor's apart from the time columns, same histories and frames, calibrations in run.json."""
    out = tmp_path / "dask"
    rc = cli.main(["run", "--robots", "planar2", "--solvers", "dls,fault-slow", "--suites", "reachable,trajectory",
                   "--n", "8", "--seed", "3", "--max-iters", "100", "--workers", "2", "--executor", "dask",
                   "--out", str(out), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    _assert_same_trials(out, reference)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete" and meta["args"]["executor"] == "dask"
    session = meta["dask"]["sessions"][0]
    assert session["from"] == "LocalCluster" and session["threads"] == 2
    cal = meta["calibration"]["workers"]
    assert 1 <= len(cal) <= 2 and all(w["first_s"] > 0 for w in cal)
    assert {str(w["worker"]) for w in cal} == set(session["workers"])
    medians = [m for w in cal for m in w["floors_s"]]
    with open(out / "trials.csv", newline="") as f:
        ratios = [float(r["time_s"]) / float(r["time_norm"]) for r in csv.DictReader(f)]
    assert all(min(abs(q / m - 1) for m in medians) < 1e-9 for q in ratios)  # time_norm uses a recorded calibration


def test_a_worker_killed_mid_run_loses_no_trials(cluster, reference, tmp_path, monkeypatch):
    """SIGKILL to a worker process of a running cluster (address from $DASK_SCHEDULER_ADDRESS) while it runs a
    chunk: the chunk is run again elsewhere and the run ends with every trial, the local trials.csv."""
    c, client = cluster
    monkeypatch.setenv(dask_exec.ADDRESS_ENV, c.scheduler_address)
    out = tmp_path / "killed"
    killed = {}

    def killer():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            d = out / journal.JOURNAL
            done = sum(p.read_text().count("\n") for p in d.glob("*.trials.csv")) if d.is_dir() else 0
            busy = [a for a, keys in client.processing().items() if keys]
            if done >= 4 and busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.update(pid=pid, done=done)
                return
            time.sleep(0.02)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    loop.run(config.RunConfig(**ARGS, workers=2, executor="dask"), out, progress=False)
    t.join(5)
    assert killed, "no worker was killed while the run was going on"
    assert killed["done"] < 32  # mid-run
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)
    _assert_same_trials(out, reference)
    meta = json.loads((out / "run.json").read_text())
    assert meta["dask"]["sessions"][0]["from"] == "$DASK_SCHEDULER_ADDRESS"
    assert meta["dask"]["sessions"][0]["scheduler"] == c.scheduler_address


def test_a_trial_that_kills_every_worker_is_an_error_row(cluster, tmp_path):
    """fault-die kills its worker on trial 5 wherever it runs: after Dask gives up on its chunk, the chunk is
    split, that trial alone is recorded as an error, the others equal dls's rows, and the run finishes."""
    c, _ = cluster
    cfg = config.RunConfig(robots=("planar2",), solvers=("dls", "fault-die"), suites=("reachable",), n=8, seed=1,
                           workers=2, executor="dask", scheduler=c.scheduler_address,
                           protocol="single")  # one search: the fault hits the trial its seed selects

    out = tmp_path / "die"
    loop.run(cfg, out, progress=False)
    by = _trials_by_solver(out)
    die, dls = by["fault-die"], by["dls"]
    assert sorted(die) == list(range(8))
    assert die[5]["status"] == "error"
    assert die[5]["error"] == "worker process died while running this trial, on every worker Dask retried it on"
    keep = [k for k in rundir.TRIAL_COLUMNS if k not in rundir.TIME_COLUMNS + ("solver",)]
    for i in set(range(8)) - {5}:
        assert {k: die[i][k] for k in keep} == {k: dls[i][k] for k in keep}


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address, message", [
    ("tcp://127.0.0.1:{port}", "cannot reach a Dask scheduler at tcp://127.0.0.1:{port} (from --scheduler) within "
                               "3 s; start one with: dask scheduler"),
    ("tcp://127.0.0.1", "bad Dask scheduler address 'tcp://127.0.0.1' (from --scheduler): missing port number in "
                        "address '127.0.0.1'"),
])
def test_bad_scheduler_address_exits_2_with_one_line_and_writes_nothing(address, message, tmp_path, capsys):
    """An unreachable or malformed --scheduler: exit 2, one line on stderr, no output directory."""
    port = _closed_port()
    out = tmp_path / "out"
    t0 = time.monotonic()
    rc = cli.main(["run", "--robots", "planar2", "--solvers", "dls", "--n", "2", "--executor", "dask",
                   "--scheduler", address.format(port=port), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err == f"ikbench: error: {message.format(port=port)}\n"
    assert not out.exists()
    assert time.monotonic() - t0 < dask_exec.CONNECT_TIMEOUT + 10


def test_missing_distributed_names_the_extra(monkeypatch, tmp_path, capsys):
    """Without dask.distributed, --executor dask is one line naming pip install 'ikbench[distributed]'."""
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    message = "--executor dask needs dask.distributed, which is not installed: pip install 'ikbench[distributed]'"
    with pytest.raises(RunError) as e:
        dask_exec.DaskExecutor(config.RunConfig(**ARGS, executor="dask"))
    assert str(e.value) == message
    out = tmp_path / "out"
    rc = cli.main(["run", "--robots", "planar2", "--solvers", "dls", "--n", "2", "--executor", "dask",
                   "--out", str(out)])
    assert (rc, capsys.readouterr().err) == (2, f"ikbench: error: {message}\n")
    assert not out.exists()


@pytest.mark.parametrize("start, resume", [("dask", []), ("local", ["--executor", "dask", "--workers", "2"])],
                         ids=["dask-then-dask", "local-then-dask"])
def test_ctrl_c_then_resume_on_dask_gives_the_local_trials(start, resume, reference, tmp_path):
    """SIGINT mid-run (on Dask, or locally): exit 130, run.json interrupted; `--resume` on Dask (from run.json, or
    moved there with --executor dask) runs only the missing trials and ends with the local trials.csv."""
    tests = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (tests, os.environ.get("PYTHONPATH", "")) if p),
               IKBENCH_PLUGINS="faulty_solvers")
    out = tmp_path / "interrupted"
    p = subprocess.Popen([sys.executable, "-m", "harness.cli", "run", "--robots", "planar2", "--solvers",
                          "dls,fault-slow", "--suites", "reachable,trajectory", "--n", "8", "--seed", "3",
                          "--max-iters", "100", "--workers", "2", "--executor", start, "--out", str(out),
                          "--no-progress"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    jdir = out / journal.JOURNAL
    t0 = time.monotonic()
    while not (jdir.is_dir() and sum(q.read_text().count("\n") for q in jdir.glob("*.trials.csv")) >= 4):
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 90, "the run wrote no rows in time"
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert f"ikbench: interrupted; continue with: ikbench run --resume {out}" in err
    assert "Traceback" not in err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    done = sum(q.read_text().count("\n") for q in jdir.glob("*.trials.csv"))
    assert done < 32
    r = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--resume", str(out), *resume, "--no-progress"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"({32 - done} trials in " in r.stderr
    _assert_same_trials(out, reference)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete"
    assert [s["session"] for s in meta["dask"]["sessions"]] == ([0, 1] if start == "dask" else [1])
    assert {w["session"] for w in meta["calibration"]["workers"]} == {0, 1}


def test_a_solve_that_ignores_its_deadline_costs_only_its_trial(cluster, tmp_path):
    """fault-hang sleeps an hour on seeds divisible by 3: past timeout + grace the trial is recorded as a timeout,
    the worker restarted, the rest of its chunk run elsewhere; the others equal dls's rows."""
    c, _ = cluster
    seed = next(s for s in range(100) if 0 < sum(suites.trial_seed(s, "planar2", "reachable", i) % 3 == 0
                                                 for i in range(6)) <= 2)
    cfg = config.RunConfig(robots=("planar2",), solvers=("dls", "fault-hang"), suites=("reachable",), n=6, seed=seed,
                           workers=2, timeout=0.3, executor="dask", scheduler=c.scheduler_address)
    out = tmp_path / "hang"
    loop.run(cfg, out, progress=False)
    by = _trials_by_solver(out)
    hang, dls = by["fault-hang"], by["dls"]
    assert sorted(hang) == list(range(6))
    keep = [k for k in rundir.TRIAL_COLUMNS if k not in rundir.TIME_COLUMNS + ("solver",)]
    for i, r in hang.items():
        if int(r["seed"]) % 3 == 0:
            assert (r["status"], r["error"]) == ("timeout", "solve overran --timeout 0.3 s and ignored its deadline; "
                                                            "worker killed and replaced")
            assert float(r["time_s"]) >= 1.3
        else:
            assert {k: r[k] for k in keep} == {k: dls[i][k] for k in keep}


def test_own_cluster_preload_quiets_a_worker_closed_while_its_nanny_restarts_it():
    """The preload of ikbench's own LocalCluster: the worker's close that fails with distributed's "ConnectionPool
    is closed" (its nanny restarting it) returns as a clean close instead of reaching the process's top level,
    any other failure of close still raises, and the worker's distributed logs stay below CRITICAL."""
    import asyncio

    class Worker:
        def __init__(self, error):
            self.error, self.closed = error, 0

        async def close(self, reason=""):
            self.closed += 1
            if self.error is not None:
                raise self.error

    root = logging.getLogger("distributed")
    level, sigint = root.level, signal.getsignal(signal.SIGINT)  # the preload ignores Ctrl-C in its process
    try:
        quiet = Worker(RuntimeError(dask_exec.POOL_CLOSED))
        dask_exec.dask_setup(quiet)
        assert asyncio.run(quiet.close(reason="nanny-close")) is None and quiet.closed == 1
        assert not logging.getLogger("distributed.utils").isEnabledFor(logging.ERROR)
        for error in (RuntimeError("something else"), OSError("a real failure")):
            loud = Worker(error)
            dask_exec.dask_setup(loud)
            with pytest.raises(type(error), match=str(error)):
                asyncio.run(loud.close())
        plain = Worker(None)
        dask_exec.dask_setup(plain)
        assert asyncio.run(plain.close()) is None and plain.closed == 1
    finally:
        root.setLevel(level)
        signal.signal(signal.SIGINT, sigint)
