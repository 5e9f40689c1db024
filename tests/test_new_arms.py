"""The gen3, ur5e-rail and scara built-in arms: FK against DH tables computed here, limits, joint kinds, task."""

from __future__ import annotations

import zlib

import mujoco
import numpy as np
import pytest

import robots
from robots import rotation_angle
from solvers.limits import full_turn_hinges

TOL = 1e-9  # [m], [rad] MJCF against the DH model
N = 60


def configs(robot, n=N):
    return robot.random_q(np.random.default_rng(zlib.crc32(robot.name.encode())), n)


def dh(theta, d, a, alpha) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(((ct, -st * ca, st * sa, a * ct),
                     (st, ct * ca, -ct * sa, a * st),
                     (0.0, sa, ca, d),
                     (0.0, 0.0, 0.0, 1.0)))


def rx(angle) -> np.ndarray:
    return dh(0.0, 0.0, 0.0, angle)


# Kinova Gen3 (7 DoF, no gripper), classic DH from the Gen3 user guide: (theta offset, d, a, alpha).
GEN3_DH = [
    (0.0, -(0.1564 + 0.1284), 0.0, np.pi / 2),
    (np.pi, -(0.0054 + 0.0064), 0.0, np.pi / 2),
    (np.pi, -(0.2104 + 0.2104), 0.0, np.pi / 2),
    (np.pi, -(0.0064 + 0.0064), 0.0, np.pi / 2),
    (np.pi, -(0.2084 + 0.1059), 0.0, np.pi / 2),
    (np.pi, 0.0, 0.0, np.pi / 2),
    (np.pi, -(0.1059 + 0.0615), 0.0, np.pi),
]
# UR5e standard DH (UR's published table): (d, a, alpha), theta offsets 0.
UR5E_DH = [(0.1625, 0.0, np.pi / 2), (0.0, -0.425, 0.0), (0.0, -0.3922, 0.0),
           (0.1333, 0.0, np.pi / 2), (0.0997, 0.0, -np.pi / 2), (0.0996, 0.0, 0.0)]
SCARA_A1, SCARA_A2, SCARA_H = 0.325, 0.275, 0.4  # [m] arm lengths, height of arm 1
SCARA_TOOL = 0.1 + 0.01  # [m] the tool tip below the quill's top at stroke 0


def gen3_dh_fk(q) -> np.ndarray:
    T = rx(np.pi)  # the guide's base-to-frame-0 row: alpha = pi
    for qi, (off, d, a, alpha) in zip(q, GEN3_DH):
        T = T @ dh(qi + off, d, a, alpha)
    return T


def ur5e_rail_dh_fk(q) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = q[0]  # the rail along world x
    T[2, 3] = 0.05  # the carriage frame above the world origin
    for qi, (d, a, alpha) in zip(q[1:], UR5E_DH):
        T = T @ dh(qi, d, a, alpha)
    return T


def scara_dh_fk(q) -> np.ndarray:
    """RRPR: two z hinges, the quill sliding down by q3, the tool turning about z and pointing down."""
    return (dh(q[0], SCARA_H, SCARA_A1, 0.0) @ dh(q[1], 0.0, SCARA_A2, 0.0)
            @ dh(0.0, -(0.1 + q[2]), 0.0, 0.0) @ dh(q[3], -0.01, 0.0, np.pi))


@pytest.mark.parametrize("name,fk", [("gen3", gen3_dh_fk), ("ur5e-rail", ur5e_rail_dh_fk), ("scara", scara_dh_fk)])
def test_fk_matches_the_dh_table(name, fk):
    """The MJCF's ee site is the DH model's last frame at random configurations, home and zero."""
    r = robots.load(name)
    kin = r.kinematics()
    worst = 0.0
    for q in [*configs(r), r.home, np.clip(np.zeros(r.dof), r.joint_limits[:, 0], r.joint_limits[:, 1])]:
        T = fk(q)
        p, R = kin.fk(q)
        worst = max(worst, float(np.linalg.norm(p - T[:3, 3])), rotation_angle(R @ T[:3, :3].T))
    assert worst < TOL, f"{name}: {worst:.3g}"


def test_gen3_at_zero_points_straight_up():
    """At q = 0 the Gen3 stands vertical: the tool interface 1.1873 m up, 0.0246 m aside (the d offsets)."""
    p, R = robots.load("gen3").kinematics().fk(np.zeros(7))
    np.testing.assert_allclose(p, (0.0, -(0.0118 + 0.0128), 0.2848 + 0.4208 + 0.3143 + 0.1674), atol=1e-12)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)


def test_gen3_joints_and_limits():
    """Joints 1, 3, 5, 7 continuous (range (-pi, pi), wrapped by limits='wrap'); 2, 4, 6 the guide's ranges."""
    r = robots.load("gen3")
    assert r.continuous == (True, False, True, False, True, False, True)
    assert r.prismatic == (False,) * 7
    deg = {1: 128.9, 3: 147.8, 5: 120.3}
    for i in range(7):
        half = np.pi if r.continuous[i] else np.deg2rad(deg[i])
        np.testing.assert_allclose(r.joint_limits[i], (-half, half), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.velocity_limits, np.deg2rad([79.64] * 4 + [69.99] * 3), rtol=0, atol=2e-4)
    np.testing.assert_array_equal(full_turn_hinges(r.kinematics()), [0, 2, 4, 6])
    for j in (0, 2, 4, 6):  # unlimited in the model itself
        assert not r.model.jnt_limited[r.joint_ids[j]]


def test_ur5e_rail_first_joint_is_a_1m_rail():
    """The first joint slides 0..1 m along x: its Jacobian column is (1, 0, 0, 0, 0, 0) everywhere, and the
    arm behind it is the built-in ur5e, shifted by the rail and the carriage height."""
    r, ur = robots.load("ur5e-rail"), robots.load("ur5e")
    assert r.prismatic == (True,) + (False,) * 6 and not any(r.continuous)
    np.testing.assert_array_equal(r.joint_limits[0], (0.0, 1.0))
    np.testing.assert_array_equal(r.joint_limits[1:], ur.joint_limits)
    assert r.velocity_limits[0] == 1.0
    kin, kur = r.kinematics(), ur.kinematics()
    for q in configs(r, 20):
        np.testing.assert_allclose(kin.jacobian(q)[:, 0], (1, 0, 0, 0, 0, 0), atol=1e-12)
        p, R = kin.fk(q)
        pu, Ru = kur.fk(q[1:])
        np.testing.assert_allclose(p, pu + (q[0], 0.0, 0.05), atol=1e-12)
        np.testing.assert_allclose(R, Ru, atol=1e-12)


def test_scara_task_is_position_and_yaw():
    """The tool stays vertical (no roll or pitch rows); the task rows (0, 1, 2, 5) give a square Jacobian
    of full rank at home; loading scara.xml by path reads the same rows from the file."""
    r = robots.load("scara")
    assert r.task_rows == (0, 1, 2, 5) and not r.position_only
    assert r.prismatic == (False, False, True, False)
    np.testing.assert_allclose(r.joint_limits[:2], np.deg2rad([[-132, 132], [-150, 150]]), atol=1e-15)
    np.testing.assert_array_equal(r.joint_limits[2], (0.0, 0.2))
    np.testing.assert_allclose(r.joint_limits[3], (-2 * np.pi, 2 * np.pi), atol=1e-15)
    kin = r.kinematics()
    for q in configs(r, 20):
        J = kin.jacobian(q)
        np.testing.assert_allclose(J[3:5], 0.0, atol=1e-12)
        _, R = kin.fk(q)
        np.testing.assert_allclose(R[:, 2], (0, 0, -1), atol=1e-12)
    Jt = kin.jacobian(r.home)[list(r.task_rows)]
    assert Jt.shape == (4, 4) and np.linalg.matrix_rank(Jt) == 4
    by_path = robots.load(robots.robot.MODELS / "scara.xml")
    assert by_path.task_rows == (0, 1, 2, 5) and by_path.notes == ()
    assert robots.load("scara", position_only=True).task_rows == (0, 1, 2)


@pytest.mark.parametrize("name", ["gen3", "ur5e-rail", "scara"])
def test_new_arm_is_written_like_the_others(name):
    """Capsule collision geoms (checked by ikbench's distance query) with the simulation's contacts off, a
    position actuator per joint with its range, an ee site, a home keyframe strictly inside the limits, a
    description for `ikbench list`."""
    r = robots.load(name)
    m = r.model
    assert r.description and robots.BUILTIN[name].description == r.description
    assert m.nu == r.dof
    for a in range(m.nu):
        assert m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        assert m.actuator_gainprm[a, 0] > 0 and m.actuator_biasprm[a, 1] == -m.actuator_gainprm[a, 0]
        j = int(m.actuator_trnid[a, 0])
        i = r.joint_ids.index(j)
        if m.jnt_limited[j]:
            np.testing.assert_array_equal(m.actuator_ctrlrange[a], r.joint_limits[i])
    assert any(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE for g in range(m.ngeom))
    assert np.any(m.geom_contype) and r.collision_model().active
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0
    lo, hi = r.joint_limits.T
    assert np.all(lo < r.home) and np.all(r.home < hi)
