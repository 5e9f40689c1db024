"""The closed loop in real time: the control rate, the solver's compute time as latency, missed deadlines;
flips as executed events; the commands' tracking error beside the arm's."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time

import numpy as np
import pytest

import robots
import solvers
from harness.task import paths, suites
from harness.task.env import ReachEnv
from harness.task.episode import Episode, run_episode
from harness.task.physics import ArmPhysics
from solvers.jacobian import DLS


class SleepyDLS(DLS):
    """DLS whose step sleeps ``nap`` seconds first: a solver slower than a 20 Hz control period."""

    name = "test-sleepy-dls"

    def __init__(self, nap=0.06, **params):
        super().__init__(**params)
        self.nap = nap

    def step(self, J, e, q):
        time.sleep(self.nap)
        return super().step(J, e, q)


def _path_episode(robot, solver, *, mode="kinematic", realtime=True, hz=20.0, index=0):
    r = robots.load(robot)
    trial = suites.trial("sim-path", r, index, 0)
    env = ReachEnv(r, "sim-path", mode=mode, max_steps=None, control_hz=hz)
    return run_episode(env, solver, options={"trial": trial}, detail=True, realtime=realtime)


def test_a_command_late_in_its_period_moves_the_arm_only_for_the_rest_of_it():
    """Kinematic mode, latency L of a period T: the ramp starts at L, so the arm covers (T - L) / T of the step
    by the end of the period and the rest in the next, where the previous command goes on."""
    r = robots.load("planar2")
    ph = ArmPhysics(r, "kinematic")
    ph.reset(np.zeros(2))
    dq = np.array([0.1, -0.05])
    ph.advance(dq, latency=0.25 * ph.dt)
    np.testing.assert_allclose(ph.q, 0.75 * dq, atol=1e-15)
    ph.advance(np.zeros(2), latency=ph.dt)  # the next period's command misses: the first one goes on
    np.testing.assert_allclose(ph.q, dq, atol=1e-15)
    np.testing.assert_allclose(ph.goal, dq, atol=1e-15)


def test_a_missed_deadline_keeps_the_previous_command():
    """A command that arrives a period late never acts: the goal stays the previous one."""
    r = robots.load("planar2")
    ph = ArmPhysics(r, "kinematic")
    ph.reset(np.zeros(2))
    ph.advance(np.array([0.1, 0.1]))
    ph.advance(np.array([-0.3, 0.2]), latency=1.5 * ph.dt)
    np.testing.assert_allclose(ph.goal, [0.1, 0.1])
    np.testing.assert_allclose(ph.q, [0.1, 0.1])


@pytest.mark.slow
def test_a_solver_slower_than_the_period_misses_deadlines_and_tracks_worse():
    """On the same sim-path episode at 20 Hz, in real time: dls (well under 50 ms a step) misses no deadline;
    the same dls sleeping 60 ms a step misses every one, the arm never moves, and it tracks far worse."""
    fast = _path_episode("planar2", solvers.make("dls"))
    slow = _path_episode("planar2", SleepyDLS(nap=0.06))
    assert fast.deadline_misses == 0 and fast.success
    assert slow.deadline_misses == slow.steps == fast.steps
    assert not slow.success and max(slow.track_pos) > 10 * max(fast.track_pos)
    np.testing.assert_array_equal(slow.qs[-1], slow.qs[0])  # every command dropped: the arm held its start
    m = slow.metrics()
    assert m["deadline_misses"] == slow.steps and m["step_time_p50_s"] >= 0.06


@pytest.mark.slow
def test_the_same_slow_solver_without_real_time_tracks_like_the_fast_one():
    """--no-realtime: compute time does not count, so the sleeping dls moves exactly as dls does."""
    fast = _path_episode("planar2", solvers.make("dls"), realtime=False)
    slow = _path_episode("planar2", SleepyDLS(nap=0.06), realtime=False)
    assert slow.deadline_misses == 0
    np.testing.assert_array_equal(np.array(slow.qs), np.array(fast.qs))


def test_latency_inside_the_period_degrades_tracking_without_missing():
    """A step of 30 ms in a 50 ms period arrives in time (no miss) but late: the tracking error grows."""
    on_time = _path_episode("planar2", SleepyDLS(nap=0.0), realtime=True)
    late = _path_episode("planar2", SleepyDLS(nap=0.03), realtime=True)
    assert late.deadline_misses == 0 == on_time.deadline_misses
    assert max(late.track_pos) > 2 * max(on_time.track_pos)


def test_the_control_rate_sets_the_period_and_the_path_is_the_same():
    """At 100 Hz a sim-path episode has 5 times the periods of 20 Hz, its references are the 20 Hz frames at
    every 5th period and between them the path interpolated, and dls tracks it inside the band."""
    r = robots.load("planar2")
    trial = suites.trial("sim-path", r, 1, 0)
    env20 = ReachEnv(r, "sim-path", mode="kinematic", max_steps=None)
    env100 = ReachEnv(r, "sim-path", mode="kinematic", max_steps=None, control_hz=100)
    assert env100.dt == pytest.approx(0.01) and env100.action_space.high[0] == pytest.approx(r.velocity_limits[0] * 0.01)
    env20.reset(options={"trial": trial})
    env100.reset(options={"trial": trial})
    assert env100.task.periods == 5 * env20.task.periods == 5 * (len(trial.targets) - 1)
    for k in (0, 5, 35):
        np.testing.assert_array_equal(env100.task.reference(k).p, trial.targets[k // 5].p)
    mid = env100.task.reference(7)
    np.testing.assert_allclose(mid.p, 0.6 * trial.targets[1].p + 0.4 * trial.targets[2].p, atol=1e-12)
    ep = run_episode(env100, solvers.make("dls"), options={"trial": trial}, detail=True)
    assert ep.success and ep.steps == env100.task.periods
    assert ep.sim_time_s == pytest.approx(ep.steps * 0.01)


def test_sim_servo_is_sim_path_at_500_hz_in_real_time():
    """sim-servo draws sim-path's trials (the same paths and starts) and runs at 500 Hz, always in real time."""
    r = robots.load("ur5e")
    a, b = suites.trial("sim-path", r, 2, 0), suites.trial("sim-servo", r, 2, 0)
    assert a.seed == b.seed and np.array_equal(a.q0, b.q0) and len(a.targets) == len(b.targets)
    assert suites.control_hz("sim-servo", 20.0) == 500.0 and suites.control_hz("sim-path", 20.0) == 20.0
    assert suites.realtime("sim-servo", False) and not suites.realtime("sim-path", False)
    assert suites.is_timed_path("sim-servo") and suites.is_sim("sim-servo")


def test_flips_are_events_counted_once_per_run_of_periods():
    """Joint speeds above FLIP_SPEED of the limit in consecutive periods make one flip; a branch change in such
    a run adds none, one elsewhere adds one; asking for a jump that the velocity limits scale is no flip."""
    ep = Episode(timed_path=True)
    ep.qd = [0.1, 0.95, 1.0, 0.97, 0.2, 0.3, 0.92, 0.1, 0.1]
    ep.jump = [5.0] * len(ep.qd)  # demanded jumps do not count, only what the arm executed
    assert ep.flips() == 2
    labels = [0, 0, 1, 1, 1, 1, 1, 1, 1, 3]  # start, then after each period
    assert ep.flip_periods(labels)[1] and ep.flips(labels) == 3  # the change at period 8 is an event of its own
    assert ep.flips([0, 0, 0, 1, 1, 1, 1, 1, 1, 1]) == 2  # inside the first run: the same event
    calm = Episode(timed_path=True)
    calm.qd, calm.jump = [0.4] * 5, [3.0] * 5
    assert calm.flips() == 0


def test_the_commands_error_is_the_arms_in_kinematic_mode_and_apart_in_dynamic_mode():
    """Kinematic, no latency: the arm is where it was sent, so the two errors are equal. Dynamic: the commands
    of lm-fast track the path to the solver's tolerance while the arm's error, the actuators', is larger."""
    kin = _path_episode("ur5e", solvers.make("lm-fast"), realtime=False)
    np.testing.assert_allclose(kin.cmd_pos, kin.track_pos, rtol=0, atol=1e-12)
    dyn = _path_episode("ur5e", solvers.make("lm-fast"), mode="dynamic", realtime=False)
    m = dyn.metrics()
    assert m["track_err_cmd_max"] <= 1.1e-4  # the solve's tolerance: 1e-4 m (measured 9.8e-5)
    assert 3 * m["track_err_cmd_max"] < m["track_err_max"] < paths.TRACK_BAND[0]  # measured 4.1e-4


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "harness.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow
def test_ikbench_run_records_the_rate_the_misses_and_the_command_errors(tmp_path):
    """--control-hz 40 and sim-servo in one run: run.json records each suite's rate and the real-time loop;
    trials.csv the deadline misses and the commands' errors; frames.csv one row per period; verify agrees."""
    out = tmp_path / "run"
    r = _cli("run", "--robots", "planar2", "--solvers", "lm-fast", "--suites", "sim-path,sim-servo", "--sim-n", "1",
             "--sim", "kinematic", "--control-hz", "40", "--out", out, "--workers", "1", "--no-progress")
    assert r.returncode == 0, r.stderr
    sim = json.loads((out / "run.json").read_text())["protocol"]["sim"]
    assert sim["control_hz"] == 40 and sim["suite_control_hz"] == {"sim-path": 40.0, "sim-servo": 500.0}
    assert sim["realtime"] is True and sim["realtime_suites"] == ["sim-servo"]
    with open(out / "trials.csv", newline="") as f:
        rows = {x["suite"]: x for x in csv.DictReader(f)}
    assert int(rows["sim-servo"]["steps"]) == pytest.approx(12.5 * int(rows["sim-path"]["steps"]), rel=0.02)
    for x in rows.values():
        assert x["deadline_misses"] != "" and x["track_err_cmd_max"] != "" and x["track_err_cmd_rms"] != ""
    with open(out / "frames.csv", newline="") as f:
        frames = [x for x in csv.DictReader(f) if x["suite"] == "sim-servo"]
    assert len(frames) == int(rows["sim-servo"]["steps"])
    assert sum(int(x["deadline_miss"]) for x in frames) == int(rows["sim-servo"]["deadline_misses"])
    assert float(frames[0]["t_s"]) == pytest.approx(0.002)
    v = _cli("verify", out)
    assert v.returncode == 0, v.stdout + v.stderr
    bad = _cli("run", "--robots", "planar2", "--suites", "sim-path", "--control-hz", "0", "--out", tmp_path / "x")
    assert bad.returncode == 2 and "--control-hz" in bad.stderr and not (tmp_path / "x").exists()
