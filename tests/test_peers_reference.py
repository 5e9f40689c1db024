"""The field's reference solvers: TRAC-IK, EAIK, IK-Geo, frankik and PyRoki.

Each library's conventions checked by FK against MuJoCo, the robots each adapter takes or refuses (with
the reason), the cross-validation of the project's closed form against EAIK's and IK-Geo's solution
sets, frankik's measured defects, TRAC-IK's epsilon and limits, PyRoki's compile step and batch, and the
solution-set columns of a run. Every test skips, naming the package, when its library is not installed
(``pip install 'ikbench[peers]'``; PyRoki: ``pip install 'ikbench[pyroki]'``).
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import robots
import solvers
from robots import Pose
from solvers.analytic_iiwa import arm_angle
from solvers.limits import full_turn_hinges
from solvers.peers._geometry import Screws

ROOT = Path(__file__).resolve().parents[1]
ARMS = ("ur5e", "panda", "iiwa7")
CROSS_N = 1000  # random targets per arm of the cross-validation
MATCH = 1e-6  # [rad] per joint, modulo 2 pi on full-turn joints
PEER_PACKAGES = {"trac-ik": "pytracik", "eaik": "eaik", "ik-geo": "ik_geo", "frankik": "frankik", "pyroki": "pyroki"}


def peer(name: str, **params):
    """The adapter, or a skip naming the package and the pip command."""
    ok, hint = solvers.available(name)
    if not ok:
        pytest.skip(f"{PEER_PACKAGES[name]} not installed ({hint})")
    return solvers.make(name, **params)


def _kin(name: str):
    return robots.load(name).kinematics()


def gap(kin, A, b) -> np.ndarray:
    """Per row of A, the largest joint difference from b, modulo 2 pi on the full-turn joints."""
    d = np.abs(np.asarray(A, dtype=float).reshape(-1, kin.dof) - np.asarray(b, dtype=float))
    turns = full_turn_hinges(kin)
    if turns is not None:
        d[:, turns] = np.abs((d[:, turns] + math.pi) % (2 * math.pi) - math.pi)
    return d.max(axis=1)


def same_set(kin, A, B) -> bool:
    """Every row of A matches a row of B and every row of B one of A (to MATCH)."""
    A = np.asarray(A, dtype=float).reshape(-1, kin.dof)
    B = np.asarray(B, dtype=float).reshape(-1, kin.dof)
    if not len(A) or not len(B):
        return len(A) == len(B)
    return all(gap(kin, B, a).min() <= MATCH for a in A) and all(gap(kin, A, b).min() <= MATCH for b in B)


def fk_err(kin, target, q) -> float:
    p, R = kin.fk(q)
    return max(float(np.linalg.norm(p - target.p)), float(robots.rotation_angle(target.R @ R.T)))


# --- the libraries' conventions, by FK -----------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5e", "panda", "iiwa7", "gen3"])
def test_eaik_model_of_the_chain_has_mujocos_fk(name):
    """EAIK's fwdkin of the model built from the robot's chain (axes, points, the ee's rotation as R6T; a
    7-joint arm's held joint at a value) equals MuJoCo's FK to 1e-9 at random configurations."""
    s = peer("eaik")
    kin = _kin(name)
    plan, why = s.plan_for(kin)
    assert plan is not None, why
    rng = np.random.default_rng(1)
    for q in kin.robot.random_q(rng, 10):
        value = None if plan.joint is None else float(q[plan.joint])
        _, rob = s.model_at(kin, value)
        T = rob.fwdkin(q[plan.order])
        p, R = kin.fk(q)
        assert np.abs(T[:3, 3] - p).max() <= 1e-9 and np.abs(T[:3, :3] - R).max() <= 1e-9


def test_ik_geo_binding_takes_and_returns_rotations_transposed():
    """The ik_geo binding's forward_kinematics gives R_06 transposed, and get_ik solves for the transpose of
    the rotation it is given: passed R_06 itself, its solutions miss the target; passed R_06^T, they hit it."""
    import_or_skip = peer("ik-geo")  # noqa: F841  (skips without ik_geo)
    import ik_geo

    kin = _kin("ur5e")
    s = Screws.of(kin)
    w = s.o[4]
    chain = s.with_points([s.o[0], s.o[1], s.o[2], s.o[3], w, w])
    H, P = chain.hp()
    rob = ik_geo.Robot.three_parallel_two_intersecting(H.tolist(), P.tolist())
    rng = np.random.default_rng(2)
    for q in kin.robot.random_q(rng, 5):
        p, R = kin.fk(q)
        R06 = R @ s.R_T.T
        Rg, t = rob.forward_kinematics(q.tolist())
        assert np.abs(np.array(Rg) - R06.T).max() <= 1e-12 and np.abs(np.array(Rg) - R06).max() > 1e-3
        assert np.abs(np.array(t) - p).max() <= 1e-12
        target = Pose(p, R)
        right = [np.array(x) for x, ls in rob.get_ik(R06.T.tolist(), p.tolist()) if not ls]
        assert right and max(fk_err(kin, target, x) for x in right) <= 1e-9
        wrong = [np.array(x) for x, _ in rob.get_ik(R06.tolist(), p.tolist())]
        assert min(fk_err(kin, target, x) for x in wrong) > 1e-3


@pytest.mark.parametrize("name, family, reversed_", [("ur5e", "three_parallel_two_intersecting", False),
                                                     ("panda", "spherical_two_intersecting", True),
                                                     ("iiwa7", "spherical_two_intersecting", True),
                                                     ("gen3", "spherical_two_intersecting", False)])
def test_ik_geo_family_of_each_arm_and_its_fk(name, family, reversed_):
    """IK-Geo's family is read off the axes: the UR5e's three parallel axes and meeting wrist axes; the Panda
    and the iiwa (q7 held) as the reversed chain's spherical wrist with two meeting axes; the Gen3 with q3
    held. Each model's forward_kinematics (transposed back, reversed back) is MuJoCo's FK to 1e-9."""
    s = peer("ik-geo")
    kin = _kin(name)
    plan, why = s.plan_for(kin)
    assert plan is not None, why
    assert (plan.family, plan.rev) == (family, reversed_)
    assert plan.joint == {"ur5e": None, "panda": 6, "iiwa7": 6, "gen3": 2}[name]
    rng = np.random.default_rng(3)
    for q in kin.robot.random_q(rng, 10):
        _, m = s.model_at(kin, None if plan.joint is None else float(q[plan.joint]))
        p, R = m.fk(q)
        pm, Rm = kin.fk(q)
        assert np.abs(p - pm).max() <= 1e-9 and np.abs(R - Rm).max() <= 1e-9


def test_frankik_fk_is_the_hand_tool_point_and_ik_takes_the_flange():
    """frankik.fk(q) is the Panda's flange (the ee site here) times the Franka Hand's offset (-pi/4 about z,
    0.1034 m along it) to 1e-9; ik_full of the flange pose gives back solutions at the flange to 1e-9, and of
    fk's own pose it misses the flange pose by the offset."""
    peer("frankik")
    import frankik

    kin = _kin("panda")
    c = math.cos(math.pi / 4)
    hand = np.array([[c, c, 0, 0], [-c, c, 0, 0], [0, 0, 1, 0.1034], [0, 0, 0, 1]])
    rng = np.random.default_rng(4)
    for q in kin.robot.random_q(rng, 10):
        p, R = kin.fk(q)
        F = np.eye(4)
        F[:3, :3], F[:3, 3] = R, p
        assert np.abs(frankik.fk(q) - F @ hand).max() <= 1e-9
        rows = [r for r in frankik.ik_full(F, q, float(q[6]), False) if np.all(np.isfinite(r))]
        assert rows and min(fk_err(kin, Pose(p, R), r) for r in rows) <= 1e-9
        off = [r for r in frankik.ik_full(frankik.fk(q), q, float(q[6]), False) if np.all(np.isfinite(r))]
        assert all(fk_err(kin, Pose(p, R), r) > 0.05 for r in off)


def test_pyroki_fk_of_the_urdf_is_mujocos_in_float32():
    """PyRoki's forward_kinematics of the shipped URDF at the link ee equals MuJoCo's FK to float32's
    resolution (1e-6 m and 1e-6 rad), in PyRoki's joint order as the adapter maps it."""
    s = peer("pyroki")
    import jaxlie

    for name in ARMS:
        kin = _kin(name)
        m = s.model_for(kin)
        idx = m.robot.links.names.index("ee")
        rng = np.random.default_rng(5)
        for q in kin.robot.random_q(rng, 5):
            T = jaxlie.SE3(np.asarray(m.robot.forward_kinematics(m.to_pyroki(q)))[idx])
            p, R = kin.fk(q)
            assert np.abs(np.asarray(T.translation()) - p).max() <= 1e-6
            assert robots.rotation_angle(np.asarray(T.rotation().as_matrix()) @ R.T) <= 1e-6


# --- which robots each adapter takes -------------------------------------------------------------


def test_closed_form_peers_refuse_what_they_cannot_decompose_with_the_reason(tmp_path):
    """A slide (ur5e-rail), too few joints (planar2), a 6R arm with no closed-form family (the UR5e with its
    elbow axis tilted and its last two axes apart): not supported, saying why; frankik takes the Panda alone."""
    eaik, ikgeo, frank = peer("eaik"), peer("ik-geo"), peer("frankik")
    rail = _kin("ur5e-rail")
    assert eaik.supports(rail) == (False, "EAIK cannot take ur5e-rail: every joint must be a hinge; ur5e-rail has a "
                                          "slide (carriage)")
    assert ikgeo.supports(rail)[0] is False and "slide" in ikgeo.supports(rail)[1]
    planar = _kin("planar2")
    assert eaik.supports(planar) == (False, "EAIK's adapter takes 6-joint arms and 7-joint arms with one joint held; "
                                            "planar2 has 2 joints")
    text = (ROOT / "robots" / "models" / "ur5e.xml").read_text()
    edits = (('<body name="forearm_link" pos="-0.425 0 0"', '<body name="forearm_link" pos="-0.425 0 0" euler="0.1 0 0"'),
             ('<body name="wrist_3_link" pos="0 0 0.0997"', '<body name="wrist_3_link" pos="0.01 0 0.0997"'))
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "skewed.xml"
    path.write_text(text)
    skewed = robots.load(path).kinematics()
    assert ikgeo.supports(skewed) == (False, "IK-Geo has no closed-form solver for skewed: it needs a spherical wrist "
                                             "(axes 4, 5, 6 meeting) or axes 2, 3, 4 parallel, in one direction along "
                                             "the chain or the other")
    assert eaik.supports(skewed) == (False, "EAIK does not decompose skewed: 6R-Unknown Kinematic Class")
    apart = (ROOT / "robots" / "models" / "ur5e.xml").read_text().replace(*edits[1])
    path.write_text(apart)  # the wrist axes apart alone: still three parallel axes, IK-Geo's three_parallel
    assert ikgeo.plan_for(robots.load(path).kinematics())[0].family == "three_parallel"
    for name in ("ur5e", "panda", "iiwa7", "gen3"):
        assert eaik.supports(_kin(name)) == (True, "") and ikgeo.supports(_kin(name)) == (True, "")
    assert solvers.make("eaik", fixed_joint=3).supports(_kin("ur5e")) == (
        False, "fixed_joint=3 applies to 7-joint arms; ur5e has 6 joints, none held")
    assert frank.supports(_kin("panda")) == (True, "")
    assert frank.supports(_kin("ur5e")) == (False, "frankik solves the Franka Panda only; ur5e has 6 joints")
    ok, why = frank.supports(_kin("iiwa7"))
    assert not ok and why.startswith("frankik solves the Franka Panda's flange pose; ik_full of iiwa7's ee pose")


def test_closed_form_peers_on_a_users_urdf(tmp_path):
    """A user's URDF (the UR5e's, copied to a file of another name): EAIK and IK-Geo build their models from
    its chain and return every solution, each exact to 1e-9 by MuJoCo FK, the true one among them."""
    eaik, ikgeo = peer("eaik"), peer("ik-geo")
    from robots.urdf import urdf_path

    path = tmp_path / "myarm.urdf"
    path.write_text(urdf_path(robots.load("ur5e")).read_text())
    kin = robots.load(path, ee_site="ee").kinematics()
    rng = np.random.default_rng(6)
    for _ in range(20):
        q = kin.robot.random_q(rng)
        target = Pose(*kin.fk(q))
        for s in (eaik, ikgeo):
            res = s.solve(kin, target, kin.robot.random_q(rng))
            assert res.status == "converged" and len(res.solutions) >= 2
            assert max(fk_err(kin, target, x) for x in res.solutions) <= 1e-9
            assert gap(kin, res.solutions, q).min() <= MATCH


@pytest.mark.parametrize("name", ["panda", "iiwa7", "gen3"])
def test_seven_joint_arms_hold_one_joint_at_the_starts_value(name):
    """On a 7-joint arm every solution keeps the held joint (7 on the Panda and iiwa, 3 on the Gen3) at the
    start's value, reaches the target to 1e-9, lies within the limits, and the target's q is among them
    when the start holds its value; fixed_joint and fixed_value choose another."""
    for lib in ("eaik", "ik-geo"):
        s = peer(lib)
        kin = _kin(name)
        j = {"panda": 6, "iiwa7": 6, "gen3": 2}[name]
        assert s.solution_family(kin) == ("joint", j)
        rng = np.random.default_rng(7)
        found = 0
        for _ in range(30):
            q = kin.robot.random_q(rng)
            q0 = kin.robot.random_q(rng)
            q0[j] = q[j]
            target = Pose(*kin.fk(q))
            res = s.solve(kin, target, q0)
            assert res.status == "converged", res.message
            S = res.solutions
            assert np.all(S[:, j] == q[j])
            assert max(fk_err(kin, target, x) for x in S) <= 1e-9
            assert all(kin.within_limits(x, tol=0.0) for x in S)
            found += gap(kin, S, q).min() <= MATCH
        assert found == 30
        k = {"panda": None, "iiwa7": 2, "gen3": 0}[name]  # another joint the library can hold, at a given value
        if k is None:  # the Panda with joint 1 held: no decomposition
            ok, why = solvers.make(lib, fixed_joint=1).supports(kin)
            assert not ok and "joint 1 held" in why, why
            continue
        other = solvers.make(lib, fixed_joint=k + 1, fixed_value=0.25)
        assert other.solution_family(kin) == ("joint", k)
        q = kin.robot.random_q(rng)
        q[k] = 0.25
        res = other.solve(kin, Pose(*kin.fk(q)), kin.robot.random_q(rng))
        assert res.status == "converged" and np.all(res.solutions[:, k] == 0.25)
        assert gap(kin, res.solutions, q).min() <= MATCH


# --- the cross-validation: analytic against EAIK and IK-Geo --------------------------------------


def _cross_targets(name: str):
    kin = _kin(name)
    rng = np.random.default_rng({"ur5e": 11, "panda": 12, "iiwa7": 13}[name])
    return kin, [(kin.robot.random_q(rng), kin.robot.random_q(rng)) for _ in range(CROSS_N)]


@pytest.mark.slow
@pytest.mark.parametrize("lib", ["eaik", "ik-geo"])
@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_analytic_equals_the_library_solution_set(lib, name):
    """On 1,000 random targets, ikbench's analytic and the library give the same solution set, matched both
    ways to 1e-6 rad: on the UR5e every solution of the pose, on the Panda those at the target's q7 (the
    start given that q7, the library holding joint 7 at it)."""
    s = peer(lib)
    kin, cases = _cross_targets(name)
    an = solvers.make("analytic")
    total = 0
    for q, q0 in cases:
        if name == "panda":
            q0[6] = q[6]
        target = Pose(*kin.fk(q))
        mine = an.solutions(kin, target, q0)
        theirs = s.solve(kin, target, q0).solutions
        assert same_set(kin, mine, theirs), (q.tolist(), mine, theirs)
        total += len(mine)
    assert total >= (6 if name == "ur5e" else 2.5) * CROSS_N


@pytest.mark.slow
@pytest.mark.parametrize("lib", ["eaik", "ik-geo"])
@pytest.mark.slow
def test_analytic_at_an_arm_angle_agrees_with_the_library_at_q7_on_the_iiwa(lib):
    """The iiwa's analytic family is the arm angle; the library's is q7 held. On 1,000 random targets, both
    ways: every analytic solution at the target's arm angle is among the library's at that solution's q7, and
    every solution of the library's at the target's q7 is among analytic's at that solution's arm angle."""
    s = peer(lib)
    kin, cases = _cross_targets("iiwa7")
    assert s.solution_family(kin) == ("joint", 6)
    checked = 0
    for q, q0 in cases:
        target = Pose(*kin.fk(q))
        mine = solvers.make("analytic", psi=arm_angle(kin, q)).solutions(kin, target, q0)
        assert gap(kin, mine, q).min() <= MATCH
        for a in mine:
            start = q0.copy()
            start[6] = a[6]
            theirs = s.solve(kin, target, start).solutions
            assert gap(kin, theirs, a).min() <= MATCH, (q.tolist(), a.tolist())
        q0[6] = q[6]
        for b in s.solve(kin, target, q0).solutions:
            back = solvers.make("analytic", psi=arm_angle(kin, b)).solutions(kin, target, q0)
            assert len(back) and gap(kin, back, b).min() <= MATCH, (q.tolist(), b.tolist())
            checked += 1
    assert checked >= 3 * CROSS_N


# --- frankik's measured defects ------------------------------------------------------------------


def test_frankik_misses_the_second_elbow_root():
    """At the target's q7 frankik returns a subset of the closed form's solutions, all exact, and never one on
    the second root of q4 (branch bit 1, harness/task/branches.py): over 300 targets the solutions it misses
    are exactly those, more than a tenth of the solutions inside the limits (the rest lie outside q4's range)."""
    from harness.task.branches import BranchOracle

    s = peer("frankik")
    kin = _kin("panda")
    oracle = BranchOracle(kin.robot, kin)
    rng = np.random.default_rng(14)
    missing = total = 0
    for _ in range(300):
        q = kin.robot.random_q(rng)
        q0 = kin.robot.random_q(rng)
        q0[6] = q[6]
        target = Pose(*kin.fk(q))
        truth, labels = oracle.solutions(target, q0, float(q[6]))
        theirs = s.solve(kin, target, q0).solutions
        assert all(gap(kin, truth, b).min() <= MATCH for b in theirs)
        for a, label in zip(truth, labels):
            found = len(theirs) and gap(kin, theirs, a).min() <= MATCH
            assert found == (label & 2 == 0), (q.tolist(), label)
            missing += not found
        total += len(truth)
    assert missing > 0.1 * total, (missing, total)


def test_frankik_near_q2_zero_returns_q2_zero_and_misses_the_pose():
    """For |q2| of 1e-3 (below about 4.5e-3) frankik returns q2 = 0 exactly for the solutions near the
    shoulder singularity, each missing the target by more than the strict 1e-5 m (by 0.1-0.7 mm here),
    where the closed form's solutions reach it to 1e-9; the solution-set metric counts them as wrong."""
    from harness.task.check import Checker
    from harness.task.solution_sets import SolutionTruth, solution_metrics

    s = peer("frankik")
    robot = robots.load("panda")
    kin = robot.kinematics()
    checker = Checker(robot)
    truth = SolutionTruth(robot, checker.kin)
    rng = np.random.default_rng(15)
    cases = 0
    for _ in range(20):
        q = kin.robot.random_q(rng)
        q[1] = 1e-3
        target = Pose(*kin.fk(q))
        q0 = q + rng.normal(scale=0.05, size=7)
        q0[6] = q[6]
        res = s.solve(kin, target, q0, tol_pos=1e-5, tol_rot=1e-4)
        assert not any(0.0 < abs(x[1]) < 4.5e-3 for x in res.solutions)
        mine = solvers.make("analytic").solutions(kin, target, q0)
        assert max(fk_err(kin, target, x) for x in mine) <= 1e-9
        zero = [x for x in res.solutions if x[1] == 0.0]  # (inside the limits: the others are dropped)
        if not zero:
            continue
        cases += 1
        assert min(fk_err(kin, target, x) for x in zero) > 1e-5
        m = solution_metrics(truth, checker, target, res, ("joint", 6), 1e-5, 1e-4)
        assert m["wrong"] >= len(zero) and m["missing"] >= 1
    assert cases >= 15


# --- TRAC-IK ---------------------------------------------------------------------------------------


def test_tracik_auto_epsilon_meets_the_strict_tolerance_and_its_default_does_not():
    """epsilon="auto" is min(tol_pos, tol_rot) / sqrt(3): every answer TRAC-IK accepts on 150 targets per arm
    is within the strict 1e-5 m / 1e-4 rad by MuJoCo FK. With TRAC-IK's own 1e-5 (a bound per component)
    some accepted answers miss 1e-5 m. Apart from the pose, TRAC-IK sometimes returns a joint a whole turn
    outside its limits (its normalisation moves a value just below a lower limit up by 2 pi, even where
    the range is shorter than a turn): such answers lie a whole turn from a configuration inside the limits,
    and the harness counts them as failures."""
    from harness.task import suites
    from solvers.peers.tracik_ik import auto_epsilon

    assert auto_epsilon(1e-5, 1e-4) == pytest.approx(1e-5 / math.sqrt(3))
    # a generous timeout on both: the counts below are of accepted answers, which a loaded machine must
    # not thin out by starving TRAC-IK's threads of the default 5 ms
    auto, default = peer("trac-ik", timeout=0.05), solvers.make("trac-ik", epsilon=1e-5, timeout=0.05)
    misses = {"auto": 0, "default": 0}
    accepted = {"auto": 0, "default": 0}
    for name in ARMS:
        robot = robots.load(name)
        kin = robot.kinematics()
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        for t in suites.make("reachable", robot, 150, seed=0):
            for key, s in (("auto", auto), ("default", default)):
                res = s.solve(kin, t.target, t.q0, tol_pos=1e-5, tol_rot=1e-4, seed=t.seed)
                if "no solution" in res.message:
                    continue
                accepted[key] += 1
                misses[key] += not (res.pos_err <= 1e-5 and res.rot_err <= 1e-4)
                if not kin.within_limits(res.q, tol=1e-9):
                    over = np.ceil(np.maximum(res.q - hi - 1e-9, 0.0) / (2 * math.pi))
                    under = np.ceil(np.maximum(lo - 1e-9 - res.q, 0.0) / (2 * math.pi))
                    turned = res.q + 2 * math.pi * (under - over)
                    assert kin.within_limits(turned, tol=1e-9), (name, t.index, res.q.tolist())
    assert accepted["auto"] >= 400 and misses["auto"] == 0, (accepted, misses)
    assert accepted["default"] >= 400 and misses["default"] >= 1, (accepted, misses)


def test_tracik_keeps_answers_within_the_exact_limits():
    """TRAC-IK reads URDF limits into floats (2.8973 becomes 2.8973000049...); the adapter passes the robot's
    limits as doubles, so answers on a limit are within it to 1e-9. 100 Panda targets with a joint on a
    limit, started there (a generous timeout: the property is the limits, and a loaded machine can starve
    TRAC-IK's threads of the default 5 ms)."""
    s = peer("trac-ik", timeout=0.1)
    kin = _kin("panda")
    lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
    rng = np.random.default_rng(16)
    on_limit = 0
    for _ in range(100):
        q = kin.robot.random_q(rng)
        j = int(rng.integers(7))
        q[j] = hi[j] if rng.random() < 0.5 else lo[j]
        res = s.solve(kin, Pose(*kin.fk(q)), q, seed=0)
        assert res.success
        assert kin.within_limits(res.q, tol=1e-9)
        on_limit += bool(np.any(np.isclose(res.q, lo, atol=1e-12) | np.isclose(res.q, hi, atol=1e-12)))
    assert on_limit >= 50


def test_tracik_failure_reports_no_answer_and_says_so():
    """TRAC-IK gives no configuration when it fails (its binding leaves it unset) and keeps no iterate: the
    adapter reports no answer (answered False, errors NaN; q is the start only as a placeholder), status
    max_iters, one iteration, and the message says so."""
    s = peer("trac-ik", timeout=0.002)
    kin = _kin("panda")
    q0 = kin.home
    res = s.solve(kin, Pose(np.array([3.0, 0.0, 0.5]), np.eye(3)), q0, seed=1)
    np.testing.assert_array_equal(res.q, q0)
    assert (res.status, res.iterations, res.success, res.answered) == ("max_iters", 1, False, False)
    assert np.isnan(res.pos_err) and np.isnan(res.rot_err)
    assert res.message == "TRAC-IK found no solution within its 0.002 s timeout; it returns no configuration then"


def test_tracik_solve_types_and_parameters():
    """Every solve type solves reachable targets near the start; a bad solve type or timeout is refused
    naming the valid values."""
    from robots.errors import InputError

    kin = _kin("ur5e")
    rng = np.random.default_rng(17)
    q = kin.robot.random_q(rng)
    target = Pose(*kin.fk(q))
    for kind in ("Speed", "Distance", "Manip1", "Manip2"):
        # a generous timeout: Distance and the Manip modes use the whole of it, and a loaded machine
        # must not turn a solve into a failure
        res = peer("trac-ik", solve_type=kind, timeout=0.05).solve(kin, target, q + 0.05, seed=0)
        assert res.success, (kind, res.message)
    with pytest.raises(InputError, match="solve_type='Fast' is invalid; valid: Speed or Distance or Manip1 or Manip2"):
        solvers.make("trac-ik", solve_type="Fast")
    with pytest.raises(InputError, match="timeout=0 is invalid; valid: > 0"):
        solvers.make("trac-ik", timeout=0)


# --- PyRoki ----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_pyroki_compiles_outside_the_timed_call_and_batches():
    """warm() compiles once (seconds) and then returns 0; the timed call after it is far shorter than the
    compile; solve_batch (vmapped, compiled for its batch size by warm) gives the point solves' answers
    within float32's rounding and the same verdicts."""
    from harness.run.timing import timed
    from harness.task import suites

    s = peer("pyroki")
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    first = s.warm(kin, 50)
    assert first > 0.2 and s.warm(kin, 50) == 0.0
    assert s.compile_s[("ur5e", 50, None)] == first
    trials = suites.make("reachable", robot, 8, seed=0)
    call, finish = s.prepare(kin, trials[0].target, trials[0].q0, max_iters=50)
    _, err, dt = timed(call, 10**10)
    assert not err and dt < first / 5
    singles = [s.solve(kin, t.target, t.q0, max_iters=50) for t in trials]
    P = np.array([t.target.p for t in trials])
    R = np.array([t.target.R for t in trials])
    batch = s.solve_batch(kin, (P, R), np.array([t.q0 for t in trials]), max_iters=50)
    assert s.compile_s[("ur5e", 50, 8)] > 0
    assert len(batch) == 8 and batch.time_s > 0
    for b, one in zip(batch, singles):
        assert b.success == one.success
        assert np.abs(b.q - one.q).max() <= 1e-4


# --- the solution-set columns --------------------------------------------------------------------


def test_solution_metrics_count_wrong_and_missing():
    """solutions, wrong and missing against the closed form: none wrong or missing for analytic's own set on
    the UR5e; a dropped solution is missing; a perturbed one is wrong and missing; a full-turn joint moved
    by 2 pi within the limits is still the same solution."""
    from harness.task.check import Checker
    from harness.task.solution_sets import SolutionTruth, solution_metrics
    from solvers.base import IKResult

    robot = robots.load("ur5e")
    kin = robot.kinematics()
    checker = Checker(robot)
    truth = SolutionTruth(robot, checker.kin)
    rng = np.random.default_rng(18)
    q = robot.random_q(rng)
    target = Pose(*kin.fk(q))
    res = solvers.make("analytic").solve(kin, target, robot.home)
    S = res.solutions
    assert len(S) >= 4

    def metrics(sols):
        r = IKResult(q=sols[0], success=True, iterations=1, pos_err=0.0, rot_err=0.0, status="converged",
                     solutions=sols)
        return solution_metrics(truth, checker, target, r, ("pose",), 1e-5, 1e-4)

    assert metrics(S) == {"solutions": len(S), "wrong": 0, "missing": 0}
    assert metrics(S[:-1]) == {"solutions": len(S) - 1, "wrong": 0, "missing": 1}
    bad = S.copy()
    bad[1, 2] += 1e-3
    assert metrics(bad) == {"solutions": len(S), "wrong": 1, "missing": 1}
    turned = S.copy()
    k = int(np.argmin(np.abs(turned[:, 0])))
    turned[k, 0] += 2 * math.pi if turned[k, 0] < 0 else -2 * math.pi
    assert metrics(turned) == {"solutions": len(S), "wrong": 0, "missing": 0}


def test_run_reports_solution_sets_and_frankiks_missing_root(tmp_path):
    """An `ikbench run` of analytic, eaik and frankik on the Panda (single search): trials.csv has solutions,
    wrong and missing for them and none for dls; summary.csv's missing_rate is 0 for analytic and eaik and
    above 0 for frankik, whose solutions_median is below analytic's."""
    peer("eaik")
    peer("frankik")
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "harness.cli", "run", "--robots", "panda", "--solvers", "analytic,eaik,frankik,dls",
           "--suites", "reachable", "--n", "60", "--protocol", "single", "--workers", "1", "--out", str(out)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    trials = list(csv.DictReader(open(out / "trials.csv", newline="")))
    for r in trials:
        if r["solver"] == "dls":
            assert r["solutions"] == r["wrong"] == r["missing"] == ""
        else:
            assert r["solutions"] != "" and r["wrong"] != "" and r["missing"] != "", r
    summary = {r["solver"]: r for r in csv.DictReader(open(out / "summary.csv", newline=""))}
    assert float(summary["analytic"]["missing_rate"]) == 0.0 and float(summary["eaik"]["missing_rate"]) == 0.0
    assert float(summary["analytic"]["wrong_rate"]) == 0.0
    assert summary["dls"]["missing_rate"] == "" and summary["dls"]["solutions_median"] == ""
    total = {s: sum(int(r["solutions"]) for r in trials if r["solver"] == s) for s in ("analytic", "frankik")}
    missing = sum(int(r["missing"]) for r in trials if r["solver"] == "frankik")
    assert total["frankik"] + missing == total["analytic"] and missing > 0


def test_ikbench_list_shows_the_pip_command_of_a_missing_reference_peer():
    """With pytracik, eaik, ik_geo, frankik and pyroki unimportable, `ikbench list` names each of the five with
    the pip command that installs it."""
    code = ("import sys\n"
            "for m in ('pytracik', 'eaik', 'ik_geo', 'frankik', 'pyroki'):\n"
            "    sys.modules[m] = None\n"
            "from harness.cli import main\n"
            "sys.exit(main(['list']))\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = {line.split()[0]: line for line in p.stdout.splitlines() if line.startswith("  ")}
    for name in ("trac-ik", "eaik", "ik-geo", "frankik"):
        assert "pip install 'ikbench[peers]'" in lines[name], lines[name]
    assert "pip install 'ikbench[pyroki]'" in lines["pyroki"], lines["pyroki"]

