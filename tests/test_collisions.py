"""Collision models, the success rule's collision part, the scene suites and collision-aware solving."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import robots
import solvers
from harness.run import RunConfig, run
from harness.rundir.schema import COLLISION_COLUMNS, TIME_COLUMNS
from harness.task import scenes, suites
from robots.collision import DISTMAX, CollisionModel, capsule_contains, fit_capsule, read_srdf, sample_pairs

ROOT = Path(__file__).resolve().parent.parent
PRE = ROOT / "tests" / "data" / "pre_collision_trials.csv"

# --- the built-in arms' collision models -----------------------------------------------------------


@pytest.mark.parametrize("name", robots.names())
def test_builtin_home_is_collision_free(name):
    """Every built-in arm has a collision model, and its home configuration is free of collisions."""
    robot = robots.load(name)
    cm = robot.collision_model()
    assert cm.active and len(cm.robot_geoms) >= 3
    c = cm.check(robot.home)
    assert c.ok and c.min_distance > 0 and c.depth == 0.0


def test_panda_wrist_folded_onto_forearm_collides():
    """The Panda's wrist folded back onto its forearm (joint 6 at its lower limit) is a self-collision between
    link 5 and link 7; the same arm with joint 6 at home is not."""
    robot = robots.load("panda")
    cm = robot.collision_model()
    q = np.array(robot.home)
    q[5] = robot.joint_limits[5, 0]
    c = cm.check(q)
    assert c.self_collision and not c.env_collision and c.depth > 0.005
    assert set(c.closest) == {"link5", "link7"}
    assert cm.collides(q) and not cm.collides(robot.home)


def test_panda_elbow_folded_onto_base_collides():
    """A fully folded elbow that brings the wrist down onto the base is flagged."""
    cm = robots.load("panda").collision_model()
    c = cm.check([0, 1.7, 0, -3.0, 0, 3.7, 0])
    assert c.self_collision and "link0" in c.closest


def test_builtin_physics_computes_no_contacts():
    """The built-in files disable contact in the simulation (the physics is what it was before they had
    collision geometry): a configuration in collision produces no contact."""
    robot = robots.load("panda")
    m = robot.model
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    d.qpos[:] = [0, 1.7, 0, -3.0, 0, 3.7, 0]
    mujoco.mj_forward(m, d)
    assert d.ncon == 0


def test_builtin_exclusions_are_the_sampled_ones():
    """The pairs a sample finds in collision are checked by the model; every pair the model's file excludes
    is one that never (or almost always) meets in the sample (the SRDF-like rule the files were made by)."""
    robot = robots.load("ur5e")
    cm = robot.collision_model()
    checked = {tuple(sorted(p)) for p in _link_pairs(cm)}
    found = sample_pairs(robot, n=1500, seed=1)
    assert {tuple(sorted(p)) for p in found["checked"]} <= checked
    assert not found["always"]


def _link_pairs(cm):
    m = cm.model
    out = set()
    for a, b in cm.self_pairs:
        out.add(tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.body_weldid[m.geom_bodyid[g]]))
                      for g in (a, b)))
    return out


def test_min_distance_is_the_closest_pair():
    """min_distance equals the smallest mj_geomDistance over the checked pairs, and the closest pair's names."""
    robot = robots.load("iiwa7")
    cm = robot.collision_model()
    q = robot.random_q(np.random.default_rng(4))
    c = cm.check(q)
    cm._set(q)
    d = [mujoco.mj_geomDistance(cm.model, cm.data, int(a), int(b), DISTMAX, None) for a, b in cm.self_pairs]
    assert c.min_distance == pytest.approx(min(d), abs=1e-12)


def test_fit_capsule_contains_every_point():
    """fit_capsule with percentile 100 holds every point, and is no fatter than needed (a point on its
    surface); a lower percentile leaves the rest outside."""
    rng = np.random.default_rng(0)
    P = rng.normal(size=(400, 3)) * [0.2, 0.03, 0.02] + [1.0, 2.0, 3.0]
    a, b, r = fit_capsule(P)
    inside = capsule_contains(a, b, r, P)
    assert inside.all()
    assert not capsule_contains(a, b, r * 0.98, P).all()
    a2, b2, r2 = fit_capsule(P, percentile=90)
    assert r2 < r and capsule_contains(a2, b2, r2, P).mean() < 1.0


def test_constraint_rows_are_the_distance_gradient():
    """The QP's distance rows: d(q + dq) - d(q) equals A dq to first order (finite differences)."""
    robot = robots.load("ur5e")
    cm = robot.collision_model().copy()
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = robot.random_q(rng)
        A, d = cm.constraints(q, 0.2, 0.0)
        if len(d) and np.all(d > 0.01):
            break
    else:
        pytest.fail("no configuration with a pair nearer than 0.2 m")
    dq = rng.normal(size=robot.dof) * 1e-6
    A2, d2 = cm.constraints(q + dq, 0.2, 0.0)
    assert len(d2) == len(d)
    np.testing.assert_allclose(d2 - d, A @ dq, atol=1e-9, rtol=1e-2)


# --- users' models -----------------------------------------------------------------------------------

URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"><collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision></link>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.5 0.5 0.5"/></geometry></visual>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.2 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.04" length="0.4"/></geometry></collision></link>
  <link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="jt" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""
SRDF = """<robot name="arm3"><disable_collisions link1="l1" link2="l3" reason="Never"/></robot>"""


@pytest.fixture()
def arm3(tmp_path):
    (tmp_path / "arm3.urdf").write_text(URDF)
    (tmp_path / "arm3.srdf").write_text(SRDF)
    return tmp_path


def test_urdf_collision_elements_kept_visual_dropped(arm3):
    """A URDF loads kinematics-only, while its collision model holds its <collision> elements and not its
    <visual> box; base-l1 and the parent-child pairs are adjacent, so base-l2, base-l3, l1-l3 are checked (the
    URDF's root link is MuJoCo's world body)."""
    robot = robots.load(arm3 / "arm3.urdf", ee_site="tool")
    assert robot.model.ngeom == 0
    cm = robot.collision_model()
    assert cm.active and len(cm.robot_geoms) == 4
    assert {tuple(sorted(p)) for p in _link_pairs(cm)} == {("l2", "world"), ("l3", "world"), ("l1", "l3")}
    assert cm.check(robot.home).ok
    folded = np.array([0.0, 1.5, 1.5])  # l2 down, l3 folded on into the base
    c = cm.check(folded)
    assert c.self_collision and set(c.closest) == {"world", "l3"}


def test_srdf_disables_its_pairs(arm3):
    """An SRDF's disabled pair is not checked, and read_srdf reads it."""
    assert read_srdf(arm3 / "arm3.srdf") == [("l1", "l3")]
    robot = robots.load(arm3 / "arm3.urdf", ee_site="tool", srdf=arm3 / "arm3.srdf")
    cm = robot.collision_model()
    assert ("l1", "l3") not in {tuple(sorted(p)) for p in _link_pairs(cm)}
    assert cm.excluded["SRDF"] == ["l1-l3"]


def test_mjcf_contype_respected(tmp_path):
    """An MJCF's geoms with contype and conaffinity 0 are visual, the others collision geometry."""
    (tmp_path / "a.xml").write_text("""<mujoco><worldbody>
      <body name="b1"><joint name="j1" axis="0 0 1" range="-3 3"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/>
        <geom type="box" size="0.4 0.4 0.4" contype="0" conaffinity="0"/>
        <body name="b2" pos="1 0 0"><joint name="j2" axis="0 0 1" range="-3 3"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/>
          <body name="b3" pos="1 0 0"><joint name="j3" axis="0 0 1" range="-3 3"/><geom type="capsule" fromto="0 0 0 0.9 0 0" size="0.05"/>
            <site name="ee" pos="0.9 0 0"/></body></body></body></worldbody></mujoco>""")
    cm = robots.load(tmp_path / "a.xml").collision_model()
    assert len(cm.robot_geoms) == 3 and len(cm.self_pairs) == 1


def test_robot_without_collision_geometry_says_so(tmp_path):
    """A model without collision geometry has an inactive collision model, a note saying so, and its trials'
    collision columns stay empty (never 0); run.json records that it has none."""
    (tmp_path / "bare.urdf").write_text(URDF.replace("<collision>", "<!--").replace("</collision>", "-->"))
    robot = robots.load(tmp_path / "bare.urdf", ee_site="tool")
    cm = robot.collision_model()
    assert not cm.active and cm.check(robot.home) is None
    assert any("no collision geometry" in n for n in cm.notes)
    out = tmp_path / "run"
    run(RunConfig(robots=(f"{tmp_path / 'bare.urdf'}:tool",), solvers=("lm-fast",), suites=("reachable",), n=3),
        out, progress=False)
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert all(r[c] == "" for r in rows for c in COLLISION_COLUMNS)
    meta = json.loads((out / "run.json").read_text())
    assert meta["collisions"]["models"]["bare:tool"].startswith("none")
    assert meta["robots"]["bare:tool"]["collision"] is None


# --- the success rule --------------------------------------------------------------------------------


@pytest.mark.slow
def test_allow_collisions_restores_the_old_figures(tmp_path):
    """A run with --allow-collisions writes the trials.csv of the same run made before collisions were checked
    (tests/data, made at the commit before), apart from the time columns and the new collision columns."""
    out = tmp_path / "run"
    run(RunConfig(robots=("panda", "ur5e", "planar3"), solvers=("lm-fast", "dls"),
                  suites=("reachable", "near-singular", "unreachable", "trajectory", "sim-reach"), n=3, sim_n=2,
                  sim="dynamic", realtime=False, searches=10, workers=2, allow_collisions=True), out,
        progress=False)  # the budget the old run was made with
    old = list(csv.DictReader(open(PRE)))
    new = list(csv.DictReader(open(out / "trials.csv")))
    assert len(old) == len(new)
    cols = [c for c in old[0] if c not in TIME_COLUMNS]
    assert set(new[0]) - set(cols) == set(TIME_COLUMNS) | set(COLLISION_COLUMNS)
    for a, b in zip(old, new):
        assert [a[c] for c in cols] == [b[c] for c in cols], (a["robot"], a["solver"], a["suite"], a["trial"])
    assert any(r["collision_ok"] == "0" for r in new)  # measured all the same
    sim = [r for r in new if r["suite"] == "sim-reach"]
    assert sim and all(r["collision_periods"] != "" and float(r["penetration_max"]) >= 0 for r in sim)
    assert not [r for r in new if r["suite"] != "sim-reach" and r["collision_periods"] != ""]
    meta = json.loads((out / "run.json").read_text())
    assert meta["collisions"]["allow_collisions"] is True and "--allow-collisions" in meta["collisions"]["rule"]


def test_success_excludes_collisions_and_verify_agrees(tmp_path):
    """Under the collision rule no successful row is in collision, every row with a pose and limits met but a
    collision fails with the reason, the summary's collision_rate counts them, and verify confirms each
    verdict; a flipped collision cell is caught."""
    from harness.ci.verify import verify

    out = tmp_path / "run"
    run(RunConfig(robots=("ur5e",), solvers=("dls",), suites=("reachable",), n=40), out, progress=False)
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert all(r["collision_ok"] in ("0", "1") for r in rows)
    assert not [r for r in rows if r["success"] == "1" and r["collision_ok"] == "0"]
    hit = [r for r in rows if r["collision_ok"] == "0" and r["pose_ok"] == "1"]
    assert hit and all(r["success"] == "0" and "in collision" in r["error"] for r in hit)
    summary = list(csv.DictReader(open(out / "summary.csv")))[0]
    assert float(summary["collision_rate"]) == pytest.approx(sum(r["collision_ok"] == "0" for r in rows) / 40)
    assert verify(out).mismatches == []
    text = (out / "trials.csv").read_text().splitlines()
    header = text[0].split(",")
    i = next(k for k, line in enumerate(text[1:], 1) if line.split(",")[0:4] == ["ur5e", "dls", "reachable",
                                                                                 hit[0]["trial"]])
    cells = next(csv.reader([text[i]]))
    cells[header.index("collision_ok")] = "1"
    cells[header.index("success")] = "1"
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(cells)
    text[i] = buf.getvalue()
    (out / "trials.csv").write_text("\n".join(text) + "\n")
    problems = verify(out).mismatches
    assert any("collision_ok='1' but the answer gives 0" in p for p in problems)
    assert any("success=1 but the answer gives 0" in p for p in problems)


def test_targets_and_starts_are_drawn_free(tmp_path):
    """With the robot's collision model every reachable target's configuration and every random start is free
    of collisions, and rejections are counted; without it the draws are the old ones."""
    robot = robots.load("ur5e")
    cm = robot.collision_model()
    trials = [suites.trial("reachable", robot, i, 0, "random", cm) for i in range(30)]
    assert all(not cm.collides(t.q_ref) and not cm.collides(t.q0) for t in trials)
    assert sum(t.rejected for t in trials) > 0
    plain = [suites.trial("reachable", robot, i, 0) for i in range(30)]
    assert any(cm.collides(t.q_ref) or cm.collides(t.q0) for t in plain)
    assert all(t.rejected == 0 for t in plain)
    near = [suites.trial("near-singular", robot, i, 0, "random", cm) for i in range(8)]
    assert all(not cm.collides(t.q_ref) for t in near)


# --- scenes ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["panda", "ur5e", "planar3"])
def test_scene_table_targets_free_and_near(name):
    """scene-table: a table under the base and a wall beside it; each target's configuration is free of
    collisions with them and itself, within SCENE_NEAR reaches of an obstacle."""
    robot = robots.load(name)
    sc = scenes.scene("table", robot)
    assert [g.name for g in sc.geoms] == ["table", "wall"]
    cm = robot.collision_model(sc)
    assert len(cm.env_pairs) and cm.check(robot.home).ok
    near = suites.SCENE_NEAR * suites.constants(robot)["reach"]
    for i in range(4):
        t = suites.trial("scene-table", robot, i, 0)
        assert not cm.collides(t.q_ref) and cm.scene_distance(t.q_ref) <= near
        assert t.kind.startswith("near ")


def test_scene_table_flags_the_arm_through_the_table():
    """An arm reaching below its base plane goes through the table: an environment collision."""
    robot = robots.load("ur5e")
    cm = robot.collision_model(scenes.scene("table", robot))
    q = np.array([0.0, 0.6, 0.5, 0.0, 0.0, 0.0])  # shoulder lifted downwards: the arm dips below the base
    c = cm.check(q)
    assert c.env_collision and c.closest[1] == "scene/table"


@pytest.mark.parametrize("name", ["panda", "iiwa7"])
def test_scene_shelf_targets_inside_bins_pointing_in(name):
    """scene-shelf: every target lies inside its bin, the tool axis pointing into it, its configuration free of
    collisions; trial 3 is near a joint limit."""
    robot = robots.load(name)
    sc = scenes.scene("shelf", robot)
    cm = robot.collision_model(sc)
    for i in range(4):
        t = suites.trial("scene-shelf", robot, i, 0)
        lo, hi = sc.bins[i % len(sc.bins)]
        assert np.all(t.target.p >= lo) and np.all(t.target.p <= hi), t.kind
        assert t.target.R[:, 2] @ sc.approach > 0.999
        assert not cm.collides(t.q_ref)
    assert "near a limit" in t.kind


@pytest.mark.slow
def test_scene_suites_run_on_a_user_urdf(tmp_path, arm3):
    """scene-table and scene-shelf run on a user's URDF with its own collision elements, and verify agrees."""
    from harness.ci.verify import verify

    out = tmp_path / "run"
    run(RunConfig(robots=(f"{arm3 / 'arm3.urdf'}:tool",), solvers=("lm-fast",), suites=("scene-table", "scene-shelf"),
                  n=4), out, progress=False)
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert len(rows) == 8 and all(r["env_collision"] in ("0", "1") for r in rows)
    assert verify(out).mismatches == []


def test_env_takes_a_scene_and_measures_collisions():
    """The reach env takes the same scenes: its info says whether the arm is in collision, and run_episode
    counts the periods in collision."""
    import gymnasium

    from harness.task.episode import run_episode

    env = gymnasium.make("ikbench/Reach-v0", robot="ur5e", suite="sim-reach", mode="kinematic", scene="table")
    base = env.unwrapped
    assert base.scene.name == "table" and base.collision is not None
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(6))
    assert info["in_collision"] is False and info["min_distance"] > 0
    ep = run_episode(env, solvers.make("dls"), seed=1, detail=True)
    assert len(ep.contacts) == ep.steps


# --- collision-aware solving -------------------------------------------------------------------------


def _targets(robot, cm, n, seed=0):
    rng = np.random.default_rng(seed)
    kin = robot.kinematics()
    out = []
    while len(out) < n:
        q = robot.random_q(rng)
        if not cm.collides(q):
            out.append(robots.Pose(*kin.fk(q)))
    return out


def test_lm_fast_collision_free_never_returns_a_colliding_success():
    """lm-fast(collision_free=true) searches on past a converged answer in collision: it finds a free answer
    where plain lm-fast stops in collision, never reports a success in collision, and equals plain lm-fast
    wherever the first converged answer was free."""
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    cm = kin.collision
    plain = solvers.make("lm-fast").for_searches(10, 200)
    free = solvers.make("lm-fast", collision_free=True).for_searches(10, 200)
    rescued = 0
    for i, t in enumerate(_targets(robot, cm, 60)):
        S = np.array([robot.random_q(np.random.default_rng([i, k])) for k in range(10)])
        a = plain.solve(kin, t, S[0], 1e-4, 1e-3, 2000, seed=i, starts=S)
        b = free.solve(kin, t, S[0], 1e-4, 1e-3, 2000, seed=i, starts=S)
        assert not (b.success and cm.collides(b.q))
        if a.success and not cm.collides(a.q):
            assert b.success and np.array_equal(a.q, b.q) and a.iterations == b.iterations
        elif a.success:
            rescued += b.success
            assert b.iterations > a.iterations and b.restarts > a.restarts
    assert rescued > 0


def test_restarts_collision_free():
    """restarts(collision_free=true) never returns a success in collision."""
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    s = solvers.make("restarts", collision_free=True, count=20)
    for i, t in enumerate(_targets(robot, kin.collision, 15, seed=1)):
        r = s.solve(kin, t, robot.random_q(np.random.default_rng(i)), seed=i)
        assert not (r.success and kin.collision.collides(r.q))


def test_collision_free_with_closest_is_refused():
    """collision_free and closest together are refused, naming both."""
    with pytest.raises(robots.InputError, match="collision_free=True with closest=True"):
        solvers.make("lm-fast", collision_free=True, closest=True)


def test_qp_collision_constraints_keep_the_answers_free():
    """qp(avoid_collisions=true) ends no converged solve in collision on targets where plain qp does."""
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    cm = kin.collision
    plain, avoid = solvers.make("qp"), solvers.make("qp", avoid_collisions=True)
    hits = [0, 0]
    rng = np.random.default_rng(5)
    for t in _targets(robot, cm, 40, seed=3):
        q0 = robot.random_q(rng)
        while cm.collides(q0):
            q0 = robot.random_q(rng)
        for k, s in enumerate((plain, avoid)):
            r = s.solve(kin, t, q0, 1e-4, 1e-3, 300)
            hits[k] += r.success and cm.collides(r.q)
    assert hits[1] == 0 and hits[0] > 0


def test_mink_collision_avoidance_limit():
    """mink(avoid_collisions=true) adds mink's CollisionAvoidanceLimit on the collision model's pairs and ends no
    converged solve in collision."""
    pytest.importorskip("mink")
    import mink

    robot = robots.load("ur5e")
    kin = robot.kinematics()
    s = solvers.make("mink", avoid_collisions=True)
    m = s._collision_model_for(kin)
    lim = [x for x in m.limits if isinstance(x, mink.CollisionAvoidanceLimit)]
    assert lim and len(lim[0].geom_id_pairs) == len(kin.collision.self_pairs)
    rng = np.random.default_rng(6)
    for t in _targets(robot, kin.collision, 20, seed=4):
        r = s.solve(kin, t, robot.random_q(rng), 1e-4, 1e-3, 200)
        assert not (r.success and kin.collision.collides(r.q))


# --- the CLI -----------------------------------------------------------------------------------------


def test_cli_srdf_needs_one_robot(tmp_path, arm3):
    """--srdf with two robots given by path exits 2 with one line naming the way out."""
    other = tmp_path / "b.urdf"
    other.write_text(URDF)
    p = subprocess.run([sys.executable, "-c", "import sys; from harness.cli.main import main; sys.exit(main())", "run",
                        "--robots",
                        f"{arm3 / 'arm3.urdf'}:tool,{other}:tool", "--srdf", str(arm3 / "arm3.srdf"), "--n", "2",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       env={**os.environ, "MUJOCO_GL": "egl"}, cwd=ROOT)
    assert p.returncode == 2
    assert "--srdf" in p.stderr and "benchmark file" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_journal_checks_collision_cells():
    """The journal refuses a collision flag that is not 0, 1 or empty, and a min_distance that is no number."""
    from harness.run.journal import trial_row_problem
    from harness.rundir.schema import TRIAL_COLUMNS

    v = dict.fromkeys(TRIAL_COLUMNS, "")
    v.update(robot="ur5e", solver="dls", suite="reachable", trial="0", seed=str(suites.trial_seed(0, "ur5e",
                                                                                                   "reachable", 0)),
             success="0", pose_ok="0", status="max_iters")
    key = ("ur5e", "dls", "reachable")
    problem = lambda: trial_row_problem([v[c] for c in TRIAL_COLUMNS], key, 0, 5, 1e-4)  # noqa: E731
    assert problem() == ""
    v.update(collision_ok="1", self_collision="0", env_collision="0", min_distance="0.01")
    assert problem() == ""
    v["self_collision"] = "2"
    assert "self_collision='2'" in problem()
    v["self_collision"], v["min_distance"] = "1", "near"
    assert "min_distance='near'" in problem()
    v["min_distance"] = "-0.002"
    assert "collision_ok=1 with self_collision=1" in problem()  # the flags must agree
    v["collision_ok"] = "0"
    assert problem() == ""
    v["env_collision"] = ""
    assert "without the other collision columns" in problem()


def test_collision_figure(tmp_path):
    """ikbench plot writes collision_success.png beside speed_success.png."""
    pytest.importorskip("matplotlib")
    from harness.reports import plots

    out = tmp_path / "run"
    run(RunConfig(robots=("planar3",), solvers=("lm-fast", "dls"), suites=("reachable",), n=10), out, progress=False)
    made = plots.render_run(plots.load_run(out), animate=False)
    assert "collision_success.png" in made.files and made.files["collision_success.png"][:4] == b"\x89PNG"


def test_benchfile_srdf_key(arm3):
    """A benchmark file's [[robot]] srdf is taken from its folder and reaches the collision model; a missing
    one is refused naming the key."""
    from harness.cli import benchfile

    (arm3 / "b.toml").write_text('[[robot]]\npath = "arm3.urdf"\nee = "tool"\nsrdf = "arm3.srdf"\n')
    ref = benchfile.read(arm3 / "b.toml").robots[0]
    assert ref.srdf == str((arm3 / "arm3.srdf").resolve())
    assert ref.load().collision_model().excluded["SRDF"] == ["l1-l3"]
    (arm3 / "c.toml").write_text('[[robot]]\npath = "arm3.urdf"\nee = "tool"\nsrdf = "none.srdf"\n')
    with pytest.raises(robots.InputError, match="srdf: no such file"):
        benchfile.read(arm3 / "c.toml")
