"""Conformance of every registered non-peer solver on every robot it supports, and success-rate floors."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import robots
import solvers
from robots import Pose, so3_log

OWN = [n for n in solvers.names() if not solvers.get_class(n).peer]
ROBOTS = robots.names()


@functools.cache
def _kin(robot: str):
    return robots.load(robot).kinematics()


def _pairs():
    out = []
    for s in OWN:
        solver = solvers.make(s)
        for r in ROBOTS:
            if solver.supports(_kin(r))[0]:
                out.append((s, r))
    return out


PAIRS = _pairs()


def _clamped(name: str):
    """The solver configured to keep the joint limits by clamping."""
    spec = solvers.get_class(name).param_spec()
    if "limits" in spec:
        return solvers.make(name, limits="clamp")
    if name == "restarts":
        return solvers.make(name, inner_params={"limits": "clamp"})
    return solvers.make(name)


def _reachable(robot: str, seed: int) -> tuple[Pose, np.ndarray]:
    kin = _kin(robot)
    rng = np.random.default_rng(seed)
    p, R = kin.fk(kin.robot.random_q(rng))
    return Pose(p, R), kin.robot.random_q(rng)


def _fk_errors(kin, target: Pose, q) -> tuple[float, float]:
    p, R = kin.fk(q)
    rot = 0.0 if kin.position_only else float(np.linalg.norm(so3_log(target.R @ R.T)))
    return float(np.linalg.norm(target.p - p)), rot


def test_every_own_solver_supports_some_robot():
    """Each registered non-peer solver applies to at least one built-in robot, and says why not elsewhere."""
    for s in OWN:
        solver = solvers.make(s)
        verdicts = [solver.supports(_kin(r)) for r in ROBOTS]
        assert any(ok for ok, _ in verdicts), s
        for ok, why in verdicts:
            assert ok or why, f"{s}: no reason given"
            assert not ok or why == ""


@pytest.mark.parametrize("name,robot", PAIRS)
def test_output_is_finite_and_well_formed(name, robot):
    """From home and from a random start: finite q, a status from STATUSES, a (iterations + 1, 3) history."""
    kin = _kin(robot)
    solver = solvers.make(name)
    target, q_random = _reachable(robot, 1)
    for q0 in (kin.home, q_random):
        res = solver.solve(kin, target, q0, seed=3)
        assert res.q.shape == (kin.dof,)
        assert np.all(np.isfinite(res.q))
        assert res.status in solvers.STATUSES
        assert res.success == (res.status == "converged")
        if res.answered:
            assert np.isfinite(res.pos_err) and np.isfinite(res.rot_err)
        else:  # no answer of its own (a closed form without a solution): NaN errors, never a success
            assert not res.success and np.isnan(res.pos_err) and np.isnan(res.rot_err)
        if res.history is not None:
            assert res.history.shape == (res.iterations + 1, 3)
            assert np.all(np.isfinite(res.history))
        if res.success:
            pe, re = _fk_errors(kin, target, res.q)
            assert pe <= 1e-4 + 1e-12 and re <= 1e-3 + 1e-12


@pytest.mark.parametrize("name,robot", PAIRS)
def test_same_seed_same_answer(name, robot):
    """Two solves with the same seed, target and start return the same q, iterations and status."""
    kin = _kin(robot)
    target, q0 = _reachable(robot, 2)
    a = solvers.make(name).solve(kin, target, q0, seed=11, max_iters=60)
    b = solvers.make(name).solve(kin, target, q0, seed=11, max_iters=60)
    np.testing.assert_array_equal(a.q, b.q)
    assert (a.iterations, a.status, a.restarts) == (b.iterations, b.status, b.restarts)


@pytest.mark.parametrize("name,robot", PAIRS)
def test_clamped_solver_keeps_the_limits(name, robot):
    """With limits clamped, the returned q lies within the joint limits, from a start outside them too."""
    kin = _kin(robot)
    solver = _clamped(name)
    lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
    for seed in (4, 5):
        target, q0 = _reachable(robot, seed)
        outside = q0 + (hi - lo) * np.where(np.arange(kin.dof) % 2 == 0, 0.7, -0.7)
        for start in (q0, outside):
            res = solver.solve(kin, target, start, seed=seed, max_iters=80)
            assert kin.within_limits(res.q), (res.q, lo, hi)


@pytest.mark.parametrize("name,robot", PAIRS)
def test_unreachable_target_is_never_a_success(name, robot):
    """A target 10 m from the base is not reported as a success, and the returned q stays finite; its error
    is large, or NaN for a closed form that says it has no answer."""
    kin = _kin(robot)
    target = Pose([10.0, 3.0, 0.0 if kin.position_only else 2.0], np.eye(3))
    res = solvers.make(name).solve(kin, target, kin.home, seed=0, max_iters=50)
    assert not res.success
    assert res.status != "converged"
    assert np.all(np.isfinite(res.q))
    assert res.pos_err > 1.0 if res.answered else np.isnan(res.pos_err)


# --- success-rate floors -------------------------------------------------------------------------
# Reachable targets: FK of uniform random configurations within the limits (seed 12345), solved from
# the home pose at 1e-4 m / 1e-3 rad with max_iters=200; success by an independent FK re-check.
# Floors sit a little below the rates measured when this test was written (the measured count in
# the comment): 3 points below for N >= 100, 5 for N = 20, 0.99 where all succeeded. To keep this
# file under a minute on a shared 2-core machine, the slow solvers on the 6- and 7-DoF arms use the
# first N of the same targets: ccd N = 20 (up to 200 sweeps of 7 joints each), and pinv, nullspace,
# alt-jacobian and sdls N = 100 (their failures run to max_iters); everything else (the 4-DoF scara
# included) N = 200.
TARGETS_SEED = 12345
FLOORS = {
    # (solver, robot): (N targets, floor on the success rate)
    ('analytic+lm', 'iiwa14'): (200, 0.99),  # measured 200/200
    ('analytic+lm', 'iiwa7'): (200, 0.99),  # measured 200/200
    ('analytic+lm', 'panda'): (200, 0.96),  # measured 199/200
    ('analytic+lm', 'ur5e'): (200, 0.99),  # measured 200/200
    ('alt-jacobian', 'gen3'): (100, 0.89),  # measured 92/100
    ('alt-jacobian', 'iiwa14'): (100, 0.86),  # measured 89/100
    ('alt-jacobian', 'iiwa7'): (100, 0.85),  # measured 88/100
    ('alt-jacobian', 'panda'): (100, 0.72),  # measured 75/100
    ('alt-jacobian', 'planar2'): (200, 0.65),  # measured 138/200
    ('alt-jacobian', 'planar3'): (200, 0.88),  # measured 183/200
    ('alt-jacobian', 'scara'): (200, 0.91),  # measured 188/200
    ('alt-jacobian', 'ur5e'): (100, 0.60),  # measured 63/100
    ('alt-jacobian', 'ur5e-rail'): (100, 0.78),  # measured 81/100
    ('analytic', 'iiwa14'): (200, 0.93),  # measured 193/200 (arm angle of home)
    ('analytic', 'iiwa7'): (200, 0.94),  # measured 194/200 (arm angle of home)
    ('analytic', 'panda'): (200, 0.30),  # measured 66/200 (q7 of home)
    ('analytic', 'planar2'): (200, 0.99),  # measured 200/200
    ('analytic', 'ur5e'): (200, 0.99),  # measured 200/200
    ('ccd', 'gen3'): (20, 0.50),  # measured 11/20
    ('ccd', 'iiwa14'): (20, 0.35),  # measured 8/20
    ('ccd', 'iiwa7'): (20, 0.30),  # measured 7/20
    ('ccd', 'panda'): (20, 0.35),  # measured 8/20
    ('ccd', 'planar2'): (200, 0.86),  # measured 179/200
    ('ccd', 'planar3'): (200, 0.74),  # measured 155/200
    ('ccd', 'scara'): (200, 0.69),  # measured 144/200
    ('ccd', 'ur5e'): (20, 0.54),  # measured 12/20
    ('ccd', 'ur5e-rail'): (20, 0.70),  # measured 15/20
    ('dls', 'gen3'): (200, 0.85),  # measured 176/200
    ('dls', 'iiwa14'): (200, 0.88),  # measured 183/200
    ('dls', 'iiwa7'): (200, 0.88),  # measured 182/200
    ('dls', 'panda'): (200, 0.65),  # measured 138/200
    ('dls', 'planar2'): (200, 0.84),  # measured 174/200
    ('dls', 'planar3'): (200, 0.81),  # measured 169/200
    ('dls', 'scara'): (200, 0.83),  # measured 173/200
    ('dls', 'ur5e'): (200, 0.77),  # measured 160/200
    ('dls', 'ur5e-rail'): (200, 0.73),  # measured 152/200
    ('dls-adaptive', 'gen3'): (200, 0.85),  # measured 176/200
    ('dls-adaptive', 'iiwa14'): (200, 0.88),  # measured 182/200
    ('dls-adaptive', 'iiwa7'): (200, 0.88),  # measured 182/200
    ('dls-adaptive', 'panda'): (200, 0.67),  # measured 140/200
    ('dls-adaptive', 'planar2'): (200, 0.84),  # measured 174/200
    ('dls-adaptive', 'planar3'): (200, 0.81),  # measured 169/200
    ('dls-adaptive', 'scara'): (200, 0.83),  # measured 173/200
    ('dls-adaptive', 'ur5e'): (200, 0.77),  # measured 160/200
    ('dls-adaptive', 'ur5e-rail'): (200, 0.73),  # measured 152/200
    ('jacobian-inverse', 'planar2'): (200, 0.84),  # measured 174/200
    ('jacobian-inverse', 'scara'): (200, 0.83),  # measured 173/200
    ('jacobian-inverse', 'ur5e'): (200, 0.56),  # measured 120/200
    ('jacobian-transpose', 'gen3'): (50, 0.00),  # measured 0/50
    ('jacobian-transpose', 'iiwa14'): (50, 0.00),  # measured 3/50
    ('jacobian-transpose', 'iiwa7'): (50, 0.05),  # measured 5/50
    ('jacobian-transpose', 'panda'): (50, 0.00),  # measured 1/50
    ('jacobian-transpose', 'planar2'): (200, 0.76),  # measured 158/200
    ('jacobian-transpose', 'planar3'): (200, 0.83),  # measured 172/200
    ('jacobian-transpose', 'scara'): (200, 0.09),  # measured 24/200
    ('jacobian-transpose', 'ur5e'): (50, 0.00),  # measured 1/50
    ('jacobian-transpose', 'ur5e-rail'): (50, 0.15),  # measured 10/50
    ('lm', 'gen3'): (200, 0.96),  # measured 199/200
    ('lm', 'iiwa14'): (200, 0.92),  # measured 191/200
    ('lm', 'iiwa7'): (200, 0.92),  # measured 190/200
    ('lm', 'panda'): (200, 0.78),  # measured 163/200
    ('lm', 'planar2'): (200, 0.99),  # measured 200/200
    ('lm', 'planar3'): (200, 0.85),  # measured 177/200
    ('lm', 'scara'): (200, 0.84),  # measured 175/200
    ('lm', 'ur5e'): (200, 0.87),  # measured 181/200
    ('lm', 'ur5e-rail'): (200, 0.94),  # measured 194/200
    ('lm-fast', 'gen3'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'iiwa14'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'iiwa7'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'panda'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'planar2'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'planar3'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'scara'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'ur5e'): (200, 0.99),  # measured 200/200
    ('lm-fast', 'ur5e-rail'): (200, 0.99),  # measured 200/200
    ('nullspace', 'gen3'): (100, 0.89),  # measured 92/100
    ('nullspace', 'iiwa14'): (100, 0.88),  # measured 91/100
    ('nullspace', 'iiwa7'): (100, 0.88),  # measured 91/100
    ('nullspace', 'panda'): (100, 0.61),  # measured 64/100
    ('nullspace', 'planar2'): (200, 0.84),  # measured 174/200
    ('nullspace', 'planar3'): (200, 0.81),  # measured 168/200
    ('nullspace', 'scara'): (200, 0.83),  # measured 173/200
    ('nullspace', 'ur5e'): (100, 0.59),  # measured 62/100
    ('nullspace', 'ur5e-rail'): (100, 0.48),  # measured 51/100
    ('pinv', 'gen3'): (100, 0.89),  # measured 92/100
    ('pinv', 'iiwa14'): (100, 0.89),  # measured 92/100
    ('pinv', 'iiwa7'): (100, 0.89),  # measured 92/100
    ('pinv', 'panda'): (100, 0.70),  # measured 73/100
    ('pinv', 'planar2'): (200, 0.84),  # measured 174/200
    ('pinv', 'planar3'): (200, 0.81),  # measured 169/200
    ('pinv', 'scara'): (200, 0.83),  # measured 173/200
    ('pinv', 'ur5e'): (100, 0.59),  # measured 62/100
    ('pinv', 'ur5e-rail'): (100, 0.70),  # measured 73/100
    ('qp', 'gen3'): (200, 0.94),  # measured 194/200
    ('qp', 'iiwa14'): (200, 0.92),  # measured 191/200
    ('qp', 'iiwa7'): (200, 0.92),  # measured 190/200
    ('qp', 'panda'): (200, 0.78),  # measured 163/200
    ('qp', 'planar2'): (200, 0.89),  # measured 185/200
    ('qp', 'planar3'): (200, 0.85),  # measured 176/200
    ('qp', 'scara'): (200, 0.84),  # measured 174/200
    ('qp', 'ur5e'): (200, 0.72),  # measured 150/200
    ('qp', 'ur5e-rail'): (200, 0.86),  # measured 178/200
    ('restarts', 'gen3'): (200, 0.99),  # measured 200/200
    ('restarts', 'iiwa14'): (200, 0.99),  # measured 200/200
    ('restarts', 'iiwa7'): (200, 0.99),  # measured 200/200
    ('restarts', 'panda'): (200, 0.99),  # measured 200/200
    ('restarts', 'planar2'): (200, 0.99),  # measured 200/200
    ('restarts', 'planar3'): (200, 0.99),  # measured 200/200
    ('restarts', 'scara'): (200, 0.99),  # measured 200/200
    ('restarts', 'ur5e'): (200, 0.99),  # measured 200/200
    ('restarts', 'ur5e-rail'): (200, 0.99),  # measured 200/200
    ('sdls', 'gen3'): (100, 0.92),  # measured 95/100
    ('sdls', 'iiwa14'): (100, 0.88),  # measured 91/100
    ('sdls', 'iiwa7'): (100, 0.90),  # measured 93/100
    ('sdls', 'panda'): (100, 0.71),  # measured 74/100
    ('sdls', 'planar2'): (200, 0.83),  # measured 173/200
    ('sdls', 'planar3'): (200, 0.89),  # measured 184/200
    ('sdls', 'scara'): (200, 0.82),  # measured 170/200
    ('sdls', 'ur5e'): (100, 0.71),  # measured 74/100
    ('sdls', 'ur5e-rail'): (100, 0.72),  # measured 75/100
}


@functools.cache
def _targets(robot: str, n: int) -> tuple[Pose, ...]:
    kin = _kin(robot)
    Q = kin.robot.random_q(np.random.default_rng(TARGETS_SEED), 200)[:n]
    return tuple(Pose(*kin.fk(q)) for q in Q)


def success_rate(name: str, robot: str, n: int) -> tuple[float, float]:
    """(success rate, median iterations) of a solver from home on the first n floor targets."""
    kin = _kin(robot)
    solver = solvers.make(name)
    ok, its = 0, []
    for i, target in enumerate(_targets(robot, n)):
        res = solver.solve(kin, target, kin.home, 1e-4, 1e-3, 200, seed=i, record=False)
        pe, re = _fk_errors(kin, target, res.q)
        ok += pe <= 1e-4 and re <= 1e-3
        its.append(res.iterations)
    return ok / n, float(np.median(its))


def test_every_supported_pair_has_a_floor():
    """Every registered non-peer solver on every robot it supports has a success-rate floor below."""
    assert sorted(FLOORS) == sorted(PAIRS)


@pytest.mark.parametrize("name,robot", sorted(FLOORS))
def test_success_rate_floor(name, robot):
    """The solver reaches at least its measured success rate on reachable targets from home."""
    n, floor = FLOORS[(name, robot)]
    rate, _ = success_rate(name, robot, n)
    assert rate >= floor, f"{name} on {robot}: {rate:.3f} < floor {floor:.3f} ({n} targets)"
