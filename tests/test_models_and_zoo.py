"""Users' model files as they come (an end effector that is a body or a geom, coupled grippers, generic file
names), loading notes on the terminal, the Gymnasium id in a fresh interpreter, and the zoo of published
arms."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import menagerie_models as mm
import robots
from harness.run import config
from harness.run.loop import loading_notes
from harness.run.specs import parse_robot, unique_labels
from robots import zoo


def test_a_geom_named_as_the_end_effector_puts_it_at_the_geoms_frame(tmp_path):
    """ee = a geom of an MJCF: the end effector's pose is the geom's world pose (position and rotation)."""
    xml = (robots.robot.MODELS / "planar2.xml").read_text().replace(
        '<geom name="link2" fromto="0 0 0 0.8 0 0"', '<geom name="tip" type="box" size="0.01 0.01 0.01" '
        'pos="0.8 0 0" euler="0 0 0.3"/>\n        <geom name="link2" fromto="0 0 0 0.8 0 0"')
    p = tmp_path / "arm.xml"
    p.write_text(xml)
    r = robots.load(p, ee_site="tip")
    assert "end effector: geom 'tip', at its frame on body 'link2' (a site added there)" in r.notes
    d = mujoco.MjData(r.model)
    q = np.array([0.4, -0.7])
    d.qpos[:] = q
    mujoco.mj_kinematics(r.model, d)
    g = mujoco.mj_name2id(r.model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    pos, R = r.kinematics().fk(q)
    np.testing.assert_allclose(pos, d.geom_xpos[g], atol=1e-12)
    np.testing.assert_allclose(R, d.geom_xmat[g].reshape(3, 3), atol=1e-12)


def test_a_body_named_as_the_end_effector_is_its_frame(tmp_path):
    """ee = a body: its frame; the pose equals the body's world pose."""
    p = mm.write_panda_scene(tmp_path)
    r = robots.load(p, ee_site="hand")
    q = r.home.copy()
    d = mujoco.MjData(r.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(r.model, d)
    b = mujoco.mj_name2id(r.model, mujoco.mjtObj.mjOBJ_BODY, "hand")
    np.testing.assert_allclose(r.kinematics().fk(q)[0], d.xpos[b], atol=1e-12)


def test_locking_the_coupled_fingers_removes_their_tendon_equality_actuator_and_sensors(tmp_path):
    """Each removal is a note; what does not refer to the fingers (joint1's sensor) stays."""
    r = robots.load(mm.write_panda_scene(tmp_path), ee_site="hand")
    for note in ("tendon 'split' through a locked joint removed", "actuator 'actuator8' on a locked tendon removed",
                 "equality constraint on locked joint 'finger_joint1' removed",
                 "sensor 'finger_pos' of a removed element removed", "sensor 'split_pos' of a removed element removed",
                 "sensor 'gripper_force' of a removed element removed"):
        assert note in r.notes
    assert mujoco.mj_name2id(r.model, mujoco.mjtObj.mjOBJ_SENSOR, "joint1_pos") >= 0


def test_generic_file_names_take_the_models_name_made_unique(tmp_path):
    """scene.xml is labelled by its <mujoco model> ("panda scene" -> panda-scene), two such files by their
    folders too, and a file without a model name by its folder; other stems stay as they are."""
    a = mm.write_panda_scene(tmp_path / "menagerie" / "franka_emika_panda")
    b = mm.write_panda_scene(tmp_path / "mine" / "franka_emika_panda")
    nameless = tmp_path / "my_arm" / "robot.xml"
    nameless.parent.mkdir()
    nameless.write_text((robots.robot.MODELS / "planar2.xml").read_text().replace('<mujoco model="planar2">',
                                                                                   "<mujoco>"))
    plain = mm.write_arm(tmp_path / "x", "ur5e")
    refs = unique_labels([parse_robot(f"{a}:hand"), parse_robot(f"{b}:hand"), parse_robot(str(nameless)),
                          parse_robot(str(plain))])
    assert [r.label for r in refs] == ["menagerie/franka_emika_panda/panda-scene:hand",
                                       "mine/franka_emika_panda/panda-scene:hand", "my_arm", "ur5e_menagerie"]
    assert [r.label for r in unique_labels([parse_robot(f"{a}:hand")])] == ["panda-scene:hand"]
    assert robots.load(nameless).name == "my_arm"


def test_many_locked_joints_are_one_note_line():
    """Loading notes for the terminal: one line per note, the joints locked off the chain in one line when
    there are more than three."""
    rec = {"tiago": {"notes": [f"joint 'j{k}' is off the chain to the end effector: locked at 0 (its zero position)"
                               for k in range(40)] + ["no 'home' keyframe: home is the middle"]},
           "ur5e": {"notes": []}}
    lines = loading_notes(rec)
    assert lines == ["note: robot tiago: 40 joints off the chain to the end effector locked at their home keyframe "
                     "or reference values (j0, j1, j2, j3, ...; run.json has each)",
                     "note: robot tiago: no 'home' keyframe: home is the middle"]


def test_gymnasium_makes_the_env_in_a_fresh_interpreter():
    """gymnasium.make("harness:ikbench/Reach-v0") with nothing imported before, then the bare id in the same
    process; the env runs a step."""
    code = ("import gymnasium, sys\n"
            "assert 'harness' not in sys.modules\n"
            "env = gymnasium.make('harness:ikbench/Reach-v0', robot='planar2', suite='sim-reach')\n"
            "obs, info = env.reset(seed=0)\n"
            "obs, r, term, trunc, info = env.step(env.action_space.sample())\n"
            "env2 = gymnasium.make('ikbench/Reach-v0', robot='planar2')\n"
            "print(env.spec.id, env.spec.max_episode_steps, obs.shape, env2.spec.id)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["ikbench/Reach-v0", "400", "(18,)", "ikbench/Reach-v0"]


def test_the_zoo_finds_pybullets_arms_and_each_found_arm_loads():
    """pybullet_data is a core dependency, so its two arms are always in the zoo; every arm found loads with
    its documented end effector, has at least 5 joints, and an SRDF that exists wherever one is named."""
    found = zoo.found()
    labels = [a.label for a in found]
    assert {"zoo/pybullet-iiwa", "zoo/pybullet-panda"} <= set(labels)
    assert labels == [a.label for a in zoo.ARMS if a in found] and len(set(labels)) == len(labels)
    for arm in found:
        r = robots.load(arm.path, ee_site=arm.ee, lock=arm.lock_list(), geometry=arm.geometry)
        assert r.dof >= 5, arm.label
        assert arm.srdf == "" or arm.srdf_path.is_file(), arm.label
    assert set(zoo.missing()) | {a.package[0] for a in found} == {a.package[0] for a in zoo.ARMS}


def test_robots_zoo_resolves_to_the_found_arms_with_their_labels():
    """--robots zoo,ur5e: every found arm, labelled by the zoo, then the built-in arm."""
    refs = config.resolve_robots(["zoo", "ur5e"], check=False)
    assert [r.label for r in refs] == [a.label for a in zoo.found()] + ["ur5e"]
    iiwa = next(r for r in refs if r.label == "zoo/pybullet-iiwa")
    assert iiwa.ee == "lbr_iiwa_link_7" and Path(iiwa.path).name == "model.urdf"


def test_the_zoo_table_script_writes_one_row_per_arm(tmp_path):
    """scripts/zoo_table.py on a small run of two zoo arms: a markdown table with DoF, each solver's success
    and median time, and the arms a solver could not take."""
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--robots", "zoo/pybullet-iiwa,planar2",
                        "--solvers", "lm-fast,analytic", "--suites", "reachable", "--n", "3", "--out", str(out),
                        "--workers", "1", "--no-progress"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    md = tmp_path / "zoo.md"
    script = Path(__file__).resolve().parent.parent / "scripts" / "zoo_table.py"
    p = subprocess.run([sys.executable, str(script), str(out), "--out", str(md)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    text = md.read_text()
    header = next(line for line in text.splitlines() if line.startswith("| arm"))
    assert header.startswith("| arm | DoF | lm-fast success % | lm-fast median ms | analytic success % |")
    rows = [line for line in text.splitlines() if line.startswith("| ") and line not in (header,)
            and not line.startswith("|--")]
    assert len(rows) == 2 and any(row.startswith("| planar2 | 2 | ") for row in rows)
    assert "skipped" in text  # analytic on the iiwa file (no closed form for that name): skipped with the reason
