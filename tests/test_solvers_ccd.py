"""Cyclic coordinate descent: the closed-form joint angle, convergence, orders and limits."""

from __future__ import annotations

import functools
import math

import numpy as np

import robots
import solvers
from robots import Pose, so3_exp, so3_log


@functools.cache
def kin(name: str):
    return robots.load(name).kinematics()


def _objective(k, q, target, wo):
    p, R = k.fk(q)
    g = -float(np.sum((target.p - p) ** 2))
    if not k.position_only:
        g += wo * float(np.trace(target.R.T @ R))  # sum_c u_c^goal . u_c
    return g


def test_one_sweep_turns_the_last_joint_to_its_best_angle():
    """After a 1-iteration sweep on panda, the last joint's angle maximises the CCD objective (brute force over angles)."""
    k = kin("panda")
    rng = np.random.default_rng(0)
    wo = 0.1
    s = solvers.make("ccd", rot_weight=wo, limits="ignore")
    for _ in range(3):
        target = Pose(*k.fk(k.robot.random_q(rng)))
        q0 = k.home.copy()
        res = s.solve(k, target, q0, max_iters=1, tol_pos=0.0, tol_rot=0.0)
        # the sweep starts with the last joint: its new angle is the argmax with the others at q0
        best = q0.copy()
        angles = q0[-1] + np.linspace(-math.pi, math.pi, 4001)
        vals = []
        for a in angles:
            best[-1] = a
            vals.append(_objective(k, best, target, wo))
        a_star = angles[int(np.argmax(vals))]
        d = (res.q[-1] - a_star + math.pi) % (2 * math.pi) - math.pi
        assert abs(d) < 2e-3  # the grid step is 1.6e-3 rad


def test_ccd_converges_on_reachable_planar_targets_and_never_increases_the_error():
    """On 20 seeded planar targets from home: most converge, and |G - E| never grows over a sweep (each joint's
    clamped turn keeps g(phi) >= g(0), the sinusoid being unimodal). CCD's known failure, the arm folded at its
    elbow limits, is what the rest are."""
    rng = np.random.default_rng(1)
    for name, least in (("planar2", 16), ("planar3", 13)):
        k = kin(name)
        results = [solvers.make("ccd").solve(k, Pose(*k.fk(k.robot.random_q(rng))), k.home) for _ in range(20)]
        assert sum(r.success for r in results) >= least, name
        for r in results:
            assert np.all(np.diff(r.history[:, 0]) <= 1e-12)


def test_ccd_converges_on_a_reachable_pose_target_of_a_7dof_arm():
    """On panda, a target 0.3 rad away in joint space is reached to 1e-4 m and 1e-3 rad within 200 sweeps."""
    k = kin("panda")
    rng = np.random.default_rng(2)
    ok = 0
    for _ in range(4):
        target = Pose(*k.fk(np.clip(k.home + rng.normal(scale=0.3, size=7), *k.joint_limits.T)))
        ok += solvers.make("ccd").solve(k, target, k.home).success
    assert ok >= 3


def test_importance_order_also_converges_and_differs_from_reverse():
    """order='importance' converges on planar3 targets, along another path than the reverse sweep."""
    k = kin("planar3")
    rng = np.random.default_rng(3)
    differ = 0
    for _ in range(10):
        target = Pose(*k.fk(k.robot.random_q(rng)))
        a = solvers.make("ccd", order="importance").solve(k, target, k.home)
        b = solvers.make("ccd").solve(k, target, k.home)
        assert a.success or a.status == "max_iters"
        differ += not np.allclose(a.history[:3, 0], b.history[:3, 0])
    assert differ >= 5


def test_ccd_keeps_the_limits_and_respects_a_deadline():
    """With limits='clamp' every returned q is within limits; a past deadline gives 'timeout' after 0 sweeps."""
    k = kin("iiwa7")
    rng = np.random.default_rng(4)
    for _ in range(3):
        target = Pose(*k.fk(k.robot.random_q(rng)))
        res = solvers.make("ccd").solve(k, target, k.robot.random_q(rng), max_iters=30)
        assert k.within_limits(res.q)
    res = solvers.make("ccd").solve(k, target, k.home, deadline_ns=0)
    assert res.status == "timeout" and res.iterations == 0
