"""The built-in robots' attributes, published limits, and the kinematics object's hot-path contract."""

from __future__ import annotations

import tracemalloc
import zlib

import mujoco
import numpy as np
import pytest

import robots

ROBOTS = robots.names()
DOF = {"planar2": 2, "planar3": 3, "ur5e": 6, "panda": 7, "iiwa7": 7, "iiwa14": 7, "gen3": 7, "ur5e-rail": 7, "scara": 4}
TWO_PI = 2 * np.pi


def rng_for(name: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(name.encode()))


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request) -> robots.Robot:
    return robots.load(request.param)


def test_names_are_the_builtin_robots():
    """robots.names() lists the eight robots of the design, sorted."""
    assert robots.names() == ["gen3", "iiwa14", "iiwa7", "panda", "planar2", "planar3", "scara", "ur5e", "ur5e-rail"]
    assert sorted(DOF) == robots.names()


def test_robot_attributes_have_their_shapes(robot):
    """dof, joint_limits (dof, 2), velocity_limits (dof,), home (dof,), joint names, the ee site."""
    n = DOF[robot.name]
    assert robot.dof == n == robot.model.nq == robot.model.nv
    assert robot.joint_limits.shape == (n, 2)
    assert robot.velocity_limits.shape == (n,)
    assert robot.home.shape == (n,)
    assert len(robot.joint_names) == n and len(set(robot.joint_names)) == n
    assert mujoco.mj_id2name(robot.model, mujoco.mjtObj.mjOBJ_SITE, robot.site_id) == "ee"
    assert robot.ee_site == "ee"
    assert robot.path == robots.robot.MODELS / f"{robot.name}.xml"
    assert repr(robot) == f"Robot({robot.name!r}, dof={n})"


def test_limits_are_ordered_and_home_is_strictly_inside(robot):
    """lower < upper for every joint; the MJCF's home keyframe lies strictly inside (it is not clipped)."""
    lo, hi = robot.joint_limits.T
    assert np.all(lo < hi)
    assert np.all(robot.velocity_limits > 0) and np.all(np.isfinite(robot.velocity_limits))
    assert np.all(lo < robot.home) and np.all(robot.home < hi)
    key = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_KEY, "home")
    assert key >= 0
    np.testing.assert_array_equal(robot.home, robot.model.key_qpos[key])


def test_constant_arrays_are_read_only(robot):
    """joint_limits, velocity_limits and home cannot be modified in place by a caller."""
    for a in (robot.joint_limits, robot.velocity_limits, robot.home):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.0


def test_task_rows_and_position_only(robot):
    """Planar arms use (x, y) and ignore rotation; the SCARA position and yaw; the 6- and 7-DoF arms the
    full pose. No built-in arm has a note: each states its home and task."""
    planar = robot.name.startswith("planar")
    rows = (0, 1) if planar else (0, 1, 2, 5) if robot.name == "scara" else (0, 1, 2, 3, 4, 5)
    assert robot.task_rows == rows
    assert robot.position_only is planar
    assert robot.notes == () and robot.locked == {}


def test_panda_has_frankas_official_limits():
    """Panda joint and velocity limits are the ones in Franka's FCI documentation."""
    r = robots.load("panda")
    q_min = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    q_max = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    np.testing.assert_array_equal(r.joint_limits[:, 0], q_min)
    np.testing.assert_array_equal(r.joint_limits[:, 1], q_max)
    np.testing.assert_array_equal(r.velocity_limits, [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


def test_iiwa7_has_kukas_limits():
    """iiwa7: +-170/120/170/120/170/120/175 deg and 98/98/100/130/140/180/180 deg/s (KUKA's data sheet)."""
    r = robots.load("iiwa7")
    deg = np.deg2rad([170, 120, 170, 120, 170, 120, 175])
    np.testing.assert_allclose(r.joint_limits, np.stack([-deg, deg], axis=1), rtol=0, atol=1e-11)
    np.testing.assert_allclose(r.velocity_limits, np.deg2rad([98, 98, 100, 130, 140, 180, 180]), rtol=0, atol=1e-4)


def test_iiwa14_has_kukas_limits():
    """iiwa14: the same joint ranges, and 85/85/100/75/130/135/135 deg/s (KUKA's data sheet of the R820)."""
    r = robots.load("iiwa14")
    deg = np.deg2rad([170, 120, 170, 120, 170, 120, 175])
    np.testing.assert_allclose(r.joint_limits, np.stack([-deg, deg], axis=1), rtol=0, atol=1e-11)
    np.testing.assert_allclose(r.velocity_limits, np.deg2rad([85, 85, 100, 75, 130, 135, 135]), rtol=0, atol=1e-4)


@pytest.mark.parametrize("name,d1,d3,d5", [("iiwa7", 0.34, 0.40, 0.40), ("iiwa14", 0.36, 0.42, 0.40)])
def test_the_iiwas_have_kukas_published_lengths(name, d1, d3, d5):
    """The shoulder is d1 above the base, the elbow d3 past it, the wrist d5 past that, and the flange
    0.126 m past the wrist: the R800's 0.34, 0.40, 0.40 m and the R820's 0.36, 0.42, 0.40 m."""
    r = robots.load(name)
    kin = r.kinematics()
    d = kin.data
    kin.fk(np.zeros(7))  # straight up: every length along z
    anchors = [float(d.xanchor[j][2]) for j in r.joint_ids]
    np.testing.assert_allclose(anchors[1], d1, rtol=0, atol=1e-12)  # joint 2 meets the shoulder
    np.testing.assert_allclose(anchors[3] - anchors[1], d3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(anchors[5] - anchors[3], d5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.fk(np.zeros(7))[0], (0, 0, d1 + d3 + d5 + 0.126), rtol=0, atol=1e-12)


def test_ur5e_has_urs_limits():
    """ur5e: +-2 pi on every joint but the elbow, which has +-pi; pi rad/s everywhere."""
    r = robots.load("ur5e")
    half = np.array([TWO_PI, TWO_PI, np.pi, TWO_PI, TWO_PI, TWO_PI])
    np.testing.assert_allclose(r.joint_limits, np.stack([-half, half], axis=1), rtol=0, atol=1e-13)
    np.testing.assert_allclose(r.velocity_limits, np.pi, rtol=0, atol=1e-13)


def test_random_q_is_seeded_and_within_limits(robot):
    """random_q draws (dof,) or (n, dof) inside the limits and repeats with the same seed."""
    q = robot.random_q(rng_for(robot.name))
    Q = robot.random_q(rng_for(robot.name), 500)
    assert q.shape == (robot.dof,) and Q.shape == (500, robot.dof)
    np.testing.assert_array_equal(Q, robot.random_q(rng_for(robot.name), 500))
    assert np.all(Q >= robot.joint_limits[:, 0]) and np.all(Q <= robot.joint_limits[:, 1])
    kin = robot.kinematics()
    assert all(kin.within_limits(x) for x in Q)
    assert not kin.within_limits(robot.joint_limits[:, 1] + 1e-6)
    assert not kin.within_limits(robot.joint_limits[:, 0] - 1e-6)


def test_kinematics_mirrors_the_robot(robot):
    """The kinematics object carries the robot's dof, limits, home, task rows and model."""
    kin = robot.kinematics()
    assert kin.robot is robot and kin.model is robot.model
    assert kin.dof == robot.dof and kin.task_rows == robot.task_rows and kin.position_only == robot.position_only
    assert kin.joint_limits is robot.joint_limits and kin.velocity_limits is robot.velocity_limits
    assert kin.home is robot.home
    assert robot.kinematics().data is not kin.data  # each kinematics object owns its MjData


def test_chain_is_a_tree_of_links_covering_every_joint(robot):
    """Each link's parent precedes it; every joint coordinate appears exactly once; constants are frozen."""
    chain = robot.chain()
    assert robot.chain() is chain
    assert chain.dof == robot.dof
    for i, link in enumerate(chain.links):
        assert -1 <= link.parent < i
        assert link.joint in ("hinge", "slide", "fixed")
        assert link.R.shape == (3, 3) and link.pos.shape == (3,)
        np.testing.assert_allclose(link.R @ link.R.T, np.eye(3), atol=1e-12)
        assert not link.pos.flags.writeable and not link.R.flags.writeable
    joints = sorted(l.qindex for l in chain.links if l.joint != "fixed")
    assert joints == list(range(robot.dof))
    for link in chain.links:
        if link.joint != "fixed":
            assert abs(np.linalg.norm(link.axis) - 1.0) < 1e-12


class StageSpy:
    """Records which MuJoCo functions run, and fails on those the kinematics must never call."""

    STAGES = ("mj_kinematics", "mj_comPos", "mj_jacSite")
    FORBIDDEN = ("mj_forward", "mj_step", "mj_fwdPosition", "mj_comVel", "mj_jac", "mj_jacBody")

    def __init__(self, monkeypatch):
        self.calls: list[str] = []
        self.new_data = 0
        for name in self.STAGES:
            real = getattr(mujoco, name)
            monkeypatch.setattr(mujoco, name, self._recording(name, real))
        for name in self.FORBIDDEN:
            monkeypatch.setattr(mujoco, name, self._forbidden(name))
        real_data = mujoco.MjData

        def new_data(*a, **k):
            self.new_data += 1
            return real_data(*a, **k)

        monkeypatch.setattr(mujoco, "MjData", new_data)

    def _recording(self, name, real):
        def f(*a, **k):
            self.calls.append(name)
            return real(*a, **k)
        return f

    @staticmethod
    def _forbidden(name):
        def f(*a, **k):
            raise AssertionError(f"the kinematics called mujoco.{name}")
        return f


def test_kinematics_runs_only_the_stages_it_needs(robot, monkeypatch):
    """fk runs mj_kinematics alone; jacobian adds mj_comPos and mj_jacSite; no mj_forward, no new MjData."""
    kin = robot.kinematics()
    spy = StageSpy(monkeypatch)
    q = robot.home
    kin.fk(q)
    assert spy.calls == ["mj_kinematics"]
    spy.calls.clear()
    kin.jacobian(q)
    assert spy.calls == ["mj_kinematics", "mj_comPos", "mj_jacSite"]
    spy.calls.clear()
    kin.fk_jacobian(q)
    assert spy.calls == ["mj_kinematics", "mj_comPos", "mj_jacSite"]
    kin.manipulability(q)
    assert spy.new_data == 0


def test_kinematics_reuses_one_mjdata_and_its_buffers(robot):
    """The MjData and its qpos and site buffers are the same objects and addresses across calls."""
    kin = robot.kinematics()
    data = kin.data
    qpos_ptr = data.qpos.ctypes.data
    site_ptr = data.site_xpos.ctypes.data
    for q in robot.random_q(rng_for(robot.name), 20):
        kin.fk(q)
        kin.jacobian(q)
        kin.fk_jacobian(q)
    assert kin.data is data
    assert data.qpos.ctypes.data == qpos_ptr and data.site_xpos.ctypes.data == site_ptr
    np.testing.assert_array_equal(data.qpos, q)


def test_kinematics_calls_allocate_no_model_sized_memory(robot):
    """One fk/jacobian call allocates a few hundred bytes (its results), far below one MjData."""
    kin = robot.kinematics()
    q = robot.home.copy()
    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        scratch = mujoco.MjData(robot.model)  # held, so that its size is still traced
        mjdata_bytes = tracemalloc.get_traced_memory()[0] - base
        del scratch
        for f in (kin.fk, kin.jacobian, kin.fk_jacobian):
            f(q)  # warm up
            tracemalloc.reset_peak()
            base, _ = tracemalloc.get_traced_memory()
            for _ in range(50):
                f(q)
            now, peak = tracemalloc.get_traced_memory()
            assert now - base < 512, f"{f.__name__} keeps memory across calls: {now - base} B"
            assert peak - base < min(2048, mjdata_bytes // 2), (
                f"{f.__name__} allocated {peak - base} B in one call (an MjData is {mjdata_bytes} B)")
    finally:
        tracemalloc.stop()


def test_kinematics_results_are_copies(robot):
    """Mutating a returned p, R or J changes neither MjData nor the next call's result."""
    kin = robot.kinematics()
    q = robot.home
    p, R = kin.fk(q)
    p0, R0 = p.copy(), R.copy()
    J = kin.jacobian(q)
    J0 = J.copy()
    for a in (p, R, J):
        assert not np.shares_memory(a, kin.data.site_xpos) and not np.shares_memory(a, kin.data.site_xmat)
        a[...] = np.nan
    p1, R1, J1 = kin.fk_jacobian(q)
    np.testing.assert_array_equal(p1, p0)
    np.testing.assert_array_equal(R1, R0)
    np.testing.assert_array_equal(J1, J0)
    p1[...] = np.nan
    J1[...] = np.nan
    p2, R2 = kin.fk(q)
    np.testing.assert_array_equal(p2, p0)
    np.testing.assert_array_equal(kin.jacobian(q), J0)


def test_chain_results_are_fresh_arrays(robot):
    """Mutating a chain result does not change the chain's constants or its next result."""
    chain = robot.chain()
    q = robot.home
    p, R = chain.fk(q)
    p0, R0 = p.copy(), R.copy()
    p[...] = np.nan
    R[...] = np.nan
    p1, R1 = chain.fk(q)
    np.testing.assert_array_equal(p1, p0)
    np.testing.assert_array_equal(R1, R0)


def test_manipulability_is_yoshikawas_measure(robot):
    """manipulability(q) = sqrt(det(J J^T)) over the task rows; zero at a planar arm stretched out."""
    kin = robot.kinematics()
    for q in robot.random_q(rng_for(robot.name + "w"), 5):
        J = kin.jacobian(q)[list(robot.task_rows)]
        assert kin.manipulability(q) == pytest.approx(np.sqrt(max(0.0, np.linalg.det(J @ J.T))), rel=1e-12, abs=1e-15)
    if robot.name.startswith("planar"):
        assert kin.manipulability(np.zeros(robot.dof)) < 1e-12
