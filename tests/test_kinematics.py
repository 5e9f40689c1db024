"""Kinematics of every built-in robot, checked three independent ways.

1. The project's chain model against MuJoCo (pose and Jacobian, looped and batched).
2. MuJoCo's Jacobian against central finite differences of its own forward kinematics.
3. MuJoCo's forward kinematics against outside references: pybullet on pybullet_data's URDFs
   (panda, iiwa7), UR's standard DH parameters (ur5e), and the closed forms (planar arms).

Every check runs on seeded random configurations drawn uniformly within the joint limits.
"""

from __future__ import annotations

import os
import zlib

import numpy as np
import pytest

import robots
from robots import rotation_angle, so3_log

ROBOTS = robots.names()
N_CONFIGS = 40  # random configurations per robot and check

CHAIN_TOL = 1e-10  # [m], [rad] chain model against MuJoCo
FD_STEP = 1e-6  # [rad] central-difference step
FD_TOL = 1e-6  # Jacobian against finite differences
REF_TOL = 1e-6  # [m], [rad] against pybullet and the DH model


def configs(robot: robots.Robot, salt: str = "") -> np.ndarray:
    """N_CONFIGS configurations within the limits, seeded by the robot's name (and a salt)."""
    rng = np.random.default_rng(zlib.crc32(f"{robot.name}:{salt}".encode()))
    return robot.random_q(rng, N_CONFIGS)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request) -> robots.Robot:
    return robots.load(request.param)


def test_every_builtin_robot_is_covered():
    """The parametrisation covers exactly the eight robots of the design."""
    assert ROBOTS == ["gen3", "iiwa14", "iiwa7", "panda", "planar2", "planar3", "scara", "ur5e", "ur5e-rail"]


# --- 1. chain model against MuJoCo ---------------------------------------------------------------

def test_chain_fk_equals_mujoco_fk(robot):
    """chain().fk and kinematics().fk agree to 1e-10 m and 1e-10 rad at random configurations."""
    kin, chain = robot.kinematics(), robot.chain()
    for q in configs(robot):
        p, R = kin.fk(q)
        pc, Rc = chain.fk(q)
        assert np.linalg.norm(pc - p) < CHAIN_TOL
        assert rotation_angle(Rc @ R.T) < CHAIN_TOL


def test_chain_jacobian_equals_mujoco_jacobian(robot):
    """chain().jacobian equals MuJoCo's mj_jacSite Jacobian entry by entry to 1e-10."""
    kin, chain = robot.kinematics(), robot.chain()
    for q in configs(robot):
        J = kin.jacobian(q)
        assert J.shape == (6, robot.dof)
        np.testing.assert_allclose(chain.jacobian(q), J, rtol=0, atol=CHAIN_TOL)


def test_chain_batched_equals_looped(robot):
    """fk_batch and jacobian_batch over (B, dof) give exactly what fk and jacobian give one by one."""
    chain = robot.chain()
    Q = configs(robot, "batch")
    P, Rs = chain.fk_batch(Q)
    Js = chain.jacobian_batch(Q)
    assert P.shape == (len(Q), 3) and Rs.shape == (len(Q), 3, 3) and Js.shape == (len(Q), 6, robot.dof)
    for i, q in enumerate(Q):
        p, R = chain.fk(q)
        np.testing.assert_allclose(P[i], p, rtol=0, atol=1e-14)
        np.testing.assert_allclose(Rs[i], R, rtol=0, atol=1e-14)
        np.testing.assert_allclose(Js[i], chain.jacobian(q), rtol=0, atol=1e-14)


def test_chain_fk_batch_rejects_a_wrong_shape(robot):
    """A (B, dof+1) array is refused with a message giving both shapes."""
    Q = np.zeros((3, robot.dof + 1))
    with pytest.raises(ValueError, match=rf"^Q must have shape \(B, {robot.dof}\), got \(3, {robot.dof + 1}\)$"):
        robot.chain().fk_batch(Q)


def test_fk_jacobian_is_fk_and_jacobian_in_one_pass(robot):
    """kin.fk_jacobian(q) returns exactly kin.fk(q) and kin.jacobian(q)."""
    kin = robot.kinematics()
    for q in configs(robot)[:10]:
        p, R, J = kin.fk_jacobian(q)
        p1, R1 = kin.fk(q)
        np.testing.assert_array_equal(p, p1)
        np.testing.assert_array_equal(R, R1)
        np.testing.assert_array_equal(J, kin.jacobian(q))


# --- 2. Jacobian against finite differences -----------------------------------------------------

def finite_difference_jacobian(fk, q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """Central differences of fk: linear rows (p(q+h) - p(q-h)) / 2h; angular rows through the
    rotation vectors of R(q+h) R(q)^T and R(q-h) R(q)^T, whose difference over 2h is the
    world-frame angular velocity per unit joint speed."""
    p0, R0 = fk(q)
    J = np.empty((6, len(q)))
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = h
        pp, Rp = fk(q + dq)
        pm, Rm = fk(q - dq)
        J[:3, i] = (pp - pm) / (2 * h)
        J[3:, i] = (so3_log(Rp @ R0.T) - so3_log(Rm @ R0.T)) / (2 * h)
    return J


def test_jacobian_equals_finite_differences_of_fk(robot):
    """MuJoCo's Jacobian equals central finite differences of MuJoCo's fk to 1e-6."""
    kin = robot.kinematics()
    for q in configs(robot, "fd")[:15]:
        np.testing.assert_allclose(kin.jacobian(q), finite_difference_jacobian(kin.fk, q), rtol=0, atol=FD_TOL)


def test_chain_jacobian_equals_finite_differences_of_chain_fk(robot):
    """The chain's Jacobian equals central finite differences of the chain's own fk to 1e-6."""
    chain = robot.chain()
    for q in configs(robot, "fd-chain")[:15]:
        np.testing.assert_allclose(chain.jacobian(q), finite_difference_jacobian(chain.fk, q), rtol=0, atol=FD_TOL)


def test_planar_arms_have_no_out_of_plane_motion():
    """planar2 and planar3 Jacobians have zero z, roll and pitch rows everywhere, and unit yaw rows."""
    for name in ("planar2", "planar3"):
        r = robots.load(name)
        kin = r.kinematics()
        for q in configs(r, "plane"):
            J = kin.jacobian(q)
            np.testing.assert_allclose(J[[2, 3, 4]], 0.0, atol=1e-15)
            np.testing.assert_allclose(J[5], 1.0, atol=1e-15)


# --- 3. outside references ----------------------------------------------------------------------

def rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


@pytest.mark.parametrize("name,lengths", [("planar2", (1.0, 0.8)), ("planar3", (1.0, 0.8, 0.6))])
def test_planar_fk_matches_the_closed_form(name, lengths):
    """p = sum_i l_i (cos, sin)(q_1 + ... + q_i), z = 0 and R = Rz(sum q): planar arms to 1e-12."""
    r = robots.load(name)
    kin = r.kinematics()
    for q in configs(r, "closed-form"):
        phi = np.cumsum(q)
        x = sum(l * np.cos(f) for l, f in zip(lengths, phi))
        y = sum(l * np.sin(f) for l, f in zip(lengths, phi))
        p, R = kin.fk(q)
        np.testing.assert_allclose(p, (x, y, 0.0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(R, rot_z(phi[-1]), rtol=0, atol=1e-12)


def test_planar2_fk_at_known_configurations():
    """planar2 at hand-computed configurations: stretched (1.8, 0), folded (0.2, 0), L-shape (1, 0.8)."""
    kin = robots.load("planar2").kinematics()
    for q, p in [((0.0, 0.0), (1.8, 0.0, 0.0)), ((0.0, np.pi - 1e-12), (0.2, 0.0, 0.0)),
                 ((0.0, np.pi / 2), (1.0, 0.8, 0.0)), ((np.pi / 2, 0.0), (0.0, 1.8, 0.0))]:
        np.testing.assert_allclose(kin.fk(np.array(q))[0], p, rtol=0, atol=1e-11)


UR5E_DH = {  # Universal Robots' published standard DH parameters of the UR5e [m], [rad]
    "d": (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996),
    "a": (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0),
    "alpha": (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0),
}


def ur_dh_fk(q) -> np.ndarray:
    """Standard DH forward kinematics: T = prod_i Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), a 4x4."""
    T = np.eye(4)
    for theta, d, a, alpha in zip(q, UR5E_DH["d"], UR5E_DH["a"], UR5E_DH["alpha"]):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        A = np.array(((ct, -st * ca, st * sa, a * ct),
                      (st, ct * ca, -ct * sa, a * st),
                      (0.0, sa, ca, d),
                      (0.0, 0.0, 0.0, 1.0)))
        T = T @ A
    return T


def test_ur5e_fk_matches_ur_dh_parameters():
    """ur5e's ee site is UR's DH frame 6 (the tool flange) to 1e-6 m and 1e-6 rad."""
    r = robots.load("ur5e")
    kin = r.kinematics()
    worst = 0.0
    for q in configs(r, "dh"):
        T = ur_dh_fk(q)
        p, R = kin.fk(q)
        worst = max(worst, np.linalg.norm(p - T[:3, 3]), rotation_angle(R @ T[:3, :3].T))
    assert worst < REF_TOL


def test_ur5e_at_zero_is_the_stretched_dh_pose():
    """At q = 0 the UR5e flange sits at (a2 + a3, -(d4 + d6), d1 - d5), turned Rx(alpha1 + alpha4 + alpha5) = Rx(pi/2)."""
    p, R = robots.load("ur5e").kinematics().fk(np.zeros(6))
    np.testing.assert_allclose(p, (-0.425 - 0.3922, -(0.1333 + 0.0996), 0.1625 - 0.0997), rtol=0, atol=1e-12)
    np.testing.assert_allclose(R, ((1, 0, 0), (0, 0, -1), (0, 1, 0)), rtol=0, atol=1e-12)


# pybullet_data ships both arms. panda: our ee site is the frame of panda_link8 (the flange, the
# fixed joint panda_joint8 0.107 m past joint 7 along its z; no hand). iiwa14 (pybullet_data's
# kuka_iiwa is the LBR iiwa 14 R820: d1 0.36, d3 0.42, d5 0.40 m): our ee site is the
# frame of lbr_iiwa_link_7 moved by the fixed offset (0, 0, 0.045) m along that frame's z, with
# the same rotation (the media flange; the URDF has no flange link).
# pybullet hands link poses back rounded to float32 (every coordinate of getLinkState's world
# position and quaternion is exactly a float32), so agreement is ~1e-7, not ~1e-15; 1e-6 keeps
# a margin over that rounding while any real kinematic difference (>= 1e-5 m in the MJCF's
# printed parameters) would fail.
PYBULLET_REFERENCES = {
    "panda": ("franka_panda/panda.urdf", "panda_link8", (0.0, 0.0, 0.0)),
    "iiwa14": ("kuka_iiwa/model.urdf", "lbr_iiwa_link_7", (0.0, 0.0, 0.045)),
}


@pytest.fixture(scope="module")
def pybullet_client():
    pb = pytest.importorskip("pybullet", reason="pybullet is not installed")
    pybullet_data = pytest.importorskip("pybullet_data", reason="pybullet_data is not installed")
    cid = pb.connect(pb.DIRECT)
    yield pb, pybullet_data.getDataPath(), cid
    pb.disconnect(cid)


@pytest.mark.parametrize("name", sorted(PYBULLET_REFERENCES))
def test_fk_matches_pybullet_urdf(name, pybullet_client):
    """panda and iiwa14 agree with pybullet's FK of pybullet_data's URDF to 1e-6 m and 1e-6 rad."""
    pb, data_path, cid = pybullet_client
    urdf, link, offset = PYBULLET_REFERENCES[name]
    uid = pb.loadURDF(os.path.join(data_path, urdf), useFixedBase=True, physicsClientId=cid)
    info = [pb.getJointInfo(uid, j, physicsClientId=cid) for j in range(pb.getNumJoints(uid, physicsClientId=cid))]
    link_index = {i[12].decode(): i[0] for i in info}[link]
    joint_index = {i[1].decode(): i[0] for i in info}
    r = robots.load(name)
    kin = r.kinematics()
    # The arm's revolute joints in the URDF, in order, are ours joint1..joint7.
    revolute = [i[0] for i in info if i[2] == pb.JOINT_REVOLUTE]
    assert len(revolute) == r.dof == 7
    assert revolute == [joint_index[f"{'panda_joint' if name == 'panda' else 'lbr_iiwa_joint_'}{k}"] for k in range(1, 8)]
    worst_p = worst_r = 0.0
    for q in configs(r, "pybullet"):
        for k, j in enumerate(revolute):
            pb.resetJointState(uid, j, q[k], physicsClientId=cid)
        state = pb.getLinkState(uid, link_index, computeForwardKinematics=True, physicsClientId=cid)
        R_ref = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        p_ref = np.array(state[4]) + R_ref @ np.array(offset)
        p, R = kin.fk(q)
        worst_p = max(worst_p, float(np.linalg.norm(p - p_ref)))
        worst_r = max(worst_r, rotation_angle(R @ R_ref.T))
    pb.removeBody(uid, physicsClientId=cid)
    assert worst_p < REF_TOL, f"{name}: position off pybullet by {worst_p:.3g} m"
    assert worst_r < REF_TOL, f"{name}: rotation off pybullet by {worst_r:.3g} rad"


GENERAL_MJCF = """<mujoco model="general">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="base" pos="0.1 -0.2 0.3" quat="0.9 0.1 -0.3 0.2">
      <joint name="slide" type="slide" axis="1 1 0" range="-0.5 0.5" ref="0.1"/>
      <geom type="sphere" size="0.05"/>
      <body name="two" pos="0 0 0.4" euler="0.3 -0.2 0.5">
        <joint name="h1" axis="0 1 0" pos="0.05 0 -0.1" range="-2 2" ref="0.4"/>
        <joint name="h2" axis="1 0 2" pos="0 0.03 0" range="-2 2"/>
        <geom type="capsule" size="0.03" fromto="0 0 0 0.5 0 0"/>
        <body name="tip" pos="0.5 0 0">
          <joint name="h3" axis="0 0 -1" range="-1 1" ref="-0.2"/>
          <joint name="s2" type="slide" axis="0 0 1" range="-0.1 0.3"/>
          <geom type="sphere" size="0.02"/>
          <site name="tool" pos="0.1 0.02 -0.03" quat="0.5 0.5 -0.5 0.5"/>
        </body>
      </body>
      <body name="branch" pos="0 0.3 0">
        <joint name="hb" axis="0 0 1" range="-1 1"/>
        <geom type="sphere" size="0.02"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_chain_handles_slides_joint_anchors_refs_and_several_joints_per_body(tmp_path):
    """On a user model with slides, off-origin hinge anchors, nonzero refs (qpos0), two joints in one
    body, a tilted site and a side branch (whose joint is locked), the chain still equals MuJoCo to 1e-10
    (pose and Jacobian)."""
    path = tmp_path / "general.xml"
    path.write_text(GENERAL_MJCF)
    r = robots.load(str(path), ee_site="tool")
    kin, chain = r.kinematics(), r.chain()
    assert [l.joint for l in chain.links] == ["slide", "hinge", "hinge", "hinge", "slide"]
    assert [l.q0 for l in chain.links] == [0.1, 0.4, 0.0, -0.2, 0.0]
    assert r.dof == 5 and "hb" not in r.joint_names and r.locked == {"hb": 0.0}
    Q = configs(r, "general")
    P, Rs = chain.fk_batch(Q)
    Js = chain.jacobian_batch(Q)
    for i, q in enumerate(Q):
        p, R, J = kin.fk_jacobian(q)
        assert np.linalg.norm(P[i] - p) < CHAIN_TOL and rotation_angle(Rs[i] @ R.T) < CHAIN_TOL
        np.testing.assert_allclose(Js[i], J, rtol=0, atol=CHAIN_TOL)
        np.testing.assert_allclose(J, finite_difference_jacobian(kin.fk, q), rtol=0, atol=FD_TOL)
