"""`ikbench verify DIR`: every verdict of a run re-checked from the target, start and answer it keeps."""

from __future__ import annotations

import csv
import shutil

import numpy as np
import pytest

import faulty_solvers  # test-late, registered by the fixture below
import robots
from harness import cli
from harness.rundir.io import vector_of
from harness.run import config, loop
from harness.task import suites


@pytest.fixture(scope="module", autouse=True)
def _test_solvers():
    faulty_solvers.install()
    yield
    faulty_solvers.uninstall()


def _run(out, **kw):
    base = dict(robots=("panda", "planar2"), solvers=("dls", "lm-fast", "pybullet"), suites=("reachable", "unreachable"),
                n=8, seed=4, workers=1, max_iters=100)
    base.update(kw)
    loop.run(config.RunConfig(**base), out, progress=False)
    return out


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("verify") / "run")


def _rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def _edit(src, dst, change):
    """A copy of run ``src`` at ``dst`` with ``change(header, rows)`` applied to its trials.csv."""
    shutil.copytree(src, dst)
    header, rows = _rows(dst / "trials.csv")
    change(header, rows)
    with open(dst / "trials.csv", "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows([header] + rows)
    return dst


def _verify(capsys, path):
    rc = cli.main(["verify", str(path)])
    return (rc, *capsys.readouterr())


def test_a_fresh_run_verifies(fresh, capsys):
    """Every row of a fresh run agrees with its stored answer, by MuJoCo FK and (installed) pinocchio's."""
    rc, out, err = _verify(capsys, fresh)
    assert (rc, err) == (0, ""), out
    assert "every verdict agrees with its answer" in out
    assert "rows re-checked from their target, start and answer" in out


def test_the_stored_answer_is_the_trial_and_its_verdict(fresh):
    """target and q_start are the trial's own (what the suite draws for its seed, free of collisions); q_answer
    gives the recorded errors by FK."""
    header, rows = _rows(fresh / "trials.csv")
    robot = robots.load("panda")
    kin = robot.kinematics()
    seen = 0
    for r in rows:
        v = dict(zip(header, r))
        if v["robot"] != "panda" or v["q_answer"] == "":
            continue
        t = suites.trial(v["suite"], robot, int(v["trial"]), 4, "random", robot.collision_model())  # drawn free
        assert np.array_equal(vector_of(v["q_start"]), t.q0)
        assert np.array_equal(vector_of(v["target"]), np.concatenate((t.target.p, t.target.R.ravel())))
        p, _ = kin.fk(vector_of(v["q_answer"]))
        assert np.linalg.norm(p - t.target.p) == pytest.approx(float(v["pos_err"]), abs=1e-12)
        seen += 1
    assert seen >= 30


def test_an_edited_success_is_caught_and_named(fresh, tmp_path, capsys):
    """One failed row edited to claim a success its answer does not have: exit 1, that row named."""
    picked = {}

    def claim(header, rows):
        for i, r in enumerate(rows):
            v = dict(zip(header, r))
            if v["suite"] == "unreachable" and v["solver"] == "dls" and v["robot"] == "panda":
                r[header.index("success")] = r[header.index("pose_ok")] = "1"
                picked.update(line=i + 2, trial=v["trial"])
                return

    d = _edit(fresh, tmp_path / "edited", claim)
    rc, out, _ = _verify(capsys, d)
    assert rc == 1
    assert f"line {picked['line']} (panda dls unreachable trial {picked['trial']}): success=1 but the answer gives 0" \
        in out
    assert "rows disagree with their answer" in out


def test_an_edited_error_or_answer_is_caught(fresh, tmp_path, capsys):
    """A recorded pos_err that is not its answer's, or an answer moved after the fact: exit 1."""
    def shrink(header, rows):
        i = next(i for i, r in enumerate(rows) if r[header.index("q_answer")] and r[header.index("robot")] == "panda")
        rows[i][header.index("pos_err")] = repr(float(rows[i][header.index("pos_err")]) * 0.5)

    rc, out, _ = _verify(capsys, _edit(fresh, tmp_path / "err", shrink))
    assert rc == 1 and "pos_err=" in out and "but the answer gives" in out

    def nudge(header, rows):
        c = header.index("q_answer")
        i = next(i for i, r in enumerate(rows) if r[c] and r[header.index("success")] == "1")
        q = vector_of(rows[i][c])
        q[1] += 0.05
        rows[i][c] = " ".join(map(repr, q.tolist()))

    rc, out, _ = _verify(capsys, _edit(fresh, tmp_path / "nudge", nudge))
    assert rc == 1 and "success=1 but the answer gives 0" in out


def test_a_trajectory_is_verified_frame_by_frame(tmp_path, capsys):
    """The trajectory suite keeps every frame's target and answer; verify re-checks each, and catches an
    edited frame."""
    out = _run(tmp_path / "traj", robots=("ur5e",), solvers=("lm-fast",), suites=("trajectory",), n=2)
    rc, text, _ = _verify(capsys, out)
    assert rc == 0 and "trajectory" in text
    header, rows = _rows(out / "trials.csv")
    frames = len(vector_of(rows[0][header.index("target")])) // 12
    assert frames > 1 and len(vector_of(rows[0][header.index("q_answer")])) == 6 * frames

    def last_frame(header, rows):
        c = header.index("q_answer")
        q = vector_of(rows[0][c])
        q[-3] += 0.2
        rows[0][c] = " ".join(map(repr, q.tolist()))

    rc, text, _ = _verify(capsys, _edit(out, tmp_path / "traj-edited", last_frame))
    assert rc == 1 and "trial 0" in text


def test_the_time_protocol_budget_is_part_of_the_verdict(tmp_path, capsys):
    """Under --protocol time, an answer from a call past the budget is over_budget, never a success; a row
    edited to claim one is caught."""
    out = _run(tmp_path / "time", robots=("planar2",), solvers=("test-late",), suites=("reachable",),
               protocol="time", budget_ms=0.5, n=6)
    header, rows = _rows(out / "trials.csv")
    over = [r for r in rows if r[header.index("status")] == "over_budget"]
    assert over and all(r[header.index("success")] == "0" and r[header.index("pose_ok")] == "1" for r in over)
    assert all(float(r[header.index("time_s")]) > 0.5e-3 for r in over)
    assert _verify(capsys, out)[0] == 0

    def claim(header, rows):
        r = next(r for r in rows if r[header.index("status")] == "over_budget")
        r[header.index("success")] = "1"

    rc, text, _ = _verify(capsys, _edit(out, tmp_path / "time-edited", claim))
    assert rc == 1 and "past the 0.5 ms budget" in text


@pytest.mark.slow
def test_a_library_without_an_answer_leaves_the_answer_empty(tmp_path, capsys):
    """rtb-lm keeps no iterate when it fails: its failed rows have no answer and no errors, and verify
    accepts them as failures only."""
    pytest.importorskip("roboticstoolbox")
    out = _run(tmp_path / "rtb", robots=("panda",), solvers=("rtb-lm",), suites=("unreachable",), n=3)
    header, rows = _rows(out / "trials.csv")
    for r in rows:
        v = dict(zip(header, r))
        assert (v["success"], v["q_answer"], v["pos_err"], v["rot_err"]) == ("0", "", "", "")
        assert v["error"].startswith("ik_LM failed")
    assert _verify(capsys, out)[0] == 0

    def claim(header, rows):
        rows[0][header.index("success")] = "1"

    rc, text, _ = _verify(capsys, _edit(out, tmp_path / "rtb-edited", claim))
    assert rc == 1 and "without an answer" in text


def test_not_a_run_or_a_changed_model_exits_2(tmp_path, capsys):
    """A directory that is not a finished run, or whose model file changed since: one line, exit 2."""
    (tmp_path / "empty").mkdir()
    rc, out, err = _verify(capsys, tmp_path / "empty")
    assert rc == 2 and out == "" and err.startswith("ikbench: error: not a run directory:")
    arm = tmp_path / "arm.xml"
    shutil.copy(robots.load("planar2").path, arm)
    run = _run(tmp_path / "own", robots=(f"{arm}:ee",), solvers=("dls",), suites=("reachable",), n=2)
    assert _verify(capsys, run)[0] == 0
    arm.write_text(arm.read_text() + "\n<!-- edited -->\n")
    rc, out, err = _verify(capsys, run)
    assert rc == 2 and "changed since the run" in err and err.count("\n") == 1


def test_sim_rows_are_checked_for_their_status_misses_and_command_errors(tmp_path, capsys):
    """A sim-path run verifies; edited to claim a success for an unstable episode, another deadline count, or
    another command error than its periods in frames.csv, it fails naming each."""
    out = _run(tmp_path / "sim", robots=("planar2",), solvers=("dls",), suites=("sim-path", "sim-reach"), n=2,
               sim="kinematic", realtime=False)
    rc, text, _ = _verify(capsys, out)
    assert rc == 0 and "sim-path (tracking errors of frames.csv)" in text

    def tamper(header, rows):
        col = header.index
        path = next(r for r in rows if r[col("suite")] == "sim-path")
        path[col("deadline_misses")] = "3"
        path[col("track_err_cmd_max")] = repr(float(path[col("track_err_cmd_max")]) * 2)
        reach = next(r for r in rows if r[col("suite")] == "sim-reach" and r[col("success")] == "1")
        reach[col("status")] = "unstable"

    rc, text, _ = _verify(capsys, _edit(out, tmp_path / "edited", tamper))
    assert rc == 1
    assert "deadline_misses=3 but frames.csv has 0 missed periods" in text
    assert "track_err_cmd_max=" in text and "but the largest command error of frames.csv is" in text
    assert "success=1 but the simulation became unstable (status unstable)" in text
