"""The simulation suites: paths, episodes of the reach env driven by solvers, and what they measure."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import robots
import solvers
from harness.task import paths, suites
from harness.task.env import ReachEnv
from harness.task.episode import run_episode
from harness.task.physics import CONTROL_DT


def _episode(robot, suite, index, solver, mode="dynamic", seed=0):
    r = robots.load(robot)
    trial = suites.trial(suite, r, index, seed)
    env = ReachEnv(r, suite, mode=mode, max_steps=paths.SIM_REACH_STEPS if suite == "sim-reach" else None)
    return trial, run_episode(env, solvers.make(solver), options={"trial": trial}, detail=True)


@pytest.mark.parametrize("robot", ["ur5e", "panda", "iiwa7", "planar2"])
@pytest.mark.parametrize("index", range(4))
def test_sim_path_starts_on_its_path_and_moves_at_the_stated_speed(robot, index):
    """Frame 0 is the FK of the start q; consecutive frames are at most the peak speed apart."""
    r = robots.load(robot)
    kin = r.kinematics()
    trial = suites.trial("sim-path", r, index, 0)
    assert trial.kind.startswith(paths.PATH_SHAPES[index])
    p0, _ = kin.fk(trial.q0)
    np.testing.assert_allclose(trial.targets[0].p, p0, atol=1e-12)
    reach = suites.constants(r)["reach"]
    speed = min(paths.PATH_SPEED * reach, paths.PATH_SPEED_MAX)
    steps = np.linalg.norm(np.diff([t.p for t in trial.targets], axis=0), axis=1) / CONTROL_DT
    assert steps.max() <= speed * 1.01
    assert steps.max() >= 0.5 * speed


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
@pytest.mark.parametrize("index", range(4))
def test_a_path_far_from_singularities_has_no_flips_and_a_bounded_demand(mode, index):
    """dls on every sim-path shape of the UR5e: tracked inside the band, no flips, the demand below the
    velocity limits, no velocity-limit hits."""
    _, ep = _episode("ur5e", "sim-path", index, "dls", mode)
    m = ep.metrics()
    assert ep.success and ep.status == "tracked", (ep.status, m)
    assert m["flips"] == 0
    assert m["qd_demand_peak"] < 1.0 and m["vel_limit_hits"] == 0
    assert m["track_err_max"] <= paths.TRACK_BAND[0]
    assert min(ep.manipulability) > 0.5 * 10 * suites.constants(robots.load("ur5e"))["singular_threshold"]


def test_the_ur5e_wrist_crossing_passes_the_wrist_singularity():
    """Trial 0 of sim-singular on the UR5e crosses q5 = 0 with the other joints clear of their singular values."""
    trial = suites.trial("sim-singular", robots.load("ur5e"), 0, 0)
    assert trial.kind == "wrist"
    q0 = trial.q0
    assert abs(q0[4] + paths.SINGULAR_DELTA) < 1e-12
    assert abs(q0[2]) >= paths.SINGULAR_MARGIN


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_pinv_demands_more_than_the_velocity_limit_through_the_ur5e_wrist_singularity(mode):
    """Through the wrist singularity pinv asks for joint speeds above the limit (and is rate-limited);
    dls's demand stays below it."""
    _, pinv = _episode("ur5e", "sim-singular", 0, "pinv", mode)
    _, dls = _episode("ur5e", "sim-singular", 0, "dls", mode)
    assert pinv.metrics()["qd_demand_peak"] > 1.0
    assert pinv.metrics()["vel_limit_hits"] >= 1 or pinv.status == "singular"
    assert dls.metrics()["qd_demand_peak"] < 1.0
    assert pinv.metrics()["qd_demand_peak"] > 10 * dls.metrics()["qd_demand_peak"]


def test_dls_tracks_worse_near_the_ur5e_wrist_singularity_than_far_from_it():
    """dls bounds the joint speed by giving up accuracy: its tracking error where the manipulability is
    low is larger than on the rest of the path."""
    _, ep = _episode("ur5e", "sim-singular", 0, "dls", "kinematic")
    m = np.array(ep.manipulability[1:])
    err = np.array(ep.track_pos)
    near = m < 0.1 * np.median(m)
    assert near.any() and (~near).any()
    assert err[near].max() > 3 * np.median(err[~near])


def test_the_applied_joint_speed_never_exceeds_the_limit_in_kinematic_mode():
    _, ep = _episode("ur5e", "sim-singular", 0, "pinv", "kinematic")
    assert max(ep.qd) <= 1.0 + 1e-9


def test_sim_reach_reaches_a_target_in_closed_loop():
    _, ep = _episode("panda", "sim-reach", 1, "dls", "dynamic", seed=0)
    assert ep.steps <= paths.SIM_REACH_STEPS
    m = ep.metrics()
    assert m["track_err_max"] is None and m["flips"] is None  # not for a reach
    if ep.success:
        assert ep.pos_err <= 1e-4 and ep.status == "converged"
    else:
        assert ep.status in ("max_steps", "singular")


def test_a_robot_without_known_singularities_gets_a_numerical_crossing():
    """For an arm outside the table (scara), the crossing is a boundary touch found numerically, and the
    manipulability minimum along it is reported in the trial's kind."""
    r = robots.load("scara")
    trial = suites.trial("sim-singular", r, 0, 0)
    assert trial.kind.startswith("boundary (numerical: min manipulability")
    kin = r.kinematics()
    p0, _ = kin.fk(trial.q0)
    np.testing.assert_allclose(trial.targets[0].p, p0, atol=1e-12)


@pytest.mark.parametrize("suite", suites.SIM_SUITES)
@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_check_env_passes_for_the_sim_suites(suite, mode):
    env = ReachEnv("ur5e", suite, mode=mode)
    check_env(env, skip_render_check=True)
    env.close()


def test_a_timed_path_terminates_after_its_last_frame():
    """Each step advances the frame; the episode terminates after the period that aimed at the last one."""
    r = robots.load("planar2")
    trial = suites.trial("sim-path", r, 0, 0)
    env = ReachEnv(r, "sim-path", mode="kinematic", max_steps=None)
    obs, info = env.reset(options={"trial": trial})
    assert env.frame == 1
    steps, terminated = 0, False
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(np.zeros(r.dof))
        steps += 1
        assert not truncated
    assert steps == len(trial.targets) - 1
    assert not info["success"]  # holding still leaves the band


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True, timeout=600,
                          env=env)


def test_ikbench_run_writes_the_episode_columns_and_frames(tmp_path):
    out = tmp_path / "sim"
    r = _cli("run", "--robots", "ur5e", "--solvers", "pinv,dls", "--suites", "reachable,sim-singular",
             "--n", "2", "--sim-n", "3", "--sim", "kinematic", "--out", str(out), "--no-progress", "--workers", "1")
    assert r.returncode == 0, r.stderr
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    sim = [x for x in rows if x["suite"] == "sim-singular"]
    point = [x for x in rows if x["suite"] == "reachable"]
    assert len(sim) == 6 and len(point) == 4
    assert all(x["steps"] and x["qd_demand_peak"] and x["step_time_p50_s"] for x in sim)
    assert all(x["steps"] == "" and x["flips"] == "" for x in point)
    wrist = {x["solver"]: float(x["qd_demand_peak"]) for x in sim if x["trial"] == "0"}
    assert wrist["pinv"] > 1.0 > wrist["dls"]
    with open(out / "frames.csv", newline="") as f:
        frames = [x for x in csv.DictReader(f) if x["suite"] == "sim-singular"]
    assert {x["trial"] for x in frames} == {"0", "1", "2"}
    assert all(x["qd_demand"] and x["t_s"] for x in frames)
    meta = json.loads((out / "run.json").read_text())
    assert meta["protocol"]["sim"]["mode"] == "kinematic" and meta["protocol"]["sim"]["episodes"] == 3
    with open(out / "summary.csv", newline="") as f:
        summ = {(x["solver"], x["suite"]): x for x in csv.DictReader(f)}
    assert summ[("pinv", "sim-singular")]["qd_demand_peak_p95"] != ""
    assert summ[("dls", "reachable")]["qd_demand_peak_p95"] == ""
    rep = _cli("report", str(out))
    assert rep.returncode == 0 and "demand/vmax" in rep.stdout


def test_a_bad_sim_mode_is_one_line_and_exit_2(tmp_path):
    r = _cli("run", "--suites", "sim-path", "--sim", "physical", "--out", str(tmp_path / "x"))
    assert r.returncode == 2
    assert "invalid choice: 'physical'" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_killed_sim_run_resumes_to_the_same_episodes(tmp_path):
    """SIGKILL mid-run, then --resume: the journal's sim rows are accepted as they are (their statuses and
    a path's success inside the band), and the result equals the uninterrupted run apart from the times."""
    import os
    import signal
    import time

    from harness import rundir
    from harness.run import journal

    # --no-realtime: in real time an episode depends on the measured compute times, like the time columns
    args = ["run", "--robots", "ur5e", "--solvers", "dls,lm", "--suites", "sim-path,sim-singular", "--sim-n", "24",
            "--workers", "2", "--no-progress", "--no-realtime"]
    ref = tmp_path / "ref"
    assert _cli(*args, "--out", str(ref)).returncode == 0
    out = tmp_path / "killed"
    p = subprocess.Popen([sys.executable, "-m", "harness.cli", *args, "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.monotonic()
    while sum(f.read_text().count("\n") for f in (out / journal.JOURNAL).glob("*.trials.csv")) < 8 \
            if (out / journal.JOURNAL).is_dir() else True:
        assert p.poll() is None and time.monotonic() - t0 < 120
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    done = sum(f.read_text().count("\n") for f in (out / journal.JOURNAL).glob("*.trials.csv"))
    r = _cli("run", "--resume", str(out), "--workers", "1", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "dropped" not in r.stderr
    ran = int(r.stderr.rsplit("wrote ", 1)[1].split("(")[1].split()[0])
    assert ran == 96 - done

    def table(d):
        with open(d / "trials.csv", newline="") as f:
            rows = list(csv.reader(f))
        drop = {rows[0].index(c) for c in rundir.TIME_COLUMNS}
        return [[v for i, v in enumerate(r) if i not in drop] for r in rows]

    assert table(out) == table(ref)
