"""The closed-form 2-link solver: solutions through FK, solution counts, and the notes' formulas."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import robots
import solvers
from robots import Pose
from solvers.analytic import PlanarGeometry

L1, L2 = 1.0, 0.8  # planar2's link lengths (robots/models/planar2.xml)


@functools.cache
def kin():
    return robots.load("planar2").kinematics()


def test_geometry_is_read_off_the_kinematics():
    """The link lengths, axis signs and offsets found from FK and J are planar2's 1.0 m, 0.8 m, +z, 0."""
    g = PlanarGeometry.of(kin())
    assert (g.L1, g.L2) == pytest.approx((L1, L2), abs=1e-12)
    assert (g.s1, g.s2) == (1.0, 1.0)
    assert (g.c1, g.c2) == pytest.approx((0.0, 0.0), abs=1e-12)
    np.testing.assert_allclose(g.base, [0.0, 0.0], atol=1e-12)


def test_both_solutions_reproduce_the_target_through_fk():
    """For 50 seeded reachable targets both elbow solutions land on the target to 1e-12 m."""
    k = kin()
    s = solvers.make("analytic")
    rng = np.random.default_rng(0)
    for _ in range(50):
        target = Pose(*k.fk(k.robot.random_q(rng)))
        sols = s.solutions(k, target)
        assert len(sols) == 2
        assert sols[0][1] == pytest.approx(-sols[1][1])  # the two elbows
        for q in sols:
            p, _ = k.fk(q)
            assert np.linalg.norm(p - target.p) < 1e-12


def test_solution_count_outside_on_the_boundary_and_inside():
    """0 solutions out of reach (and inside the inner circle), 1 on the reach circle, 2 inside the annulus."""
    k = kin()
    s = solvers.make("analytic")
    for angle in np.linspace(-3.0, 3.0, 7):
        d = np.array([math.cos(angle), math.sin(angle), 0.0])
        assert len(s.solutions(k, Pose(2.0 * d))) == 0  # beyond L1 + L2
        assert len(s.solutions(k, Pose(0.1 * d))) == 0  # inside |L1 - L2| = 0.2
        assert len(s.solutions(k, Pose((L1 + L2) * d))) == 1
        assert len(s.solutions(k, Pose((L1 - L2) * d))) == 1
        assert len(s.solutions(k, Pose(1.2 * d))) == 2
    stretched = s.solutions(k, Pose(k.fk(np.array([0.7, 0.0]))[0]))
    np.testing.assert_allclose(stretched[0], [0.7, 0.0], atol=1e-7)


def test_solutions_agree_with_the_notes_formulas():
    """theta2 = pi - acos((L1^2 + L2^2 - X^2 - Y^2) / (2 L1 L2)), theta1 = acos(X / r) - acos((L1^2 + r^2 - L2^2) / (2 L1 r))."""
    k = kin()
    s = solvers.make("analytic")
    rng = np.random.default_rng(1)
    checked = 0
    while checked < 30:
        r = rng.uniform(0.25, 1.75)
        th = rng.uniform(0.05, math.pi - 0.05)  # upper half plane, where acos(X / r) has the right quadrant
        X, Y = r * math.cos(th), r * math.sin(th)
        theta2 = math.pi - math.acos((L1**2 + L2**2 - X**2 - Y**2) / (2 * L1 * L2))
        theta1 = math.acos(X / math.hypot(X, Y)) - math.acos((L1**2 + r**2 - L2**2) / (2 * L1 * r))
        sols = s.solutions(k, Pose([X, Y, 0.0]))
        positive = max(sols, key=lambda q: q[1])
        np.testing.assert_allclose(positive, [theta1, theta2], atol=1e-12)
        checked += 1


def test_solve_returns_the_solution_closest_to_the_start_or_the_asked_elbow():
    """elbow='closest' follows q0; elbow='positive'/'negative' pick the sign of q2; one iteration, history rows 2."""
    k = kin()
    target = Pose(k.fk(np.array([0.3, 1.2]))[0])
    near_up = solvers.make("analytic").solve(k, target, np.array([0.2, 1.0]))
    near_down = solvers.make("analytic").solve(k, target, np.array([1.5, -1.0]))
    assert near_up.q[1] > 0 > near_down.q[1]
    assert near_up.success and near_up.status == "converged" and near_up.iterations == 1
    assert near_up.history.shape == (2, 3)
    assert near_up.message == "2 solution(s)"
    assert solvers.make("analytic", elbow="negative").solve(k, target, np.array([0.2, 1.0])).q[1] < 0
    assert solvers.make("analytic", elbow="positive").solve(k, target, np.array([1.5, -1.0])).q[1] > 0


def test_out_of_reach_target_is_unreachable_with_the_arm_stretched_toward_it():
    """Status 'unreachable', q finite, q2 = 0 and q1 pointing at the target; folded for a target near the base."""
    k = kin()
    res = solvers.make("analytic").solve(k, Pose([3.0, 3.0, 0.0]), k.home)
    assert res.status == "unreachable" and not res.success
    np.testing.assert_allclose(res.q, [math.pi / 4, 0.0], atol=1e-12)
    assert res.pos_err == pytest.approx(math.hypot(3, 3) - 1.8)
    assert res.message == "target out of reach"
    near = solvers.make("analytic").solve(k, Pose([0.0, 0.05, 0.0]), k.home)
    assert near.status == "unreachable" and np.all(np.isfinite(near.q))
    assert near.q[0] == pytest.approx(math.pi / 2)
    assert abs(near.q[1]) == pytest.approx(3.05)  # folded as far as the limit allows


def test_solutions_outside_the_limits_are_dropped():
    """A target that needs |q2| > 3.05 (beyond planar2's limit) has 2 solutions, none kept: 'unreachable'."""
    k = kin()
    target = Pose(k.fk(np.array([0.0, 3.1]))[0])
    assert len(solvers.make("analytic").solutions(k, target)) == 2
    res = solvers.make("analytic").solve(k, target, k.home)
    assert res.status == "unreachable"
    assert res.message == "2 solution(s), none within the joint limits"
    assert solvers.make("analytic", limits="ignore").solve(k, target, k.home).success


def test_analytic_applies_to_two_link_planar_arms_and_the_named_arms():
    """supports() is true for planar2 and the arms with a closed form, with the reason for the others."""
    s = solvers.make("analytic")
    assert s.supports(kin()) == (True, "")
    ok, why = s.supports(robots.load("planar3").kinematics())
    assert not ok
    assert why == ("closed form only for 2-link planar arms (2 joints, x-y task) and for ur5e, panda, iiwa7, iiwa14; "
                   "planar3 has 3 joints and task rows (0, 1)")


def test_analytic_respects_a_passed_deadline():
    """A deadline already past: status 'timeout', q0 returned, no iteration."""
    k = kin()
    res = solvers.make("analytic").solve(k, Pose([1.0, 1.0, 0.0]), k.home, deadline_ns=0)
    assert res.status == "timeout" and res.iterations == 0
    np.testing.assert_array_equal(res.q, k.home)
