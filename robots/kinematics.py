"""MuJoCo-backed forward kinematics and Jacobian of one robot's end-effector site."""

from __future__ import annotations

import mujoco
import numpy as np


class Kinematics:
    """FK and Jacobian of the end-effector site, computed by MuJoCo.

    Owns one MjData, reused by every call; names are resolved and buffers allocated once,
    here. Only the pipeline stages that the quantity needs are run: ``mj_kinematics`` for
    poses, plus ``mj_comPos`` (which fills ``cdof``, the motion axes that ``mj_jacSite``
    reads) for Jacobians. ``mj_forward`` would also run dynamics and is never called.

    Everything returned is a copy; nothing leaks a view onto MjData.

    Attributes:
        dof: number of joints.
        joint_limits: (dof, 2) [rad or m], read-only.
        task_rows: the rows of the 6-row Jacobian and error twist that the robot's task uses:
            (0, 1) for planar arms (x and y position), (0, 1, 2) for position-only arms,
            (0, ..., 5) for full pose targets.
        position_only: True when the target's rotation is ignored.
    """

    def __init__(self, robot):
        self.robot = robot
        self.model = robot.model
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = self.model.qpos0
        self.dof = robot.dof
        self.joint_limits = robot.joint_limits
        self.velocity_limits = robot.velocity_limits
        self.home = robot.home
        self.task_rows = robot.task_rows
        self.position_only = robot.position_only
        self._site = robot.site_id
        qadr = np.asarray(robot.qpos_adr)
        dadr = np.asarray(robot.dof_adr)
        # A robot whose joints fill qpos in order (every built-in one) is set with a slice.
        contiguous = np.array_equal(qadr, np.arange(self.model.nq)) and np.array_equal(dadr, np.arange(self.model.nv))
        self._qsel = slice(None) if contiguous else qadr
        self._dsel = slice(None) if contiguous else dadr
        nv = self.model.nv
        self._jac = np.zeros((6, nv))  # rows 0-2 jacp, 3-5 jacr, filled in place
        self._jacp = self._jac[:3]
        self._jacr = self._jac[3:]
        self._xpos = self.data.site_xpos[self._site]
        self._xmat = self.data.site_xmat[self._site]
        self._collision = None

    @property
    def collision(self):
        """The collision model a collision-aware solver checks with (:class:`robots.collision.CollisionModel`,
        with an MjData of its own): the robot's own, made on first use, unless one was set (the harness
        sets the scene's for a scene suite). ``collision.active`` is False for a robot without collision
        geometry."""
        if self._collision is None:
            self._collision = self.robot.collision_model().copy()
        return self._collision

    @collision.setter
    def collision(self, model) -> None:
        self._collision = model

    def _set(self, q) -> None:
        self.data.qpos[self._qsel] = q
        mujoco.mj_kinematics(self.model, self.data)

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """End-effector site position (3,) [m] and rotation (3, 3) in the world frame."""
        self._set(q)
        return self._xpos.copy(), self._xmat.reshape(3, 3).copy()

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6, dof) of the site: linear velocity rows over angular rows."""
        self._set(q)
        return self._jacobian_here()

    def fk_jacobian(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, R, J) from one kinematics pass: what a differential solver needs each iteration."""
        self._set(q)
        return self._xpos.copy(), self._xmat.reshape(3, 3).copy(), self._jacobian_here()

    def _jacobian_here(self) -> np.ndarray:
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self._site)
        if isinstance(self._dsel, slice):
            return self._jac.copy()
        return self._jac[:, self._dsel]

    def manipulability(self, q) -> float:
        """Yoshikawa's manipulability sqrt(det(J J^T)) over the task rows."""
        J = self.jacobian(q)[list(self.task_rows)]
        return float(np.sqrt(max(0.0, np.linalg.det(J @ J.T))))

    def within_limits(self, q, tol: float = 1e-9) -> bool:
        """True when every joint lies inside its limits (to ``tol``)."""
        q = np.asarray(q)
        return bool(np.all(q >= self.joint_limits[:, 0] - tol) and np.all(q <= self.joint_limits[:, 1] + tol))
