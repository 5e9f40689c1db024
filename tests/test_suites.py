"""Target suites: reproducible, identical for every solver, and each one what its name says."""

from __future__ import annotations

import numpy as np
import pytest

import robots
import solvers
from harness.task import suites
from robots.errors import InputError, UnknownNameError

ROBOTS = robots.names()
# The suites know singular postures and a ball-shaped reach for the first five arms only: gen3, scara and
# ur5e-rail have no entry in suites.SINGULAR_POSTURES, and a rail or a SCARA's workspace is no ball around
# the shoulder, so "unreachable" targets can be reached. Marked until harness/task/suites.py learns them.
_SUITE_GAPS = {
    "near-singular": ("gen3", "scara", "ur5e-rail"),
    "boundary": ("ur5e-rail",),
    "unreachable": ("scara", "ur5e-rail"),
}


def _robots_for(gap: str):
    reason = {"near-singular": "no singular postures for this arm in harness/task/suites.py",
              "boundary": "a rail's workspace is no ball around the shoulder",
              "unreachable": "the suite's ball-shaped reach does not bound this arm's workspace"}[gap]
    return [pytest.param(r, marks=pytest.mark.xfail(reason=reason, strict=True)) if r in _SUITE_GAPS[gap] else r
            for r in ROBOTS]


@pytest.fixture(scope="module")
def loaded():
    return {name: robots.load(name) for name in ROBOTS}


def _key(t):
    return (t.seed, tuple(np.concatenate([np.r_[p.p, p.R.ravel()] for p in t.targets]).tolist()), tuple(t.q0.tolist()))


@pytest.mark.parametrize("suite", suites.SUITES)
def test_same_seed_gives_same_trials_and_different_seeds_differ(loaded, suite):
    """Same run seed: identical targets and starts; another seed: different ones."""
    r = loaded["panda"]
    a = suites.make(suite, r, 4, seed=3)
    b = suites.make(suite, r, 4, seed=3)
    c = suites.make(suite, r, 4, seed=4)
    assert [_key(t) for t in a] == [_key(t) for t in b]
    assert all(_key(x) != _key(y) for x, y in zip(a, c))


def test_a_trial_depends_on_its_index_only_not_on_n_or_order(loaded):
    """Trial i is the same whether drawn alone, within n=3 or within n=8 (workers draw trials one by one)."""
    r = loaded["ur5e"]
    alone = suites.trial("reachable", r, 2, seed=0)
    assert _key(suites.make("reachable", r, 3, seed=0)[2]) == _key(alone)
    assert _key(suites.make("reachable", r, 8, seed=0)[2]) == _key(alone)


def test_trial_seeds_differ_across_robots_suites_and_indices():
    """The trial seed mixes run seed, robot, suite and index."""
    seeds = {suites.trial_seed(s, r, x, i) for s in (0, 1) for r in ("panda", "ur5e") for x in suites.SUITES
             for i in range(5)}
    assert len(seeds) == 2 * 2 * len(suites.SUITES) * 5
    assert all(0 <= s < 2**63 for s in seeds)


@pytest.mark.parametrize("robot", ROBOTS)
def test_reachable_targets_are_fk_of_configurations_within_limits(loaded, robot):
    """Each reachable target is the FK of q_ref, which lies within the limits; q0 is within limits too."""
    r = loaded[robot]
    kin = r.kinematics()
    for t in suites.make("reachable", r, 10, seed=1):
        assert kin.within_limits(t.q_ref) and kin.within_limits(t.q0)
        p, R = kin.fk(t.q_ref)
        np.testing.assert_allclose(t.target.p, p, atol=1e-12)
        np.testing.assert_allclose(t.target.R, R, atol=1e-12)


def test_start_home_gives_the_home_pose_and_the_same_targets(loaded):
    """start=home changes the start configuration only, never the targets."""
    r = loaded["panda"]
    rnd = suites.make("reachable", r, 5, seed=0, start="random")
    home = suites.make("reachable", r, 5, seed=0, start="home")
    for a, b in zip(rnd, home):
        np.testing.assert_array_equal(b.q0, r.home)
        assert a.target == b.target
    assert not np.allclose(rnd[0].q0, r.home)


@pytest.mark.parametrize("robot", _robots_for("near-singular"))
def test_near_singular_targets_have_manipulability_below_the_threshold(loaded, robot):
    """Every near-singular target comes from a configuration below 10% of the median manipulability."""
    r = loaded[robot]
    kin = r.kinematics()
    thr = suites.constants(r)["singular_threshold"]
    trials = suites.make("near-singular", r, 20, seed=0)
    for t in trials:
        assert kin.manipulability(t.q_ref) <= thr, t.kind
        assert kin.within_limits(t.q_ref)
    assert {t.kind for t in trials} >= {"boundary", *(k for k, _ in suites.SINGULAR_POSTURES[robot])}


@pytest.mark.parametrize("robot", _robots_for("boundary"))
def test_boundary_near_singular_targets_lie_just_inside_the_reach(loaded, robot):
    """The "boundary" targets are within 5% inside the reach, measured from the shoulder; they are common."""
    r = loaded[robot]
    c = suites.constants(r)
    trials = suites.make("near-singular", r, 30, seed=0)
    d = [np.linalg.norm(t.target.p - c["center"]) for t in trials if t.kind == "boundary"]
    assert len(d) >= 5
    assert all(0.95 * c["reach"] <= x <= c["reach"] for x in d)


@pytest.mark.parametrize("robot", ROBOTS)
def test_reach_bounds_every_sampled_configuration(loaded, robot):
    """No configuration puts the end effector farther from the shoulder than the computed reach."""
    r = loaded[robot]
    c = suites.constants(r)
    Q = r.random_q(np.random.default_rng(99), 5000)
    P, _ = r.chain().fk_batch(Q)
    assert np.linalg.norm(P - c["center"], axis=1).max() <= c["reach"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_unreachable_targets_lie_5_to_50_percent_beyond_the_reach(loaded, robot):
    """Unreachable positions are 1.05-1.5 reaches from the shoulder (planar ones stay in the plane)."""
    r = loaded[robot]
    c = suites.constants(r)
    kin = r.kinematics()
    z_plane = kin.fk(r.home)[0][2]
    for t in suites.make("unreachable", r, 20, seed=0):
        d = np.linalg.norm(t.target.p - c["center"]) / c["reach"]
        assert 1.05 - 1e-9 <= d <= 1.5 + 1e-9
        if r.task_rows == (0, 1):
            assert t.target.p[2] == pytest.approx(z_plane)


def test_trajectory_frames_interpolate_linearly_between_keyframes(loaded):
    """A path has n_solves frames; positions between keyframes lie on the straight segment, evenly spaced."""
    r = loaded["iiwa7"]
    t = suites.trial("trajectory", r, 0, seed=0)
    assert len(t.targets) == suites.n_solves("trajectory") == 31
    P = np.array([f.p for f in t.targets])
    k = suites.TRAJ_FRAMES_PER_SEGMENT
    for s in range(suites.TRAJ_KEYFRAMES - 1):
        a, b = P[s * k], P[(s + 1) * k]
        for j in range(k + 1):
            np.testing.assert_allclose(P[s * k + j], a + (j / k) * (b - a), atol=1e-12)
    for f0, f1 in zip(t.targets[:-1], t.targets[1:]):  # slerp: small, smooth rotation steps
        assert robots.rotation_angle(f1.R @ f0.R.T) < 0.5


def test_bad_suite_start_and_n_raise_project_errors(loaded):
    """Unknown names list the valid ones; n must be a positive integer."""
    r = loaded["panda"]
    with pytest.raises(UnknownNameError) as e:
        suites.make("reachble", r, 3)
    assert str(e.value) == ("unknown suite 'reachble'; known: near-singular, reachable, scene-shelf, scene-table, sim-path, "
                            "sim-reach, sim-servo, sim-singular, trajectory, unreachable; "
                            "did you mean 'reachable'?")
    with pytest.raises(UnknownNameError) as e:
        suites.make("reachable", r, 3, start="hom")
    assert str(e.value) == "unknown start 'hom'; known: home, random; did you mean 'home'?"
    with pytest.raises(InputError) as e:
        suites.make("reachable", r, 0)
    assert str(e.value) == "n must be a positive integer, got 0"


def _supported(robot):
    kin = robot.kinematics()
    out = []
    for name in solvers.names():
        cls = solvers.get_class(name)
        if getattr(cls, "test_fault", False) or not cls.available()[0]:
            continue
        s = cls()
        if s.supports(kin)[0]:
            out.append((name, s))
    return kin, out


@pytest.mark.parametrize("robot", _robots_for("unreachable"))
def test_unreachable_suite_never_produces_nan_for_any_solver(loaded, robot):
    """Every available solver returns a finite q and finite errors on unreachable targets, and never succeeds;
    a library that returns no answer of its own says so (answered False, errors NaN) instead."""
    r = loaded[robot]
    kin, pairs = _supported(r)
    assert pairs
    check = r.kinematics()
    for t in suites.make("unreachable", r, 2, seed=0):
        for name, s in pairs:
            res = s.solve(kin, t.target, t.q0, max_iters=30, seed=t.seed)
            assert np.all(np.isfinite(res.q)), name
            if not res.answered:
                assert not res.success and np.isnan(res.pos_err) and np.isnan(res.rot_err), name
                continue
            assert np.isfinite(res.pos_err) and np.isfinite(res.rot_err), name
            p, _ = check.fk(res.q)
            assert np.linalg.norm(p - t.target.p) > 1e-3, name  # the FK re-check: no success here
