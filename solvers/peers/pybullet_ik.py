"""pybullet's inverse kinematics, ``calculateInverseKinematics``, on the robot's URDF.

Settings and why:

- A DIRECT client of its own (no GUI, no shared server) per robot, the URDF from
  :func:`robots.urdf.urdf_path` loaded with ``useFixedBase=True``; the end effector is the
  URDF link ``ee``. Built once per robot object and cached.
- Every call passes ``targetOrientation`` (pybullet's quaternion order x, y, z, w), except
  for position-only robots, so pybullet solves for the full pose.
- pybullet starts from the body's joint state, so each solve (and each repeated call) first
  sets q with ``resetJointState``.
- ``max_num_iterations`` and ``residual_threshold`` are pybullet's own iteration settings,
  passed through. pybullet's residual is the position distance alone [m], so the threshold
  is set well below the benchmark's position tolerance (default 1e-7 m): with the
  default 1e-4 pybullet would stop on a position match before the orientation had converged.
- ``calls``: the usual user practice of calling again from the answer (resetJointState,
  then calculateInverseKinematics) until the pose is within tolerance (checked by MuJoCo FK
  through the kinematics object) or ``calls`` calls have been made. ``iterations`` in the
  result counts calls: pybullet does not report its internal iteration count.
  ``max_num_iterations=None`` spreads the solve's ``max_iters`` over the calls.
- ``limits``: pybullet has no hard joint limits in its IK. Its documented way to take them into
  account is the null-space IK: all four of lowerLimits, upperLimits, jointRanges and restPoses,
  one entry per movable joint (any other length silently falls back to the plain IK), with the
  DLS solver (its SDLS solver ignores them, so ``limits="nullspace"`` with ``solver="sdls"`` is
  refused). ``limits="nullspace"`` passes the four lists, in pybullet's joint order, with the
  start q0 as rest pose. The step is then Bullet's DLS with its own fixed damping
  (``jointDamping`` is ignored) plus the damped null-space projection of 0.1 (rest - q), and of
  10 (limit - q) / range for a joint past a limit: a pull, not a constraint, and with a damped
  projector it leaks into the task. Measured on 200 reachable targets each of panda / ur5e
  (results/adapters.md, ``tests/benchmarks/pybullet_limits.py``): nullspace converges on 0 / 0
  (median position error 2.1 / 3.9 cm after 200 iterations, 1.0 / 2.4 cm after 1000), and 66% /
  48% of its answers are still outside the limits; ``limits="ignore"`` converges on 177 / 167,
  of which 42 / 87 inside the limits. So ``"ignore"``, pybullet's default, is the default here
  too: more answers within tolerance and inside the limits than nullspace gives; the harness
  reports the violations of the others.
- ``joint_damping`` (pybullet's ``jointDamping``, the same value for every joint): left
  out, pybullet damps its DLS step so heavily that 200 iterations reach the tolerance on
  only a third of random reachable targets. A sweep on 200 random reachable solves each of
  panda and ur5e (random start, seed 0, tolerance 1e-4 m / 1e-3 rad, one call of 200
  iterations) converged on: built-in 66 / 66; 0.1 134 / 133; 0.03 159 / 154; 0.01
  173 / 163; 3e-3 176 / 164; 1e-3 174 / 172 (panda / ur5e). 1e-3, the best of the sweep,
  is the default, as for mink's damping: a benchmark should show a peer at its best
  setting. ``joint_damping=None`` gives pybullet's built-in damping.
- ``solver``: "dls" (pybullet's default, damped least squares) or "sdls" (selectively damped).
- What is timed (:meth:`PyBulletIK.prepare`): ``resetJointState`` to q0 and the
  ``calculateInverseKinematics`` call, on the target, orientation, limit lists and keyword
  arguments built beforehand as lists; the answer in the robot's joint order, its MuJoCo FK
  errors and the history are computed after it. With ``calls`` > 1 the timed part also holds the
  user's loop between calls (MuJoCo FK of each answer, to stop within tolerance).
"""

from __future__ import annotations

import math
import time
import weakref

import numpy as np

from robots.errors import InputError

from ..base import Param, one_of, positive, positive_int, register
from ..loop import pose_errors
from ._common import PeerSolver, error_result, import_peer, quiet_stdout, result

IK_SOLVERS = {"dls": 0, "sdls": 1}  # pybullet.IK_DLS, pybullet.IK_SDLS


class _Body:
    """A DIRECT pybullet client with the robot loaded; disconnected when this object dies."""

    def __init__(self, robot):
        from robots.urdf import EE_LINK, urdf_path

        p = import_peer("pybullet", PyBulletIK.HINT, PyBulletIK.name)
        self.p = p
        self.client = p.connect(p.DIRECT)
        weakref.finalize(self, _disconnect, p, self.client)
        with quiet_stdout():  # pybullet prints "no inertial data" for the massless base and ee links
            self.body = p.loadURDF(str(urdf_path(robot)), useFixedBase=True, physicsClientId=self.client)
        joints, ee = [], -1
        names = {}
        for i in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, i, physicsClientId=self.client)
            if info[2] != p.JOINT_FIXED:
                joints.append(i)
                names[info[1].decode()] = i
            if info[12].decode() == EE_LINK:
                ee = i
        # pybullet numbers the movable joints in URDF order; map them to the robot's q order.
        self.joints = tuple(names[n] for n in robot.joint_names)
        self.order = np.array([joints.index(j) for j in self.joints])
        self.ee = ee
        lim = robot.joint_limits
        # pybullet's limit lists: one entry per movable joint, in its own order.
        self.lower = self.in_pybullet_order(lim[:, 0])
        self.upper = self.in_pybullet_order(lim[:, 1])
        self.ranges = self.in_pybullet_order(lim[:, 1] - lim[:, 0])

    def in_pybullet_order(self, values) -> list:
        """Per-joint values in the robot's q order as a list in pybullet's movable-joint order."""
        out = [0.0] * len(self.order)
        for i, k in enumerate(self.order):
            out[k] = float(values[i])
        return out

    def set_q(self, q) -> None:
        p, b, c = self.p, self.body, self.client
        for j, v in zip(self.joints, q):
            p.resetJointState(b, j, float(v), physicsClientId=c)


def _disconnect(p, client):
    try:
        p.disconnect(physicsClientId=client)
    except Exception:  # interpreter shutdown: the client may already be gone
        pass


@register
class PyBulletIK(PeerSolver):
    """pybullet.calculateInverseKinematics in DIRECT mode (see the module docstring)."""

    name = "pybullet"
    description = "pybullet calculateInverseKinematics (DLS) on the URDF, DIRECT mode"
    MODULES = ("pybullet",)
    HINT = "pip install pybullet"
    PARAMS = {
        "max_num_iterations": Param(None, lambda x: x is None or positive_int(x), "a positive int or None",
                                    "pybullet's maxNumIterations per call; None: max_iters spread over the calls"),
        "residual_threshold": Param(1e-7, positive, "> 0", "pybullet's residualThreshold (position only) [m]"),
        "calls": Param(1, positive_int, "a positive int", "calls from the previous answer, up to this budget"),
        "limits": Param("ignore", one_of("ignore", "nullspace"), "ignore or nullspace",
                        "pass the joint limits as null-space limits or not"),
        "joint_damping": Param(1e-3, lambda x: x is None or positive(x), "> 0 or None",
                               "pybullet's jointDamping for every joint; None: pybullet's built-in damping"),
        "solver": Param("dls", one_of(*IK_SOLVERS), " or ".join(IK_SOLVERS), "pybullet's IK solver"),
    }

    def validate(self) -> None:
        if self.limits == "nullspace" and self.solver != "dls":
            raise InputError(f"solver {self.name!r}: limits='nullspace' needs solver='dls'; pybullet applies "
                             f"the null space only in its DLS solver and would ignore the limits")

    def _build(self, robot):
        return _Body(robot)

    def ik_kwargs(self, kin, body, target, q_start, per_call: int) -> dict:
        """The keyword arguments of one ``calculateInverseKinematics`` with this adapter's settings (its
        iterations per call, residual, solver, damping, the target's orientation, the null-space lists when
        it uses them); the direct call of harness/run/direct.py passes the same."""
        kwargs = dict(maxNumIterations=int(per_call), residualThreshold=float(self.residual_threshold),
                      solver=IK_SOLVERS[self.solver], physicsClientId=body.client)
        if self.joint_damping is not None:
            kwargs["jointDamping"] = [float(self.joint_damping)] * kin.dof
        if not kin.position_only:
            w, x, y, z = target.quat
            kwargs["targetOrientation"] = [float(x), float(y), float(z), float(w)]
        if self.limits == "nullspace":
            kwargs.update(lowerLimits=body.lower, upperLimits=body.upper, jointRanges=body.ranges,
                          restPoses=body.in_pybullet_order(q_start))
        return kwargs

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        body = self.model_for(kin)
        p = body.p
        q_start = np.array(q0, dtype=float)
        per_call = self.max_num_iterations or max(1, math.ceil(max_iters / self.calls))
        kwargs = self.ik_kwargs(kin, body, target, q_start, per_call)
        pt = target.p.tolist()
        start = q_start.tolist()
        calc, reset, error = p.calculateInverseKinematics, p.resetJointState, p.error
        b, ee, client, joints, order = body.body, body.ee, body.client, body.joints, body.order
        n_calls = self.calls

        def call(deadline_ns=None):
            """pybullet starts from the body's joint state: set it to q0, then call; with ``calls`` > 1, call
            again from each answer until MuJoCo FK finds it within tolerance. Returns (answers, whether the
            deadline had passed after the last call, pybullet's exception or None)."""
            outs = []
            q = start
            try:
                for k in range(n_calls):
                    for j, v in zip(joints, q):
                        reset(b, j, v, physicsClientId=client)
                    out = calc(b, ee, pt, **kwargs)
                    outs.append(out)
                    if k + 1 < n_calls:
                        qn = np.asarray(out, dtype=float)[order]
                        if not np.all(np.isfinite(qn)):
                            break
                        pos, rot = pose_errors(kin, target, qn)
                        if pos <= tol_pos and rot <= tol_rot:
                            break
                        q = qn.tolist()
                    if deadline_ns is not None and time.perf_counter_ns() > deadline_ns:
                        return outs, True, None
            except error as e:
                return outs, False, e
            return outs, False, None

        def finish(raw):
            outs, late, exc = raw
            q = q_start
            hist = [(*pose_errors(kin, target, q), 0.0)] if record else None
            for n, out in enumerate(outs, 1):
                new = np.asarray(out, dtype=float)[order]
                if not np.all(np.isfinite(new)):
                    return result(kin, target, q, tol_pos, tol_rot, n, stopped="error",
                                  history=np.array(hist) if record else None,
                                  message="pybullet returned a non-finite q; kept the last finite q")
                if record:
                    hist[-1] = (*hist[-1][:2], float(np.linalg.norm(new - q)))
                q = new
                if record:
                    hist.append((*pose_errors(kin, target, q), 0.0))
            if exc is not None:
                return error_result(kin, target, q0, exc, len(outs))
            return result(kin, target, q, tol_pos, tol_rot, len(outs), stopped="timeout" if late else "max_iters",
                          history=np.array(hist) if record else None)

        return call, finish
