"""Nothing lost: a run killed or interrupted mid-way continues with --resume to the same trials.csv."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import faulty_solvers  # fault-slow (a 20 ms solve, so that a run lasts long enough to be killed)
from harness.run import journal
from harness import rundir

TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module", autouse=True)
def fault_solvers():
    """The test fault solvers, registered in this process for this module only."""
    faulty_solvers.install()
    yield
    faulty_solvers.uninstall()
ARGS = ["--robots", "planar2", "--solvers", "dls,fault-slow", "--suites", "reachable,trajectory", "--n", "8",
        "--seed", "3", "--no-progress"]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["IKBENCH_PLUGINS"] = "faulty_solvers"
    return env


def _start(out: Path, workers: int = 2) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "harness.cli", "run", *ARGS, "--workers", str(workers),
                             "--out", str(out)], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def _journal_rows(out: Path) -> int:
    d = out / journal.JOURNAL
    if not d.is_dir():
        return 0
    return sum(p.read_text().count("\n") for p in d.glob("*.trials.csv"))


def _wait_for_rows(p: subprocess.Popen, out: Path, rows: int, timeout: float = 90.0) -> None:
    t0 = time.monotonic()
    while _journal_rows(out) < rows:
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < timeout, "the run wrote no rows in time"
        time.sleep(0.05)


def _resume(out: Path, workers: int = 1) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.cli", "run", "--resume", str(out), "--workers",
                           str(workers), "--no-progress"], env=_env(), capture_output=True, text=True, timeout=300)


def _rows(path: Path, drop=rundir.TIME_COLUMNS):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    idx = {rows[0].index(c) for c in drop if c in rows[0]}
    return [[v for i, v in enumerate(r) if i not in idx] for r in rows]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same run, uninterrupted."""
    out = tmp_path_factory.mktemp("resume") / "reference"
    p = _start(out)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    return out


def _assert_same_run(out: Path, ref: Path) -> None:
    assert _rows(out / "trials.csv") == _rows(ref / "trials.csv")
    assert (out / "histories.csv").read_bytes() == (ref / "histories.csv").read_bytes()
    assert (out / "frames.csv").read_bytes() == (ref / "frames.csv").read_bytes()
    assert _rows(out / "summary.csv", rundir.SUMMARY_TIME_COLUMNS) == _rows(ref / "summary.csv",
                                                                           rundir.SUMMARY_TIME_COLUMNS)
    assert not (out / journal.JOURNAL).exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_gives_the_same_trials(tmp_path, reference):
    """SIGKILL to the whole run (parent and workers) mid-way: no result file is half-written, and --resume
    (with another worker count) finishes only the missing trials, ending with the uninterrupted trials.csv."""
    out = tmp_path / "killed"
    p = _start(out)
    _wait_for_rows(p, out, 6)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    done = _journal_rows(out)
    assert 6 <= done < 32
    assert not (out / "trials.csv").exists() and not (out / "summary.csv").exists()
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    r = _resume(out, workers=1)
    assert r.returncode == 0, r.stderr
    ran = int(r.stderr.rsplit("wrote ", 1)[1].split("(")[1].split()[0])
    assert ran == 32 - done  # only what was missing (a torn last line, if any, is rerun)
    _assert_same_run(out, reference)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete" and len(meta["sessions"]) == 2
    assert {w["session"] for w in meta["calibration"]["workers"]} == {0, 1}


@pytest.mark.slow
def test_ctrl_c_stops_with_exit_130_and_resume_completes(tmp_path, reference):
    """SIGINT: exit 130 with the resume command on stderr, run.json says interrupted; --resume completes it."""
    out = tmp_path / "interrupted"
    p = _start(out)
    _wait_for_rows(p, out, 4)
    os.kill(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert f"ikbench: interrupted; continue with: ikbench run --resume {out}" in err
    assert "Traceback" not in err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    r = _resume(out, workers=2)
    assert r.returncode == 0, r.stderr
    _assert_same_run(out, reference)


def test_resuming_a_complete_run_changes_nothing(reference):
    """--resume of a finished run: exit 0, 'already complete', files untouched."""
    before = {p.name: p.read_bytes() for p in reference.iterdir()}
    r = _resume(reference)
    assert r.returncode == 0, r.stderr
    assert f"run {reference} is already complete; nothing to do" in r.stderr
    assert {p.name: p.read_bytes() for p in reference.iterdir()} == before
