"""Dynamic mode on any arm: the model's position servos of any form, ikbench's servo where there are none,
instability as a status of its own; and Menagerie's layout of the Panda loading and running."""

from __future__ import annotations

import csv
import re
import subprocess
import sys

import numpy as np
import pytest

import menagerie_models as mm
import robots
import solvers
from harness.run.specs import parse_robot
from harness.task import suites
from harness.task.env import ReachEnv
from harness.task.episode import run_episode
from harness.task.physics import HUGE_QACC, ArmPhysics, model_servos


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "harness.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _successes(robot, mode, n, solver="lm-fast"):
    """(successes, statuses) of n sim-reach episodes without latency."""
    ok, statuses = 0, []
    for i in range(n):
        trial = suites.trial("sim-reach", robot, i, 0)
        env = ReachEnv(robot, "sim-reach", mode=mode, max_steps=200)
        ep = run_episode(env, solvers.make(solver).for_searches(1, 200), options={"trial": trial}, detail=True)
        ok += ep.success
        statuses.append(ep.status)
    return ok, statuses


def test_general_affine_servos_are_read_as_position_servos(tmp_path):
    """Menagerie's general actuators (biastype affine, gainprm kp, biasprm 0 -kp -kv) are the arm's position
    servos: kp and kv read per joint, the model's implicitfast integrator and its force limits named."""
    r = robots.load(mm.write_arm(tmp_path, "panda"))
    srv, why = model_servos(r)
    assert why == ""
    np.testing.assert_array_equal(srv["gain"], [k for k, _, _ in mm.GAINS["panda"]])
    np.testing.assert_array_equal(-srv["b2"], [v for _, v, _ in mm.GAINS["panda"]])
    ph = ArmPhysics(r, "dynamic")
    assert ph.servo == "model"
    assert ph.notes == ["dynamic mode: the model's position servos (kp 2000-4500, kv 200-450), its implicitfast "
                        "integrator at 2 ms, its force limits"]


def test_the_feed_forward_stays_inside_the_force_limits(tmp_path):
    """An arm whose actuators saturate (Menagerie's 12 N m wrists) follows a steady motion and stops where it
    was sent, never above its force limits, accelerations bounded (before, the feed-forward outside the
    actuators blew the same arm up)."""
    r = robots.load(mm.write_arm(tmp_path, "panda"))
    ph = ArmPhysics(r, "dynamic")
    ph.reset(r.home)
    limit = np.array([f for _, _, f in mm.GAINS["panda"]], dtype=float)
    worst = 0.0
    for _ in range(40):
        ph.advance(np.full(r.dof, 0.02))
        assert np.all(np.abs(ph.data.actuator_force) <= limit + 1e-9)
        worst = max(worst, float(np.abs(ph.data.qacc).max()))
        assert not ph.unstable
    for _ in range(40):
        ph.advance(np.zeros(r.dof))
    np.testing.assert_allclose(ph.q, ph.goal, atol=1e-6)
    assert worst < 1e4


def test_dynamic_sim_reach_on_a_menagerie_style_arm_succeeds_as_kinematic(tmp_path):
    """lm-fast on 10 sim-reach episodes of the Panda with Menagerie's actuators: dynamic mode reaches as many
    targets as kinematic mode, to one episode, and none is unstable."""
    r = robots.load(mm.write_arm(tmp_path, "panda"))
    kin, _ = _successes(r, "kinematic", 10)
    dyn, statuses = _successes(r, "dynamic", 10)
    assert kin >= 4 and abs(kin - dyn) <= 1, (kin, dyn, statuses)
    assert "unstable" not in statuses


def _motor_arm(folder, name="ur5e", armature=0.0):
    """A built-in arm driven by torque motors (as robosuite's arms are), its joints without armature."""
    xml = (robots.robot.MODELS / f"{name}.xml").read_text()
    xml = re.sub(r'<position kp="[^"]*" kv="[^"]*"/>', "", xml)  # the defaults, then the actuators
    xml = re.sub(r"<position ", "<motor ", xml)
    xml = re.sub(r' ctrl="[^"]*"', "", xml)
    xml = re.sub(r'armature="[^"]*"', f'armature="{armature}"', xml)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}_motors.xml"
    path.write_text(xml)
    return path


def test_an_arm_without_position_servos_gets_ikbenchs_servo_and_says_so(tmp_path):
    """Motors are no position servos: ikbench's servo replaces them on implicitfast, the notes say so, and the
    arm (no armature: light wrist links) reaches as many sim-reach targets as in kinematic mode."""
    r = robots.load(_motor_arm(tmp_path))
    assert model_servos(r)[0] is None
    ph = ArmPhysics(r, "dynamic")
    assert ph.servo == "ikbench" and ph.model is not r.model and ph.model.nu == r.dof
    assert ph.notes[0].startswith("dynamic mode: no position servo on joints shoulder_pan (actuator "
                                  "'shoulder_pan' is a motor)")
    assert "ikbench's own servo drives every joint" in ph.notes[0] and "implicitfast" in ph.notes[0]
    kin, _ = _successes(r, "kinematic", 8)
    dyn, statuses = _successes(r, "dynamic", 8)
    assert kin >= 4 and abs(kin - dyn) <= 1, (kin, dyn, statuses)


def _unstable_arm(folder):
    """The Panda with stiff servos on almost massless joints under the explicit Euler integrator: kv h / I is
    far above 2, so the simulation diverges within a few steps."""
    xml = mm.arm_xml("panda", integrator="", gains=[(4500, 450, 87)] * 7, forcerange=False, armature=1e-4)
    xml = re.sub(r'mass="[0-9.]+" diaginertia="[^"]*"', 'mass="0.01" diaginertia="1e-5 1e-5 1e-5"', xml)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "panda_unstable.xml"
    path.write_text(xml)
    return path


def test_an_unstable_simulation_ends_the_episode_as_unstable(tmp_path):
    """The episode stops at the blow-up with status unstable, the reason in error, the last finite q kept."""
    r = robots.load(_unstable_arm(tmp_path))
    trial = suites.trial("sim-reach", r, 0, 0)
    env = ReachEnv(r, "sim-reach", mode="dynamic", max_steps=200)
    ep = run_episode(env, solvers.make("lm-fast"), options={"trial": trial}, detail=True)
    assert ep.status == "unstable" and not ep.success and ep.steps < 200
    assert ep.error.startswith("the simulation became unstable: ")
    assert np.all(np.isfinite(ep.qs[-1]))
    why = env.unwrapped.physics.unstable
    assert "QACC" in why or "non-finite" in why or f"above {HUGE_QACC:g}" in why


@pytest.mark.slow
def test_an_unstable_arm_is_one_warning_line_a_status_and_a_count(tmp_path):
    """ikbench run on an arm made unstable on purpose: every episode unstable, one warning line for the robot
    on stderr, the count in summary.csv's unstable column, and verify agrees with every row."""
    path = _unstable_arm(tmp_path / "m")
    out = tmp_path / "run"
    r = _cli("run", "--robots", path, "--solvers", "lm-fast,dls", "--suites", "sim-reach", "--sim-n", "2",
             "--out", out, "--workers", "1", "--no-progress")
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, r.stderr
    assert warnings[0].startswith("warning: robot panda_unstable: 4 of 4 sim episodes unstable (dls, lm-fast; "
                                  "status unstable in trials.csv): the simulation became unstable: ")
    assert {x["status"] for x in _rows(out / "trials.csv")} == {"unstable"}
    assert [x["unstable"] for x in _rows(out / "summary.csv")] == ["2", "2"]
    v = _cli("verify", out)
    assert v.returncode == 0, v.stdout + v.stderr


def test_menagerie_panda_scene_loads_and_runs(tmp_path):
    """Menagerie's layout (scene.xml including panda.xml; the end effector the body 'hand'; fingers coupled by
    a tendon, an equality and a tendon actuator, with sensors): loads, is labelled by its model name, prints
    its loading notes once, and runs the point and sim suites."""
    scene = mm.write_panda_scene(tmp_path / "franka_emika_panda")
    ref = parse_robot(f"{scene}:hand")
    assert ref.label == "panda-scene:hand"
    robot = ref.load()
    assert robot.dof == 7 and set(robot.locked) == {"finger_joint1", "finger_joint2"}
    assert robot.model.ntendon == 0 and robot.model.nu == 7 and robot.model.neq == 0
    assert robot.model.nsensor == 1  # joint1_pos stays
    out = tmp_path / "run"
    r = _cli("run", "--robots", f"{scene}:hand", "--solvers", "lm-fast", "--suites", "reachable,sim-reach",
             "--n", "3", "--out", out, "--workers", "2", "--no-progress")
    assert r.returncode == 0, r.stderr
    notes = [line for line in r.stderr.splitlines() if line.startswith("note: robot panda-scene:hand: ")]
    assert "note: robot panda-scene:hand: tendon 'split' through a locked joint removed" in notes
    assert len(notes) == len(set(notes)) == len(robot.notes)
    rows = _rows(out / "trials.csv")
    assert {x["robot"] for x in rows} == {"panda-scene:hand"} and len(rows) == 6
    assert sum(x["success"] == "1" for x in rows if x["suite"] == "reachable") == 3
