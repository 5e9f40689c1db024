"""PyRoki (Kim, Yi et al.): IK as a nonlinear least-squares problem solved by jaxls's Levenberg-Marquardt
on JAX, on the CPU.

Settings and why:

- The robot is ``pk.Robot.from_urdf(yourdfpy.URDF.load(urdf))`` of :func:`robots.urdf.urdf_path` (no
  meshes), the target link ``ee``; built once per robot. JAX runs in its default float32, as PyRoki's
  users run it (float32 resolves the pose to about 1e-7 m, well inside the strict 1e-5 m).
- The problem is PyRoki's basic IK example: ``costs.pose_cost_analytic_jac`` (position weight 50,
  orientation weight 10) and the joint limits, ``limits="cost"`` (default, the example's
  ``costs.limit_cost``, weight 100: a soft penalty) or ``limits="constraint"`` (``limit_constraint``,
  enforced by jaxls's augmented Lagrangian); solved by ``LeastSquaresProblem(...).analyze().solve`` with
  ``linear_solver="dense_cholesky"`` and ``TrustRegionConfig(lambda_initial=1.0)``, from the start q0,
  with at most ``max_iters`` LM iterations (jaxls's ``TerminationConfig(max_iterations=...)``, its other
  tolerances at their defaults: it stops when the cost or the step stops changing, not at a pose
  tolerance). ``iterations`` is jaxls's count.
- JAX compiles the solve on its first call for each robot, iteration cap and batch size (several
  seconds). :meth:`PyRoki.warm` compiles it outside any timed call and returns the time it took (the
  bench prints it on a line of its own); a run's per-worker warm-up solve does the same before its
  trials.
- ``solve_batch``: the same solve ``jax.vmap``-ed over the batch, in one jitted call (PyRoki's way of
  solving many targets), compiled per batch size.
- Deterministic (no random restarts). A deadline does not stop a call (one compiled XLA computation).
- What is timed (:meth:`PyRoki.prepare`): the jitted solve on the target (wxyz_xyz, float32) and the
  start in PyRoki's joint order, and the answer's transfer back to numpy (JAX dispatches asynchronously;
  reading the answer is what waits for it). The answer's MuJoCo FK errors come after.
"""

from __future__ import annotations

import time
import weakref

import numpy as np

from ..base import BatchResult, Param, one_of, register, stack_targets
from ._common import PeerSolver, result

HINT = "pip install 'ikbench[pyroki]'"
_FUNCS: dict = {}


def _functions():
    """The jitted point and batched solves (built once per process)."""
    if _FUNCS:
        return _FUNCS["one"], _FUNCS["many"]
    import jax
    import jaxlie
    import jaxls
    import pyroki as pk

    def solve(robot, link_index, wxyz_xyz, q0, max_iters, hard):
        var = robot.joint_var_cls(0)
        limit = pk.costs.limit_constraint(robot, var) if hard else pk.costs.limit_cost(robot, var, weight=100.0)
        costs = [pk.costs.pose_cost_analytic_jac(robot, var, jaxlie.SE3(wxyz_xyz), link_index, pos_weight=50.0,
                                                 ori_weight=10.0), limit]
        vals, summary = jaxls.LeastSquaresProblem(costs, [var]).analyze().solve(
            initial_vals=jaxls.VarValues.make([var.with_value(q0)]), verbose=False, linear_solver="dense_cholesky",
            trust_region=jaxls.TrustRegionConfig(lambda_initial=1.0),
            termination=jaxls.TerminationConfig(max_iterations=max_iters), return_summary=True)
        return vals[var], summary.iterations

    def many(robot, link_index, wxyz_xyz, q0, max_iters, hard):
        return jax.vmap(lambda T, q: solve(robot, link_index, T, q, max_iters, hard))(wxyz_xyz, q0)

    static = ("max_iters", "hard")
    _FUNCS.update(one=jax.jit(solve, static_argnames=static), many=jax.jit(many, static_argnames=static))
    return _FUNCS["one"], _FUNCS["many"]


class _Model:
    def __init__(self, robot):
        import jax.numpy as jnp
        import yourdfpy
        from loguru import logger

        import pyroki as pk

        from robots.urdf import EE_LINK, urdf_path

        logger.disable("jaxls")  # it logs each problem it builds at INFO, into every run's output
        urdf = yourdfpy.URDF.load(str(urdf_path(robot)), load_meshes=False, load_collision_meshes=False,
                                  build_collision_scene_graph=False)
        self.robot = pk.Robot.from_urdf(urdf)
        names = list(self.robot.joints.actuated_names)
        self.order = np.array([names.index(n) for n in robot.joint_names])  # robot joint i is PyRoki's order[i]
        self.link = jnp.asarray(self.robot.links.names.index(EE_LINK), dtype=jnp.int32)
        self.one, self.many = _functions()

    def to_pyroki(self, Q) -> np.ndarray:
        Q = np.asarray(Q, dtype=float)
        out = np.empty(Q.shape, dtype=np.float32)
        out[..., self.order] = Q
        return out

    def from_pyroki(self, Q) -> np.ndarray:
        return np.asarray(Q, dtype=float)[..., self.order]


def _wxyz_xyz(P, R) -> np.ndarray:
    """(B, 7) float32 targets as PyRoki's SE3 parameters: the unit quaternion w, x, y, z, then x, y, z."""
    from robots import Pose

    return np.array([[*Pose(p, r).quat, *p] for p, r in zip(P, R)], dtype=np.float32).reshape(-1, 7)


@register
class PyRoki(PeerSolver):
    """PyRoki's least-squares IK (jaxls LM on JAX, CPU) on the URDF (see the module docstring)."""

    name = "pyroki"
    description = "PyRoki: least-squares IK (jaxls Levenberg-Marquardt, JAX on the CPU) on the URDF"
    MODULES = ("pyroki", "jax", "jaxls", "yourdfpy")
    HINT = HINT
    PARAMS = {
        "limits": Param("cost", one_of("cost", "constraint"), "cost or constraint",
                        "joint limits as PyRoki's weighted cost (its example) or as an augmented-Lagrangian constraint"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        self.compile_s: dict = {}  # (robot name, max_iters, batch size or None) -> seconds of the first call
        self._warm: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def supports(self, kin):
        ok, why = super().supports(kin)
        if ok and len(kin.task_rows) != 6:
            return False, f"the pyroki adapter solves full poses; {kin.robot.name} has a {len(kin.task_rows)}-row task"
        return ok, why

    def _build(self, robot):
        return _Model(robot)

    def warm(self, kin, max_iters: int = 200, batch: int | None = None) -> float:
        """Compile the solve for ``kin``'s robot at ``max_iters`` (and, with ``batch``, the batched solve at
        that batch size) outside any timed call; the seconds it took (0 when already compiled)."""
        m = self.model_for(kin)
        done = self._warm.setdefault(kin.robot, set())
        key = (int(max_iters), None if batch is None else int(batch))
        if key in done:
            return 0.0
        hard = self.limits == "constraint"
        t0 = time.perf_counter()
        q0 = m.to_pyroki(kin.home)
        T = _wxyz_xyz([kin.fk(kin.home)[0]], [kin.fk(kin.home)[1]])
        if batch is None:
            np.asarray(m.one(m.robot, m.link, T[0], q0, max_iters=int(max_iters), hard=hard)[0])
        else:
            np.asarray(m.many(m.robot, m.link, np.repeat(T, batch, axis=0), np.tile(q0, (batch, 1)),
                              max_iters=int(max_iters), hard=hard)[0])
        dt = time.perf_counter() - t0
        done.add(key)
        self.compile_s[(kin.robot.name, *key)] = dt
        return dt

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        m = self.model_for(kin)
        self.warm(kin, max_iters)
        T = _wxyz_xyz([target.p], [target.R])[0]
        start = m.to_pyroki(q0)
        one, robot, link, cap, hard = m.one, m.robot, m.link, int(max_iters), self.limits == "constraint"

        def call(deadline_ns=None):
            q, it = one(robot, link, T, start, max_iters=cap, hard=hard)
            return np.asarray(q), it  # reading q waits for the solve; the count, ready with it, is read after

        def finish(raw):
            q, it = raw
            return result(kin, target, m.from_pyroki(q), tol_pos, tol_rot, it, stopped="max_iters")

        return call, finish

    def solve_batch(self, kin, targets, Q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None,
                    deadline_ns=None) -> BatchResult:
        """One jitted, vmapped solve of every target (compiled for this batch size first, outside the time);
        ``time_s`` is that call's wall time, the answers' transfer back included."""
        m = self.model_for(kin)
        P, R = stack_targets(targets)
        Q0 = np.asarray(Q0, dtype=float)
        B = len(P)
        self.warm(kin, max_iters, batch=B)
        T = _wxyz_xyz(P, R)
        start = m.to_pyroki(Q0)
        t0 = time.perf_counter_ns()
        q, it = m.many(m.robot, m.link, T, start, max_iters=int(max_iters), hard=self.limits == "constraint")
        q, it = np.asarray(q), np.asarray(it)
        dt = (time.perf_counter_ns() - t0) * 1e-9
        Q = m.from_pyroki(q)
        res = [result(kin, _pose(P[b], R[b]), Q[b], tol_pos, tol_rot, int(it[b]), stopped="max_iters")
               for b in range(B)]
        return BatchResult.from_results(res, dt, kin.dof)


def _pose(p, R):
    from robots import Pose

    return Pose(p, R)

