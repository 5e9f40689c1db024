"""The URDFs the peers read, cross-simulator FK agreement, and the peer adapters.

The agreement tests and the adapter tests need the ``peers`` extra (PyRoki's, the ``pyroki`` extra);
each skips, naming the missing package, when it is not installed (CI installs the extras, so there
they run). tests/test_peers_reference.py has the tests particular to TRAC-IK, EAIK, IK-Geo, frankik and
PyRoki.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import robots
import solvers
from robots.errors import ModelError, PeerUnavailableError
from robots.urdf import EE_LINK, matrix_to_rpy, rpy_to_matrix, shipped_path, to_urdf, urdf_path

ARMS = robots.names()
N_CONFIGS = 40
FK_TOL_POS = 1e-6  # [m]
FK_TOL_ROT = 1e-6  # [rad]
PEERS = ("pybullet", "ikpy", "mink", "pink", "rtb-lm", "trac-ik", "eaik", "ik-geo", "frankik", "pyroki")
CLOSED_FORM_PEERS = ("eaik", "ik-geo", "frankik")  # every solution of a pose; at the start's q7 on a 7-joint arm
ITERATIVE_PEERS = tuple(p for p in PEERS if p not in CLOSED_FORM_PEERS)
HINTS = {
    "pybullet": "pip install pybullet",
    "ikpy": "pip install 'ikbench[peers]'",
    "mink": "pip install 'ikbench[peers]'",
    "pink": "pip install 'ikbench[peers]'",
    "rtb-lm": "pip install 'ikbench[peers]'",
    "trac-ik": "pip install 'ikbench[peers]'",
    "eaik": "pip install 'ikbench[peers]'",
    "ik-geo": "pip install 'ikbench[peers]'",
    "frankik": "pip install 'ikbench[peers]'",
    "pyroki": "pip install 'ikbench[pyroki]'",
}


def installed(module: str) -> bool:
    """Whether ``module`` can be imported, asked of its top-level package first: find_spec of a
    dotted name imports the parent, and raises instead of answering when the parent is missing."""
    top = module.split(".", 1)[0]
    try:
        return importlib.util.find_spec(top) is not None and importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def need(module: str):
    """Import a peer package, or skip the test saying which package of the peers extra is missing."""
    if not installed(module):
        pytest.skip(f"{module} not installed (pip install 'ikbench[peers]')")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return importlib.import_module(module)


def configs(robot, n=N_CONFIGS, seed=7):
    return robot.random_q(np.random.default_rng(seed), n)


def deviation(kin, Q, fk):
    """Largest position [m] and rotation [rad] deviation of fk(q) -> (p, R) from MuJoCo's FK over Q."""
    dp = dr = 0.0
    for q in Q:
        p0, R0 = kin.fk(q)
        p, R = fk(q)
        dp = max(dp, float(np.linalg.norm(np.asarray(p) - p0)))
        dr = max(dr, float(robots.rotation_angle(np.asarray(R) @ R0.T)))
    return dp, dr


# --- the URDF generator ------------------------------------------------------------------


@pytest.mark.parametrize("name", ARMS)
def test_shipped_urdf_equals_generator_output(name):
    """robots/models/<name>.urdf is exactly what robots.urdf.to_urdf writes from the MJCF now."""
    assert shipped_path(name).read_text() == to_urdf(robots.load(name))


@pytest.mark.parametrize("name", ARMS)
def test_urdf_loaded_by_mujoco_has_the_mjcf_kinematics(name):
    """MuJoCo loading the shipped URDF (ee_site='ee', a link) gives the MJCF's FK, limits and home frame."""
    mjcf = robots.load(name)
    urdf = robots.load(urdf_path(mjcf), ee_site=EE_LINK)
    assert urdf.dof == mjcf.dof
    assert urdf.joint_names == mjcf.joint_names
    np.testing.assert_array_equal(urdf.joint_limits, mjcf.joint_limits)
    np.testing.assert_array_equal(urdf.velocity_limits, mjcf.velocity_limits)  # read from <limit velocity>
    assert urdf.continuous == mjcf.continuous and urdf.prismatic == mjcf.prismatic
    joints = {j.get("name"): j for j in ET.parse(urdf_path(mjcf)).getroot().iter("joint")}
    for i, jn in enumerate(mjcf.joint_names):
        limit = joints[jn].find("limit")
        assert float(limit.get("velocity")) == mjcf.velocity_limits[i]
        if mjcf.continuous[i]:  # no range in the file; the robot's (-pi, pi) on both sides
            assert joints[jn].get("type") == "continuous" and limit.get("lower") is None
        else:
            assert (float(limit.get("lower")), float(limit.get("upper"))) == tuple(mjcf.joint_limits[i])
    dp, dr = deviation(mjcf.kinematics(), configs(mjcf), urdf.kinematics().fk)
    assert dp <= 1e-12 and dr <= 1e-12


def test_rpy_round_trip_including_gimbal_lock():
    """rpy_to_matrix(matrix_to_rpy(R)) == R for random rotations and at pitch = +-pi/2."""
    rng = np.random.default_rng(3)
    Rs = [robots.so3_exp(rng.normal(size=3) * 2.0) for _ in range(200)]
    Rs += [rpy_to_matrix((0.3, s * np.pi / 2, -1.1)) for s in (1, -1)]
    for R in Rs:
        np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(R)), R, atol=2e-15)
    np.testing.assert_allclose(rpy_to_matrix((0.1, 0.2, 0.3)),
                               robots.so3_exp((0, 0, 0.3)) @ robots.so3_exp((0, 0.2, 0)) @ robots.so3_exp((0.1, 0, 0)),
                               atol=1e-15)


ANCHORED = """<mujoco model="anchored">
  <compiler angle="radian"/>
  <worldbody>
    <body name="a" pos="0.1 0.2 0.3" euler="0.3 -0.2 0.5">
      <inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.01"/>
      <joint name="j1" axis="0 1 1" pos="0.05 0 0.02" range="-2 2"/>
      <body name="b" pos="0.4 0 0">
        <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.02 0.03"/>
        <joint name="j2" axis="1 0 0" range="-1 1.5"/>
        <joint name="j3" type="slide" axis="0 0 1" range="-0.1 0.2"/>
        <site name="tool" pos="0.1 0.02 0" euler="0.1 0.2 0.3"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_urdf_of_offset_axes_and_multi_joint_bodies_keeps_fk(tmp_path):
    """A hinge off the body origin, a skew axis, two joints in one body and a slide survive the URDF round trip."""
    path = tmp_path / "anchored.xml"
    path.write_text(ANCHORED)
    mjcf = robots.load(path, ee_site="tool")
    out = tmp_path / "anchored.urdf"
    out.write_text(to_urdf(mjcf))
    urdf = robots.load(out, ee_site=EE_LINK)
    assert urdf.dof == 3
    dp, dr = deviation(mjcf.kinematics(), configs(mjcf, 50), urdf.kinematics().fk)
    assert dp <= 1e-12 and dr <= 1e-12


def test_urdf_refuses_a_joint_with_a_reference_position(tmp_path):
    """A joint with MuJoCo ref != 0 turns by q - ref, which URDF cannot say: ModelError naming it."""
    path = tmp_path / "ref.xml"
    path.write_text(ANCHORED.replace('name="j2" axis="1 0 0"', 'name="j2" axis="1 0 0" ref="0.25"'))
    with pytest.raises(ModelError) as err:
        to_urdf(robots.load(path, ee_site="tool"))
    assert str(err.value) == ("joint 'j2' of ref.xml has reference position 0.25; URDF joints turn from 0, "
                              "so it cannot be written as URDF")


def test_urdf_path_writes_a_generated_file_for_a_user_model(tmp_path):
    """A robot that is not built in gets its URDF written once, under a content-hash name."""
    path = tmp_path / "anchored.xml"
    path.write_text(ANCHORED)
    robot = robots.load(path, ee_site="tool")
    first = urdf_path(robot)
    assert first.read_text() == to_urdf(robot)
    assert urdf_path(robot) == first
    assert urdf_path(robots.load("panda")) == shipped_path("panda")


# --- FK of the URDF in each peer against MuJoCo ---------------------------------------------


def pybullet_fk(robot):
    p = need("pybullet")
    client = p.connect(p.DIRECT)
    body = p.loadURDF(str(urdf_path(robot)), useFixedBase=True, physicsClientId=client)
    joints, ee = {}, None
    for i in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, i, physicsClientId=client)
        if info[2] != p.JOINT_FIXED:
            joints[info[1].decode()] = i
        if info[12].decode() == EE_LINK:
            ee = i
    order = [joints[n] for n in robot.joint_names]

    def fk(q):
        for j, v in zip(order, q):
            p.resetJointState(body, j, float(v), physicsClientId=client)
        s = p.getLinkState(body, ee, computeForwardKinematics=True, physicsClientId=client)
        return s[4], np.reshape(p.getMatrixFromQuaternion(s[5]), (3, 3))

    return fk, lambda: p.disconnect(physicsClientId=client)


def ikpy_fk(robot):
    chain_mod = need("ikpy.chain")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        probe = chain_mod.Chain.from_urdf_file(str(urdf_path(robot)), base_elements=["base"])
        mask = [link.joint_type != "fixed" for link in probe.links]
        chain = chain_mod.Chain.from_urdf_file(str(urdf_path(robot)), base_elements=["base"], active_links_mask=mask)
    active = np.flatnonzero(mask)
    names = [chain.links[i].name for i in active]
    order = [names.index(n) for n in robot.joint_names]

    def fk(q):
        full = np.zeros(len(chain.links))
        full[active[order]] = q
        T = chain.forward_kinematics(full)
        return T[:3, 3], T[:3, :3]

    return fk, lambda: None


def pinocchio_fk(robot):
    pin = need("pinocchio")
    model = pin.buildModelFromUrdf(str(urdf_path(robot)))
    data = model.createData()
    frame = model.getFrameId(EE_LINK)
    idx = [model.idx_qs[model.getJointId(n)] for n in robot.joint_names]
    # pinocchio writes a continuous joint as (cos q, sin q), two coordinates
    turns = [model.nqs[model.getJointId(n)] == 2 for n in robot.joint_names]

    def fk(q):
        x = pin.neutral(model)
        for i, v, turn in zip(idx, q, turns):
            if turn:
                x[i], x[i + 1] = np.cos(v), np.sin(v)
            else:
                x[i] = v
        pin.framesForwardKinematics(model, data, x)
        T = data.oMf[frame]
        return T.translation.copy(), T.rotation.copy()

    return fk, lambda: None


def rtb_fk(robot):
    rtb = need("roboticstoolbox")
    from roboticstoolbox.models.URDF.URDFRobot import URDF_read

    links, name, _ = URDF_read(str(urdf_path(robot)))
    ets = rtb.Robot(links, name=name).ets(end=EE_LINK)
    perm = [link.qindex for link in robot.chain().links if link.joint != "fixed"]

    def fk(q):
        T = ets.fkine(np.asarray(q)[perm]).A
        return T[:3, 3], T[:3, :3]

    return fk, lambda: None


def tracik_fk(robot):
    pytracik = need("pytracik")
    solver = pytracik.TRAC_IK("base", EE_LINK, urdf_path(robot).read_text(), 0.005, 1e-5, pytracik.SolveType.Speed)
    perm = [link.qindex for link in robot.chain().links if link.joint != "fixed"]

    def fk(q):
        T = pytracik.fk(solver, np.asarray(q, dtype=float)[perm])
        return T[:3, 3], T[:3, :3]

    return fk, lambda: None


FK_PEERS = {"pybullet": pybullet_fk, "ikpy": ikpy_fk, "pinocchio": pinocchio_fk, "rtb": rtb_fk, "trac-ik": tracik_fk}


@pytest.mark.parametrize("peer", sorted(FK_PEERS))
@pytest.mark.parametrize("name", ARMS)
def test_urdf_fk_in_peer_agrees_with_mujoco(name, peer):
    """FK of the shipped URDF in pybullet, ikpy, pinocchio, rtb and TRAC-IK (KDL) is MuJoCo's to 1e-6 m and
    1e-6 rad."""
    robot = robots.load(name)
    fk, close = FK_PEERS[peer](robot)
    try:
        dp, dr = deviation(robot.kinematics(), configs(robot), fk)
    finally:
        close()
    assert dp <= FK_TOL_POS, f"{peer} on {name}: position deviation {dp:.3g} m"
    assert dr <= FK_TOL_ROT, f"{peer} on {name}: rotation deviation {dr:.3g} rad"


# --- the adapters ---------------------------------------------------------------------------


def peer_or_skip(name):
    ok, hint = solvers.available(name)
    if not ok:
        pytest.skip(f"peer {name!r} not installed ({hint})")
    return solvers.make(name)


def reachable_cases(robot, n, seed):
    """n targets FK(q_t) with starts q_t + 0.3 rad noise, clipped to the limits."""
    rng = np.random.default_rng(seed)
    kin = robot.kinematics()
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    out = []
    for _ in range(n):
        qt = robot.random_q(rng)
        p, R = kin.fk(qt)
        out.append((robots.Pose(p, R), np.clip(qt + rng.normal(scale=0.3, size=robot.dof), lo, hi)))
    return out


def test_peer_group_lists_exactly_the_ten_adapters():
    """solvers.GROUPS['peers'] is the ten adapters, each flagged peer = True and of family peer, none of the
    project's own."""
    assert solvers.GROUPS["peers"]() == sorted(PEERS)
    assert all(solvers.get_class(n).peer and solvers.get_class(n).family == "peer" for n in PEERS)
    assert not set(PEERS) & set(solvers.GROUPS["own"]())


@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
@pytest.mark.parametrize("peer", ITERATIVE_PEERS)
def test_peer_solves_reachable_targets_checked_by_mujoco_fk(peer, robot_name):
    """Each available iterative peer reaches targets near its start; the pose is checked by MuJoCo FK, not the
    peer's flag (the closed-form peers: tests/test_peers_reference.py)."""
    solver = peer_or_skip(peer)
    robot = robots.load(robot_name)
    kin = robot.kinematics()
    check = robot.kinematics()
    for target, q0 in reachable_cases(robot, 4, seed=11):
        res = solver.solve(kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, seed=0)
        assert res.q.shape == (robot.dof,) and np.all(np.isfinite(res.q))
        p, R = check.fk(res.q)
        pos = np.linalg.norm(target.p - p)
        rot = robots.rotation_angle(target.R @ R.T)
        assert pos <= 1e-4 and rot <= 1e-3, f"{peer}: {res.status} pos {pos:.3g} m rot {rot:.3g} rad"
        assert res.status == "converged" and res.success
        assert res.pos_err == pytest.approx(pos, abs=1e-12) and res.rot_err == pytest.approx(rot, abs=1e-9)
        if res.history is not None:
            assert res.history.shape[1] == 3 and np.all(np.isfinite(res.history))
            assert res.history[-1, 0] == pytest.approx(pos, abs=1e-9)


@pytest.mark.parametrize("peer", ["ikpy", "mink", "pink", "rtb-lm"])
def test_limit_respecting_peers_return_q_within_limits(peer):
    """ikpy (bounds), mink and pink (ConfigurationLimit) and rtb-lm (rejects violations) keep the limits."""
    solver = peer_or_skip(peer)
    robot = robots.load("panda")
    kin = robot.kinematics()
    rng = np.random.default_rng(5)
    lo, hi = robot.joint_limits[:, 0] - 2e-6, robot.joint_limits[:, 1] + 2e-6
    for _ in range(4):
        p, R = kin.fk(robot.random_q(rng))
        res = solver.solve(kin, robots.Pose(p, R), robot.random_q(rng), max_iters=100, seed=1)
        assert np.all(res.q >= lo) and np.all(res.q <= hi), f"{peer}: {res.q}"


def test_unreachable_target_is_not_reported_as_success():
    """A target 3 m away ends every available peer with success False and a non-converged status (a closed
    form's "unreachable")."""
    robot = robots.load("panda")
    kin = robot.kinematics()
    target = robots.Pose(np.array([3.0, 0.0, 0.5]), np.eye(3))
    ran = 0
    for peer in PEERS:
        if not solvers.available(peer)[0]:
            continue
        res = solvers.make(peer).solve(kin, target, robot.home, max_iters=60, seed=0)
        allowed = ("unreachable",) if peer in CLOSED_FORM_PEERS else ("max_iters", "error")
        assert not res.success and res.status in allowed, (peer, res.status)
        assert np.all(np.isfinite(res.q))
        assert res.pos_err > 1.0 if res.answered else np.isnan(res.pos_err), peer  # rtb-lm keeps no answer
        ran += 1
    if not ran:
        pytest.skip("no peer installed (pip install 'ikbench[peers]')")


def test_rtb_restarts_are_seeded():
    """rtb-lm's own restarts come from the seed: the same seed gives the same q, another seed another q."""
    solver = peer_or_skip("rtb-lm")
    robot = robots.load("panda")
    kin = robot.kinematics()
    rng = np.random.default_rng(21)
    restarted = 0
    for _ in range(30):
        p, R = kin.fk(robot.random_q(rng))
        target, q0 = robots.Pose(p, R), robot.random_q(rng)
        a = solver.solve(kin, target, q0, seed=4)
        if a.restarts == 0 or not a.success:
            continue
        b = solver.solve(kin, target, q0, seed=4)
        np.testing.assert_array_equal(a.q, b.q)
        assert (a.iterations, a.restarts) == (b.iterations, b.restarts)
        c = solver.solve(kin, target, q0, seed=5)
        assert not np.array_equal(a.q, c.q)
        restarted += 1
    assert restarted >= 2, "no target needed a restart: the test checks nothing"


def test_rtb_failed_solve_returns_the_start_after_slimit_searches():
    """Out of reach: every one of rtb's slimit searches fails; restarts = slimit - 1 and q is the start."""
    solver = peer_or_skip("rtb-lm")
    robot = robots.load("panda")
    kin = robot.kinematics()
    far = robots.Pose(np.array([0.95, 0.0, 0.1]), np.eye(3))
    d = solver.solve(kin, far, robot.home, seed=4)
    assert d.restarts == 99 and not d.success  # rtb's default slimit, 100
    np.testing.assert_array_equal(d.q, robot.home)
    e = solvers.make("rtb-lm", slimit=4).solve(kin, far, robot.home, max_iters=120, seed=4)
    assert e.restarts == 3 and not e.success


def test_rtb_for_searches_sets_its_searches_and_iterations():
    """for_searches(s, n): rtb itself makes at most s searches of n iterations each; one search gets the
    whole cap; a failed solve reports no answer (ik_LM returns a random restart point, not an iterate)."""
    solver = peer_or_skip("rtb-lm")
    robot = robots.load("panda")
    kin = robot.kinematics()
    variant = solver.for_searches(3, 20)
    assert (variant.slimit, variant.ilimit) == (3, 20)
    assert (solver.for_searches(1, 200).ilimit, solver.for_searches(1, 200).slimit) == (200, 1)
    far = robots.Pose(np.array([0.95, 0.0, 0.1]), np.eye(3))
    res = variant.solve(kin, far, robot.home, max_iters=20, seed=1)
    assert res.restarts == 2 and not res.success and not res.answered
    assert np.array_equal(res.q, robot.home) and np.isnan(res.pos_err)
    assert res.iterations <= 3 * (20 + 1)  # rtb counts one more per failed search
    rng = np.random.default_rng(3)
    for _ in range(20):
        p, R = kin.fk(robot.random_q(rng))
        res = variant.solve(kin, robots.Pose(p, R), robot.random_q(rng), max_iters=20, seed=2)
        assert 0 <= res.restarts <= 2
        assert res.answered == res.success


def test_rtb_with_a_seed_is_deterministic_across_calls():
    """Two solves with one seed, with other rtb calls between them, give the same answer to the bit."""
    solver = peer_or_skip("rtb-lm")
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    cases = reachable_cases(robot, 8, seed=9)
    first = [solver.solve(kin, t, q0, max_iters=15, seed=i) for i, (t, q0) in enumerate(cases)]
    solver.solve(kin, cases[0][0], cases[0][1], max_iters=15)  # unseeded, between the two rounds
    again = [solver.solve(kin, t, q0, max_iters=15, seed=i) for i, (t, q0) in enumerate(cases)]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.q, b.q)
        assert (a.status, a.iterations, a.restarts) == (b.status, b.iterations, b.restarts)


def test_rtb_tolerance_implies_the_benchmark_tolerance():
    """rtb-lm's tol 1/2 min(tol_pos, tol_rot)^2 on 1/2 |e|^2: a converged answer meets both tolerances."""
    solver = peer_or_skip("rtb-lm")
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    for target, q0 in reachable_cases(robot, 6, seed=2):
        res = solver.solve(kin, target, q0, tol_pos=1e-5, tol_rot=1e-4, seed=0)
        assert res.success and res.pos_err <= 1e-5 and res.rot_err <= 1e-4


@pytest.mark.parametrize("peer", ["mink", "pink", "ikpy", "pybullet"])
def test_peer_history_starts_at_q0_error_and_ends_at_the_answer(peer):
    """Where a peer exposes its iterations, history row 0 is q0's error and the last row the answer's."""
    solver = peer_or_skip(peer)
    robot = robots.load("panda")
    kin = robot.kinematics()
    (target, q0), = reachable_cases(robot, 1, seed=8)
    res = solver.solve(kin, target, q0, record=True, seed=0)
    p, R = kin.fk(q0)
    assert res.history is not None and len(res.history) == res.iterations + 1
    assert res.history[0, 0] == pytest.approx(np.linalg.norm(target.p - p), abs=1e-12)
    assert res.history[-1, 0] == pytest.approx(res.pos_err, abs=1e-9)
    assert res.max_dq_norm > 0.0
    assert solver.solve(kin, target, q0, record=False, seed=0).history is None


def test_peer_models_are_built_once_per_robot():
    """An adapter builds its library's model on the first solve of a robot and reuses it after."""
    solver = peer_or_skip("pink")
    robot = robots.load("panda")
    (target, q0), = reachable_cases(robot, 1, seed=1)
    solver.solve(robot.kinematics(), target, q0)
    model = solver.model_for(robot.kinematics())
    solver.solve(robot.kinematics(), target, q0)
    assert solver.model_for(robot.kinematics()) is model
    assert solver.model_for(robots.load("panda").kinematics()) is not model


# the robots each peer's prepare/finish is checked on: the Panda, and the planar arm where the peer solves it
# (the 6- and 7-joint closed forms and the full-pose PyRoki do not: the UR5e instead; frankik: the Panda only)
PREPARE_CASES = [(p, r) for p in PEERS if p != "trac-ik"
                 for r in ("panda", {"eaik": "ur5e", "ik-geo": "ur5e", "pyroki": "ur5e", "frankik": None}.get(p, "planar2"))
                 if r is not None]


@pytest.mark.parametrize("peer, robot_name", PREPARE_CASES)
def test_prepare_then_finish_of_call_equals_solve(peer, robot_name):
    """finish(call(None)) of prepare is solve's answer: q to the bit, status, iterations, restarts and history;
    a call made again, or after another target was prepared, gives it again. (TRAC-IK races two threads
    against a wall-clock timeout, so its answers need not repeat: tests/test_peers_reference.py.)"""
    solver = peer_or_skip(peer)
    robot = robots.load(robot_name)
    kin = robot.kinematics()
    assert solver.supports(kin) == (True, "")
    cases = reachable_cases(robot, 4, seed=13)
    for i, (target, q0) in enumerate(cases):
        for record in (False, True):
            ref = solver.solve(kin, target, q0, max_iters=60, seed=i, record=record)
            call, finish = solver.prepare(kin, target, q0, max_iters=60, seed=i, record=record)
            other = solver.prepare(kin, cases[i - 1][0], cases[i - 1][1], max_iters=60, seed=i)
            answers = [finish(call(None))]
            other[1](other[0](None))
            answers.append(finish(call(None)))
            for res in answers:
                np.testing.assert_array_equal(res.q, ref.q)
                assert (res.status, res.success, res.iterations, res.restarts) == \
                    (ref.status, ref.success, ref.iterations, ref.restarts)
                assert (res.pos_err, res.rot_err, res.message) == (ref.pos_err, ref.rot_err, ref.message)
                if ref.history is None:
                    assert res.history is None
                else:
                    np.testing.assert_array_equal(res.history, ref.history)
                if ref.solutions is None:
                    assert res.solutions is None
                else:
                    np.testing.assert_array_equal(res.solutions, ref.solutions)


def test_pybullet_nullspace_needs_the_dls_solver():
    """pybullet applies its null space only in DLS: limits='nullspace' with solver='sdls' is refused."""
    from robots.errors import InputError

    with pytest.raises(InputError, match="needs solver='dls'"):
        solvers.get_class("pybullet")(limits="nullspace", solver="sdls")


def test_pybullet_limit_lists_are_in_pybullet_joint_order():
    """The four null-space lists have one entry per movable joint, in pybullet's order."""
    solver = peer_or_skip("pybullet")
    robot = robots.load("panda")
    body = solver.model_for(robot.kinematics())
    assert len(body.lower) == len(body.upper) == len(body.ranges) == robot.dof
    for i, k in enumerate(body.order):
        assert (body.lower[k], body.upper[k]) == tuple(robot.joint_limits[i])


@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
def test_pybullet_limit_modes_measured_inside_the_limits(robot_name):
    """pybullet's default mode: the rate of converged answers inside the joint limits, as measured in
    results/adapters.md (40 reachable targets; limits='ignore' is the default because pybullet's null
    space, its only limit handling, neither converges to the tolerance nor keeps q inside the limits)."""
    need("pybullet")
    from harness.task import suites

    robot = robots.load(robot_name)
    kin = robot.kinematics()
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    assert solvers.make("pybullet").limits == "ignore"
    counts = {}
    for mode in ("ignore", "nullspace"):
        solver = solvers.make("pybullet", limits=mode)
        conv = inside = 0
        for t in suites.make("reachable", robot, 40, seed=0):
            res = solver.solve(kin, t.target, t.q0, max_iters=200, seed=t.seed, record=False)
            if res.status == "converged":
                conv += 1
                inside += bool(np.all(res.q >= lo) and np.all(res.q <= hi))
        counts[mode] = (conv, inside)
    assert counts["nullspace"] == (0, 0), counts  # the null-space pull leaks into the task: no answer converges
    conv, inside = counts["ignore"]
    assert conv >= 30 and 5 <= inside < conv, counts  # most converge; many of those outside the limits


MISSING = {"pybullet": "pybullet", "ikpy": "ikpy", "mink": "mink", "pink": "pink", "rtb-lm": "roboticstoolbox",
           "trac-ik": "pytracik", "eaik": "eaik", "ik-geo": "ik_geo", "frankik": "frankik", "pyroki": "pyroki"}


@pytest.mark.parametrize("peer", PEERS)
def test_missing_peer_package_is_reported_with_its_pip_command(peer, monkeypatch):
    """With the peer's package unimportable, available() is (False, pip command) and solve raises saying so.

    The message names the first of the adapter's imports that fails: the blocked package, or one
    it is checked after that is not installed here either (pink's adapter imports pinocchio first).
    """
    module = MISSING[peer]
    cls = solvers.get_class(peer)
    first_missing = next(m for m in getattr(cls, "MODULES", (module,)) if m == module or not installed(m))
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` raise ImportError
    assert cls.available() == (False, HINTS[peer])
    robot = robots.load("planar2")
    with pytest.raises(PeerUnavailableError) as err:
        cls().solve(robot.kinematics(), robots.Pose(np.array([1.0, 0.5, 0.0]), np.eye(3)), robot.home)
    assert str(err.value) == f"solver {peer!r} needs {first_missing}, which is not installed; {HINTS[peer]}"


def test_import_solvers_works_without_any_peer_package():
    """`import solvers` never imports a peer library: with all of them blocked it imports and lists them."""
    code = (
        "import sys\n"
        "for m in ('pybullet', 'ikpy', 'mink', 'pinocchio', 'pink', 'roboticstoolbox', 'pytracik', 'eaik', 'ik_geo',\n"
        "          'frankik', 'pyroki'):\n"
        "    sys.modules[m] = None\n"
        "import solvers\n"
        "print(sorted(n for n in solvers.GROUPS['peers']() if not solvers.available(n)[0]))\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(sorted(PEERS))


def test_urdf_peers_do_not_support_a_robot_urdf_cannot_describe(tmp_path):
    """A joint with a reference position: the URDF-based peers say why they skip it; mink, on the MJCF, runs."""
    path = tmp_path / "ref.xml"
    path.write_text(ANCHORED.replace('name="j2" axis="1 0 0"', 'name="j2" axis="1 0 0" ref="0.25"'))
    kin = robots.load(path, ee_site="tool").kinematics()
    why = ("joint 'j2' of ref.xml has reference position 0.25; URDF joints turn from 0, "
           "so it cannot be written as URDF")
    for peer in ("pybullet", "ikpy", "pink", "rtb-lm", "trac-ik", "pyroki"):
        assert solvers.make(peer).supports(kin) == (False, why)
    assert solvers.make("mink").supports(kin) == (True, "")
