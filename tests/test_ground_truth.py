"""The closed-form ground truth of a run: branch labels, seed_gap and flips (harness/task/branches.py), the
columns they fill in trials.csv, summary.csv and frames.csv, and lm-fast's and restarts' closest option
that they judge. (That every analytic solution reproduces its target by MuJoCo FK is
tests/test_analytic_arms.py's.)"""

from __future__ import annotations

import csv
import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import robots
import solvers
from harness.run import config, loop, protocol
from harness.task import suites
from harness.task.branches import BranchOracle, _wrap, count_flips
from robots import Pose

ARMS = ("ur5e", "panda", "iiwa7", "iiwa14")
ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def _oracle(robot: str) -> BranchOracle:
    return BranchOracle(robots.load(robot))


@functools.cache
def _kin(robot: str):
    return robots.load(robot).kinematics()


def _read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _bits(label: int) -> tuple[int, int, int]:
    return (label >> 2) & 1, (label >> 1) & 1, label & 1


@pytest.mark.parametrize("robot", ARMS)
def test_every_solution_of_a_target_has_its_own_label_and_q_is_on_its_own(robot):
    """For 100 seeded q within the limits: q has a label, the target FK(q)'s solutions (from another start,
    in q's family) carry distinct labels, and the solution that is q carries q's label."""
    o, kin = _oracle(robot), _kin(robot)
    rng = np.random.default_rng(7)
    for i in range(100):
        q, q0 = kin.robot.random_q(rng), kin.robot.random_q(rng)
        b = o.label(q)
        assert b is not None and 0 <= b < 8, i
        S, labels = o.solutions(Pose(*kin.fk(q)), q0, o.family(q))
        assert None not in labels and len(set(labels)) == len(labels), (i, labels)
        d = np.abs(_wrap(S - q)).max(axis=1)  # modulo 2 pi: S holds the turns nearest q0
        j = int(np.argmin(d))
        assert d[j] < 1e-8 and labels[j] == b, i


@pytest.mark.parametrize("robot,signs", [
    ("ur5e", {1: (2, +1), 0: (4, -1)}),               # elbow: sin q3 > 0; wrist: sin q5 < 0
    ("panda", {2: (1, +1)}),                         # shoulder: sin q2 > 0
    ("iiwa7", {2: (1, +1), 1: (3, +1), 0: (5, +1)}),  # shoulder, elbow, wrist: sin q2, q4, q6 > 0
])
def test_labels_are_the_sides_of_the_singularities(robot, signs):
    """A bit of the label is the side of its choice's singularity: on 500 seeded q, where that side is a
    joint's sine (bit -> (joint, sign)), the bit is 1 exactly where sign * sin(q_joint) > 0. So a label
    names the same branch at every target."""
    o, kin = _oracle(robot), _kin(robot)
    Q = kin.robot.random_q(np.random.default_rng(3), 500)
    L = np.array([o.label(q) for q in Q])
    for bit, (joint, sign) in signs.items():
        np.testing.assert_array_equal((L >> bit) & 1, (sign * np.sin(Q[:, joint]) > 0).astype(int))


@pytest.mark.parametrize("robot", ARMS)
def test_labels_do_not_change_under_small_motions_away_from_singularities(robot):
    """q and q + 1e-4 rad noise lie on the same branch (for q away from singularities)."""
    o, kin = _oracle(robot), _kin(robot)
    rng = np.random.default_rng(11)
    lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
    checked = 0
    for q in kin.robot.random_q(rng, 200):
        if kin.manipulability(q) < 1e-2:
            continue
        q2 = np.clip(q + rng.normal(0.0, 1e-4, q.shape), lo, hi)
        assert o.label(q2) == o.label(q)
        checked += 1
    assert checked >= 100


def test_the_oracle_has_the_analytic_solvers_solutions():
    """The harness's solution set of a target is the analytic solver's (same order, same values)."""
    for robot in ARMS:
        kin = _kin(robot)
        rng = np.random.default_rng(5)
        for _ in range(20):
            q, q0 = kin.robot.random_q(rng), kin.robot.random_q(rng)
            target = Pose(*kin.fk(q))
            res = solvers.make("analytic").solve(kin, target, q0)
            S, _ = _oracle(robot).solutions(target, q0)
            if res.solutions is None:
                assert len(S) == 0
            else:
                np.testing.assert_array_equal(S, res.solutions)


def test_seed_gap_of_a_solution_is_its_distance_beyond_the_nearest():
    """seed_gap of each analytic solution s of a target is |s - q0| - |s_0 - q0| (s_0 the nearest); an
    answer within about 1e-7 rad of s has the same gap to 1e-4."""
    for robot in ARMS:
        o, kin = _oracle(robot), _kin(robot)
        rng = np.random.default_rng(9)
        for _ in range(20):
            q, q0 = kin.robot.random_q(rng), kin.robot.random_q(rng)
            target = Pose(*kin.fk(q))
            S, _ = o.solutions(target, q0, o.family(q))
            d = np.linalg.norm(S - q0, axis=1)
            for s, ds in zip(S, d):
                assert abs(o.nearest_gap(target, s, q0) - (ds - d[0])) <= 1e-9
            near = np.clip(S[-1] + rng.normal(0.0, 1e-7, q.shape), kin.joint_limits[:, 0], kin.joint_limits[:, 1])
            assert abs(o.nearest_gap(target, near, q0) - (d[-1] - d[0])) <= 1e-4


def test_count_flips_counts_changes_between_labelled_frames():
    """A change between consecutive labelled frames is a flip; unlabelled frames are skipped, not flips."""
    assert count_flips([]) == 0
    assert count_flips([None, None]) == 0
    assert count_flips([3, 3, 3]) == 0
    assert count_flips([0, 0, 4, None, 4, 5]) == 2
    assert count_flips([1, None, 2]) == 1


def test_no_closed_form_no_oracle():
    """planar3 and the gen3 have no closed form here: the oracle says so and why."""
    for name in ("planar3", "gen3"):
        o = BranchOracle(robots.load(name))
        assert not o.applies and o.why == f"no closed form for {name}"


RUN_SOLVERS = ("analytic", "analytic+lm", "lm-fast", "lm-fast(closest=true)", "dls")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A real run: the three arms with a closed form and planar3 (without one), 30 reachable targets; the
    success rule without collisions, since the closed form's nearest solution may be in collision."""
    out = tmp_path_factory.mktemp("gt") / "run"
    cfg = config.RunConfig(robots=ARMS + ("planar3",), solvers=RUN_SOLVERS, suites=("reachable",), n=30, seed=0,
                           workers=2, allow_collisions=True)
    loop.run(cfg, out, progress=False)
    return _read(out / "trials.csv"), _read(out / "summary.csv")


def _gaps(rows, robot, solver) -> dict[int, float]:
    return {int(r["trial"]): float(r["seed_gap"]) for r in rows
            if r["robot"] == robot and r["solver"] == solver and r["seed_gap"] != ""}


def test_run_fills_branch_and_seed_gap_for_successes_on_arms_with_a_closed_form(run):
    """Every success on ur5e, panda and iiwa7 has a branch 0..7 and (but for targets with no solution at
    the answer's q7 or arm angle) a seed_gap; failures and planar3 have neither."""
    rows, _ = run
    with_gap = 0
    for r in rows:
        if r["success"] != "1" or r["robot"] == "planar3":
            assert r["branch"] == "" and r["seed_gap"] == "", r
            continue
        assert r["branch"] in {str(b) for b in range(8)}, r
        with_gap += r["seed_gap"] != ""
    succ = sum(r["success"] == "1" and r["robot"] != "planar3" for r in rows)
    assert succ >= 0.9 * 30 * len(ARMS) * len(RUN_SOLVERS) and with_gap >= 0.97 * succ


def test_seed_gap_is_zero_for_analytic_and_never_negative(run):
    """analytic returns the solution nearest its start: seed_gap 0 on every trial its first search
    solved (every UR5e target, most iiwa7 ones); every other solver's seed_gap is >= 0 (the solve's
    own error does not enter)."""
    rows, _ = run
    first = {robot: 0 for robot in ARMS}
    for r in rows:
        if r["seed_gap"] == "":
            continue
        g = float(r["seed_gap"])
        assert g >= -1e-9, r
        if r["solver"] == "analytic" and r["searches"] == "1":
            assert g <= 1e-9, r
            first[r["robot"]] += 1
    # the Panda at its start's q7 often has no solution within the limits, and a later search's start
    # gives another q7, whose solutions the trial's start is not the nearest start of
    assert first["ur5e"] == 30 and first["iiwa7"] >= 25 and first["panda"] >= 5, first


def test_closest_lands_nearer_the_start(run):
    """The numerical lm-fast with closest=true: on the UR5e (no family) a seed_gap at most lm-fast's on every
    target; on every arm 0 on most targets and a median at most lm-fast's."""
    rows, _ = run
    for robot in ARMS:
        base = _gaps(rows, robot, "lm-fast")
        near = _gaps(rows, robot, "lm-fast(closest=true)")
        both = sorted(set(base) & set(near))
        assert len(both) >= 25
        if robot == "ur5e":
            assert all(near[t] <= base[t] + 1e-9 for t in both)
            assert np.median([base[t] for t in both]) > 0.1  # the first success is often not the nearest
        assert np.mean([near[t] <= 1e-6 for t in both]) >= 0.6, robot
        assert np.median([near[t] for t in both]) <= np.median([base[t] for t in both]) + 1e-12


def test_closed_form_start_lands_on_the_nearest_solution(run):
    """analytic+lm's start, the closed form's solution nearest q0, is polished and returned: on the UR5e
    (every target has its solutions within the limits) a seed_gap of 0 on every target."""
    rows, _ = run
    gaps = _gaps(rows, "ur5e", "analytic+lm")
    assert len(gaps) == 30
    assert max(gaps.values()) <= 1e-6


def test_summary_counts_the_distinct_branches(run):
    """summary.csv branches = the distinct branch values of the group's trials; empty without a closed form."""
    rows, summary = run
    for s in summary:
        got = {r["branch"] for r in rows if (r["robot"], r["solver"], r["suite"]) == (s["robot"], s["solver"],
                                                                                        s["suite"]) and r["branch"]}
        assert s["branches"] == (str(len(got)) if got else ""), s
    ur = {s["solver"]: int(s["branches"]) for s in summary if s["robot"] == "ur5e"}
    assert ur["analytic"] >= 4


def test_trajectory_frames_carry_their_branch(tmp_path):
    """frames.csv has a branch per passing frame on the UR5e (the path's flips counted from them) and an
    empty one on planar3; the trajectory rows' branch and seed_gap stay empty (a pose passes without the
    collision part of the rule here)."""
    out = tmp_path / "traj"
    loop.run(config.RunConfig(robots=("ur5e", "planar3"), solvers=("lm-fast",), suites=("trajectory",), n=2, seed=0,
                              workers=1, allow_collisions=True), out, progress=False)
    frames = _read(out / "frames.csv")
    ur = [f for f in frames if f["robot"] == "ur5e"]
    assert ur and all(f["branch"] == "" for f in frames if f["robot"] == "planar3")
    passing = [f for f in ur if float(f["pos_err"]) <= 1e-4 and float(f["rot_err"]) <= 1e-3]
    assert passing and all(f["branch"] in {str(b) for b in range(8)} for f in passing)
    for t in {f["trial"] for f in ur}:
        labels = [int(f["branch"]) if f["branch"] else None for f in ur if f["trial"] == t]
        assert 0 <= count_flips(labels) < len(labels)
    assert all(r["branch"] == "" and r["seed_gap"] == "" for r in _read(out / "trials.csv"))


@pytest.mark.parametrize("name", ["lm-fast", "restarts"])
@pytest.mark.slow
def test_closest_never_lands_farther_than_the_first_success(name):
    """With closest the searches that the default makes are made too (the same seeded starts), so on
    every arm its answer is at least as near q0 as the default's, and both succeed where the default does."""
    for robot in ARMS:
        kin = _kin(robot)
        base = solvers.make(name).for_searches(10, 200)
        near = solvers.make(name, closest=True).for_searches(10, 200)
        cap = 10 * 200
        for i in range(15):
            t = suites.trial("reachable", kin.robot, i, 0)
            S = protocol.starts(kin.robot, t.q0, t.seed, 0, 10)
            a = base.solve(kin, t.target, t.q0, seed=t.seed, max_iters=cap, starts=S)
            b = near.solve(kin, t.target, t.q0, seed=t.seed, max_iters=cap, starts=S)
            if a.success:
                assert b.success and b.status == "converged"
                assert np.linalg.norm(b.q - t.q0) <= np.linalg.norm(a.q - t.q0) + 1e-12, (robot, i)
                pe = np.linalg.norm(kin.fk(b.q)[0] - t.target.p)
                assert pe <= 1e-4 and kin.within_limits(b.q, tol=0.0)


def _closest_answers(backend: str) -> list:
    kin = _kin("ur5e")
    s, cap = solvers.make("lm-fast", closest=True, backend=backend).for_searches(4, 60), 4 * 60
    out = []
    for i in range(3):
        t = suites.trial("reachable", kin.robot, i, 0)
        r = s.solve(kin, t.target, t.q0, seed=t.seed, max_iters=cap, starts=protocol.starts(kin.robot, t.q0, t.seed, 0, 4))
        out.append((r.q.tolist(), r.iterations, r.restarts, r.status))
    return out


def test_closest_compiled_equals_the_interpreted_fallback():
    """closest=true: the compiled kernel, the interpreted twin in process, and IKBENCH_NO_NUMBA=1 in a
    fresh interpreter give the same answers bit for bit."""
    compiled = _closest_answers("auto")
    assert compiled == _closest_answers("python")
    code = ("import json, sys; sys.path.insert(0, 'tests'); import test_ground_truth as g; "
            "print(json.dumps(g._closest_answers('auto')))")
    env = dict(os.environ, IKBENCH_NO_NUMBA="1", PYTHONPATH=str(ROOT))
    got = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    assert json.loads(got.stdout) == json.loads(json.dumps(compiled))


def test_closest_must_be_a_boolean():
    """closest='yes' is refused with the valid values named."""
    with pytest.raises(ValueError, match=r"^solver 'lm-fast': closest='yes' is invalid; valid: True or False$"):
        solvers.make("lm-fast", closest="yes")
    with pytest.raises(ValueError, match=r"^solver 'restarts': closest=1 is invalid; valid: True or False$"):
        solvers.make("restarts", closest=1)
