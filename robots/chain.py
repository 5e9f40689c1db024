"""The arm's hierarchical model as the project's own data structure, built from an MjModel.

It is the second, independent implementation of the kinematics (MuJoCo's is in
:mod:`robots.kinematics`) and the reference the compiled kernels are checked against.
MuJoCo's conventions are followed exactly: a body's frame is its parent's frame times the
fixed (pos, quat) offset, then each of its joints in order; a hinge turns by q - qpos0 about
its axis through the joint's anchor, a slide moves by q - qpos0 along its axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .errors import ModelError
from .spatial import quat_to_matrix

HINGE, SLIDE, FIXED = "hinge", "slide", "fixed"


@dataclass(frozen=True)
class Link:
    """One link of the chain: a fixed transform from its parent, then at most one joint.

    Attributes:
        name: the MuJoCo body's name (a body with several joints becomes several links).
        parent: index of the parent link in ``Chain.links``; -1 for the world.
        pos: fixed offset (3,) [m] in the parent link's frame.
        R: fixed rotation (3, 3) relative to the parent link's frame.
        joint: "hinge", "slide" or "fixed".
        axis: unit joint axis (3,) in this link's frame (zeros for fixed).
        anchor: point (3,) [m] in this link's frame that the hinge axis passes through.
        qindex: index of this joint's coordinate in q; -1 for fixed.
        q0: the joint's reference value (MuJoCo's qpos0) [rad or m].
    """

    name: str
    parent: int
    pos: np.ndarray
    R: np.ndarray
    joint: str
    axis: np.ndarray
    anchor: np.ndarray
    qindex: int
    q0: float


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class Chain:
    """Serial kinematic chain from the world to the end-effector site.

    Args:
        model: the compiled MuJoCo model.
        site_id: id of the end-effector site.
        qpos_adr: for each degree of freedom of the robot, its address in qpos.
    """

    def __init__(self, model: mujoco.MjModel, site_id: int, qpos_adr):
        qpos_adr = [int(a) for a in qpos_adr]
        body = int(model.site_bodyid[site_id])
        path = []
        while body != 0:
            path.append(body)
            body = int(model.body_parentid[body])
        path.reverse()
        links: list[Link] = []
        for b in path:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            pos = model.body_pos[b]
            R = quat_to_matrix(model.body_quat[b])
            jnts = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
            if not jnts:
                links.append(Link(name, len(links) - 1, _frozen(pos), _frozen(R), FIXED,
                                  _frozen(np.zeros(3)), _frozen(np.zeros(3)), -1, 0.0))
                continue
            for k, j in enumerate(jnts):
                jtype = int(model.jnt_type[j])
                if jtype == int(mujoco.mjtJoint.mjJNT_HINGE):
                    kind = HINGE
                elif jtype == int(mujoco.mjtJoint.mjJNT_SLIDE):
                    kind = SLIDE
                else:
                    raise ModelError(f"joint {j} of body {name!r} is a ball or free joint; "
                                     "only hinge and slide joints are supported")
                adr = int(model.jnt_qposadr[j])
                if adr not in qpos_adr:
                    raise ModelError(f"joint {j} of body {name!r} is not one of the robot's joints")
                first = k == 0
                links.append(Link(
                    name if first else f"{name}:{k}", len(links) - 1,
                    _frozen(pos if first else np.zeros(3)), _frozen(R if first else np.eye(3)),
                    kind, _frozen(model.jnt_axis[j] / np.linalg.norm(model.jnt_axis[j])),
                    _frozen(model.jnt_pos[j]), qpos_adr.index(adr), float(model.qpos0[adr])))
        self.links: tuple[Link, ...] = tuple(links)
        self.dof = len(qpos_adr)
        self.site_pos = _frozen(model.site_pos[site_id])
        self.site_R = _frozen(quat_to_matrix(model.site_quat[site_id]))
        # Constant skew matrices of the joint axes, for batched Rodrigues' formula.
        self._K = []
        for link in self.links:
            a = link.axis
            K = np.array(((0, -a[2], a[1]), (a[2], 0, -a[0]), (-a[1], a[0], 0)), dtype=float)
            self._K.append((_frozen(K), _frozen(K @ K)))

    def __repr__(self):
        joints = sum(1 for l in self.links if l.joint != FIXED)
        return f"Chain({len(self.links)} links, {joints} joints)"

    def _walk(self, Q: np.ndarray, want_joints: bool):
        """Propagate frames along the chain; returns (P, R, axes, anchors) in the world frame."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.dof:
            raise ValueError(f"Q must have shape (B, {self.dof}), got {Q.shape}")
        B = Q.shape[0]
        P = np.zeros((B, 3))
        R = np.broadcast_to(np.eye(3), (B, 3, 3)).copy()
        axes = np.zeros((B, self.dof, 3)) if want_joints else None
        anchors = np.zeros((B, self.dof, 3)) if want_joints else None
        for link, (K, K2) in zip(self.links, self._K):
            P = P + R @ link.pos
            R = R @ link.R
            if link.joint == HINGE:
                t = Q[:, link.qindex] - link.q0
                s, c = np.sin(t)[:, None, None], np.cos(t)[:, None, None]
                anchor = P + R @ link.anchor
                R = R @ (np.eye(3) + s * K + (1.0 - c) * K2)
                P = anchor - R @ link.anchor
            elif link.joint == SLIDE:
                t = Q[:, link.qindex] - link.q0
                anchor = P + R @ link.anchor
                P = P + (R @ link.axis) * t[:, None]
            if want_joints and link.joint != FIXED:
                axes[:, link.qindex] = R @ link.axis
                anchors[:, link.qindex] = anchor
        return P + R @ self.site_pos, R @ self.site_R, axes, anchors

    def fk_batch(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector positions (B, 3) [m] and rotations (B, 3, 3) for configurations Q (B, dof)."""
        P, R, _, _ = self._walk(Q, False)
        return P, R

    def jacobian_batch(self, Q: np.ndarray) -> np.ndarray:
        """Geometric Jacobians (B, 6, dof): linear velocity rows over angular velocity rows.

        For a hinge with world axis a and anchor o: J[:3] = a x (p_ee - o), J[3:] = a;
        for a slide: J[:3] = a, J[3:] = 0.
        """
        P, _, axes, anchors = self._walk(Q, True)
        J = np.zeros((P.shape[0], 6, self.dof))
        for link in self.links:
            i = link.qindex
            if link.joint == HINGE:
                J[:, :3, i] = np.cross(axes[:, i], P - anchors[:, i])
                J[:, 3:, i] = axes[:, i]
            elif link.joint == SLIDE:
                J[:, :3, i] = axes[:, i]
        return J

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (3,) [m] and rotation (3, 3) at one configuration q (dof,)."""
        P, R = self.fk_batch(np.asarray(q, dtype=float)[None])
        return P[0], R[0]

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6, dof) at one configuration q (dof,)."""
        return self.jacobian_batch(np.asarray(q, dtype=float)[None])[0]
