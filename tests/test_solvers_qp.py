"""The velocity QP: hard joint and velocity limits at every iteration, the unconstrained step, convergence."""

from __future__ import annotations

import functools

import numpy as np

import robots
import solvers
from robots import Pose


@functools.cache
def kin(name: str):
    return robots.load(name).kinematics()


class Recording:
    """Wraps a solver's step to record every iterate q and step dq the shared loop hands it."""

    def __init__(self, solver):
        self.solver, self.qs, self.dqs = solver, [], []
        step = solver.step

        def recorded(J, e, q):
            dq = step(J, e, q)
            self.qs.append(q.copy())
            self.dqs.append(np.array(dq, copy=True))
            return dq

        solver.step = recorded


def test_qp_never_leaves_the_joint_limits_at_any_iteration():
    """With the loop's clamp off (limits='ignore'), every iterate and q + dq stay within the limits (panda, iiwa7)."""
    rng = np.random.default_rng(0)
    for name in ("panda", "iiwa7"):
        k = kin(name)
        lo, hi = k.joint_limits[:, 0], k.joint_limits[:, 1]
        for _ in range(8):
            target = Pose(*k.fk(k.robot.random_q(rng)))
            rec = Recording(solvers.make("qp", limits="ignore"))
            res = rec.solver.solve(k, target, k.robot.random_q(rng))
            for q, dq in zip(rec.qs, rec.dqs):
                assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
                assert np.all(q + dq >= lo - 1e-9) and np.all(q + dq <= hi + 1e-9)
            assert k.within_limits(res.q)


def test_qp_keeps_the_velocity_bound():
    """|dq_i| <= v_i dt at every step (dt = 0.1 s)."""
    k = kin("ur5e")
    rng = np.random.default_rng(1)
    for _ in range(5):
        rec = Recording(solvers.make("qp", dt=0.1))
        rec.solver.solve(k, Pose(*k.fk(k.robot.random_q(rng))), k.home, max_iters=50)
        for dq in rec.dqs:
            assert np.all(np.abs(dq) <= k.velocity_limits * 0.1 + 1e-9)


def test_qp_step_with_inactive_bounds_is_the_damped_least_squares_step():
    """Far from every bound the QP's optimum is (J^T W J + (E + w_bar) I)^-1 J^T W e."""
    k = kin("panda")
    q = k.home.copy()
    s = solvers.make("qp", dt=float("inf"))
    s.reset(k, Pose(*k.fk(q)), q)
    J = k.jacobian(q)
    e = np.array([0.01, -0.02, 0.01, 0.02, 0.0, -0.01])
    E = 0.5 * e @ e
    ref = np.linalg.solve(J.T @ J + (E + 1e-5) * np.eye(7), J.T @ e)
    assert np.all(q + ref < k.joint_limits[:, 1]) and np.all(q + ref > k.joint_limits[:, 0])
    np.testing.assert_allclose(s.step(J, e, q), ref, rtol=1e-6, atol=1e-9)


def test_qp_converges_on_reachable_targets():
    """qp reaches at least 17 of 20 seeded reachable iiwa7 targets and 16 of 20 panda targets from home."""
    rng = np.random.default_rng(2)
    for name, least in (("iiwa7", 17), ("panda", 16)):
        k = kin(name)
        ok = sum(solvers.make("qp").solve(k, Pose(*k.fk(k.robot.random_q(rng))), k.home).success for _ in range(20))
        assert ok >= least, name
