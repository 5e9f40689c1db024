"""The closed forms of the analytic solver on the UR5e, the Panda (q7 given) and the iiwa (arm angle
given): every solution checked with MuJoCo's FK, the true configuration among them, the count
against a multi-start search, singular and unreachable poses, and the compiled kernels against the
interpreted fallback."""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import robots
import solvers
from robots import Pose, so3_log
from solvers.analytic_iiwa import arm_angle
from solvers.limits import full_turn_hinges

ARMS = ("ur5e", "panda", "iiwa7", "iiwa14")
FK_TOL = 1e-10
ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def _kin(robot: str):
    return robots.load(robot).kinematics()


def _params(robot: str, q) -> dict:
    """The parameters under which q is among the solutions: its q7 or its arm angle."""
    if robot == "panda":
        return {"q7": float(q[6])}
    if robot in ("iiwa7", "iiwa14"):
        return {"psi": arm_angle(_kin(robot), q)}
    return {}


def _fk_errors(kin, target: Pose, q) -> tuple[float, float]:
    p, R = kin.fk(q)
    return float(np.linalg.norm(p - target.p)), float(np.linalg.norm(so3_log(target.R @ R.T)))


def _joint_gap(kin, a, b) -> np.ndarray:
    """|a - b| per joint, modulo 2 pi on the joints whose range spans a full turn."""
    d = np.abs(np.asarray(a) - np.asarray(b))
    turns = full_turn_hinges(kin)
    if turns is not None:
        d[..., turns] = np.abs((d[..., turns] + math.pi) % (2 * math.pi) - math.pi)
    return d


@pytest.mark.parametrize("robot", ARMS)
def test_every_solution_reproduces_the_target_and_the_true_one_is_among_them(robot):
    """200 seeded targets from random q within the limits, solved from another random start with the
    true q7 / arm angle: every solution reaches the target to 1e-10 m and rad by MuJoCo FK, lies
    within the limits, is distinct (modulo 2 pi on full-turn joints), and they come nearest the start
    first with q the first; the true q is among them."""
    kin = _kin(robot)
    rng = np.random.default_rng(2024)
    for i in range(200):
        q_true = kin.robot.random_q(rng)
        q0 = kin.robot.random_q(rng)
        target = Pose(*kin.fk(q_true))
        res = solvers.make("analytic", **_params(robot, q_true)).solve(kin, target, q0)
        assert res.status == "converged", (i, res.message)
        S = res.solutions
        assert S.ndim == 2 and S.shape[1] == kin.dof and 1 <= len(S) <= 8
        np.testing.assert_array_equal(res.q, S[0])
        for s in S:
            pe, re = _fk_errors(kin, target, s)
            assert pe <= FK_TOL and re <= FK_TOL, (i, pe, re)
            assert kin.within_limits(s, tol=0.0)
        dist = np.sum((S - q0) ** 2, axis=1)
        assert np.all(np.diff(dist) >= 0)
        for a in range(len(S)):
            for b in range(a):
                assert np.max(_joint_gap(kin, S[a], S[b])) > 1e-9
        assert np.min(np.max(_joint_gap(kin, S, q_true), axis=1)) < 1e-8, (i, q_true, S)


def test_full_turn_joints_come_in_the_representative_nearest_the_start():
    """UR5e: every +-2 pi joint of a solution lies within pi of the start (a start in [-1, 1], so
    that window is within the limits); without limits, a start shifted by 2 pi on the base joint
    shifts every solution's base joint by 2 pi."""
    kin = _kin("ur5e")
    rng = np.random.default_rng(7)
    turns = np.flatnonzero(np.diff(kin.joint_limits, axis=1)[:, 0] > 2 * math.pi + 1.0)  # the +-2 pi joints
    for _ in range(20):
        target = Pose(*kin.fk(kin.robot.random_q(rng)))
        q0 = rng.uniform(-1.0, 1.0, 6)
        a = solvers.make("analytic").solve(kin, target, q0).solutions
        assert np.all(np.abs(a[:, turns] - q0[turns]) <= math.pi + 1e-12)
        free = solvers.make("analytic", limits="ignore")
        a = free.solve(kin, target, q0).solutions
        q0s = q0.copy()
        q0s[0] += 2 * math.pi
        b = free.solve(kin, target, q0s).solutions
        np.testing.assert_allclose(b[:, 0], a[:, 0] + 2 * math.pi, atol=1e-12)
        np.testing.assert_allclose(b[:, 1:], a[:, 1:], atol=1e-12)


def _locked_panda(tmp_path: Path, q7: float):
    """The Panda with joint 7's range shrunk to q7 (to 1e-9 rad): a multi-start search on it keeps q7."""
    text = (ROOT / "robots" / "models" / "panda.xml").read_text()
    old = 'joint name="joint7" range="-2.8973 2.8973"'
    assert old in text
    text = text.replace(old, f'joint name="joint7" range="{q7 - 1e-9!r} {q7 + 1e-9!r}"')
    path = tmp_path / "panda_locked.xml"
    path.write_text(text)
    return robots.load(path).kinematics()


def _clusters(kin, Q, tol=1e-4) -> list[np.ndarray]:
    reps: list[np.ndarray] = []
    for q in Q:
        if not any(np.max(_joint_gap(kin, q, r)) < tol for r in reps):
            reps.append(q)
    return reps


@pytest.mark.parametrize("robot,seed", [("ur5e", 11), ("ur5e", 12), ("panda", 13), ("panda", 14)])
def test_solution_count_agrees_with_a_multi_start_search(robot, seed, tmp_path):
    """lm-fast from 300 random starts (no restarts, 1e-10 tolerances), its converged answers clustered
    (modulo 2 pi on full-turn joints): the same distinct solutions as the closed form. The Panda's q7
    is held by a model whose joint-7 range is the target's q7."""
    kin = _kin(robot)
    rng = np.random.default_rng(seed)
    q_true = kin.robot.random_q(rng)
    target = Pose(*kin.fk(q_true))
    closed = solvers.make("analytic", **_params(robot, q_true)).solve(kin, target, kin.home).solutions
    search_kin = _locked_panda(tmp_path, float(q_true[6])) if robot == "panda" else kin
    lm = solvers.make("lm-fast", restarts=0)
    found = []
    for k in range(300):
        res = lm.solve(search_kin, target, search_kin.robot.random_q(rng), 1e-10, 1e-10, 100, seed=k, record=False)
        if res.success and kin.within_limits(res.q):
            found.append(res.q)
    reps = _clusters(kin, found)
    assert len(reps) == len(closed), (len(reps), len(closed))
    for r in reps:
        assert np.min(np.max(_joint_gap(kin, closed, r), axis=1)) < 1e-5


def test_iiwa_solutions_keep_the_arm_angle_and_the_default_is_the_starts():
    """Every iiwa solution at psi has arm angle psi; without psi, the start's arm angle is used; the
    Panda without q7 keeps the start's q7."""
    kin = _kin("iiwa7")
    rng = np.random.default_rng(5)
    for _ in range(30):
        target = Pose(*kin.fk(kin.robot.random_q(rng)))
        psi = float(rng.uniform(-math.pi, math.pi))
        for s in solvers.make("analytic", psi=psi, limits="ignore").solve(kin, target, kin.home).solutions:
            assert abs(math.remainder(arm_angle(kin, s) - psi, 2 * math.pi)) < 1e-9
        q0 = kin.robot.random_q(rng)
        res = solvers.make("analytic", limits="ignore").solve(kin, target, q0)
        for s in res.solutions:
            assert abs(math.remainder(arm_angle(kin, s) - arm_angle(kin, q0), 2 * math.pi)) < 1e-9
    pk = _kin("panda")
    target = Pose(*pk.fk(pk.robot.random_q(rng)))
    q0 = pk.home.copy()
    q0[6] = 0.3
    res = solvers.make("analytic", limits="ignore").solve(pk, target, q0)
    assert res.solutions is not None and np.allclose(res.solutions[:, 6], 0.3, atol=1e-12)


def test_sweeps_return_the_family_of_solutions():
    """q7_samples / psi_samples: every member reaches the target, q7 takes the sampled values; a
    target made with q7 at a sampled value has its configuration in the family."""
    kin = _kin("panda")
    lo, hi = kin.joint_limits[6]
    rng = np.random.default_rng(9)
    for _ in range(10):
        q_true = kin.robot.random_q(rng)
        q_true[6] = lo + (hi - lo) * 3 / 8  # the 4th of 9 samples
        target = Pose(*kin.fk(q_true))
        res = solvers.make("analytic", q7_samples=9).solve(kin, target, kin.home)
        assert res.success and len(res.solutions) >= 1
        samples = np.linspace(lo, hi, 9)
        for s in res.solutions:
            assert np.min(np.abs(samples - s[6])) < 1e-12
            pe, re = _fk_errors(kin, target, s)
            assert pe <= FK_TOL and re <= FK_TOL
        assert np.min(np.max(np.abs(res.solutions - q_true), axis=1)) < 1e-8
    ik = _kin("iiwa7")
    target = Pose(*ik.fk(ik.robot.random_q(rng)))
    res = solvers.make("analytic", psi_samples=12).solve(ik, target, ik.home)
    assert res.success and len(res.solutions) > 8
    for s in res.solutions:
        pe, re = _fk_errors(ik, target, s)
        assert pe <= FK_TOL and re <= FK_TOL


@pytest.mark.parametrize("robot", ARMS)
def test_unreachable_targets_are_unreachable_and_finite(robot):
    """Targets beyond the reach: status 'unreachable', 'target out of reach' in the message, no
    solutions, and no answer of its own (answered False: q the start as a placeholder, errors NaN)."""
    kin = _kin(robot)
    for p in ([10.0, 3.0, 2.0], [0.0, 0.0, 2.5], [-1.5, 0.2, 0.1]):
        res = solvers.make("analytic").solve(kin, Pose(p), kin.home)
        assert res.status == "unreachable" and not res.success
        assert res.message.startswith("target out of reach")
        assert res.solutions is None
        np.testing.assert_array_equal(res.q, kin.home)
        assert not res.answered and math.isnan(res.pos_err) and math.isnan(res.rot_err)


def test_solutions_only_outside_the_limits_say_so():
    """An iiwa pose that needs |q4| = 2.5 (beyond 2.09): 8 solutions without limits, none kept."""
    kin = _kin("iiwa7")
    q = np.array([0.3, 0.5, -0.2, 2.5, 0.4, 0.6, 0.1])
    target = Pose(*kin.fk(q))
    psi = arm_angle(kin, q)
    free = solvers.make("analytic", psi=psi, limits="ignore").solve(kin, target, kin.home)
    assert free.success and len(free.solutions) == 8
    res = solvers.make("analytic", psi=psi).solve(kin, target, kin.home)
    assert res.status == "unreachable"
    assert res.message == f"8 solution(s) at arm angle {psi:.6g} rad, none within the joint limits"
    assert kin.within_limits(res.q)


def test_panda_target_out_of_reach_at_this_q7_only():
    """A Panda pose reachable with its own q7 but not with the start's names the q7 tried."""
    kin = _kin("panda")
    rng = np.random.default_rng(3)
    misses = 0
    for _ in range(40):
        target = Pose(*kin.fk(kin.robot.random_q(rng)))
        res = solvers.make("analytic").solve(kin, target, kin.home)
        if not res.success:
            assert res.status == "unreachable"
            assert " with q7 = 0.785398 rad" in res.message
            misses += 1
    assert misses > 0


SINGULAR = [
    ("ur5e", {4: 0.0}),  # wrist: joints 4 and 6 parallel
    ("ur5e", {2: 0.0}),  # elbow stretched
    ("ur5e", {2: 0.0, 4: 0.0}),
    ("panda", {1: 0.0}),  # shoulder: joints 1 and 3 in line
    ("iiwa7", {1: 0.0}),  # shoulder
    ("iiwa7", {5: 0.0}),  # wrist: joints 5 and 7 in line
    ("iiwa7", {3: 0.0}),  # elbow stretched
]


@pytest.mark.parametrize("robot,fixed", SINGULAR)
def test_singular_configurations_give_valid_finite_solutions(robot, fixed):
    """Targets made at singular configurations: never NaN; a converged solve's solutions all reach the
    target to 1e-10 (a free joint keeps its start value), any other status is 'singular'."""
    kin = _kin(robot)
    rng = np.random.default_rng(21)
    lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
    for _ in range(10):
        q = kin.robot.random_q(rng)
        for j, v in fixed.items():
            q[j] = min(hi[j], max(lo[j], v))
        target = Pose(*kin.fk(q))
        res = solvers.make("analytic", **_params(robot, q)).solve(kin, target, kin.robot.random_q(rng))
        assert np.all(np.isfinite(res.q)) and math.isfinite(res.pos_err) and math.isfinite(res.rot_err)
        assert res.status in ("converged", "singular"), res.message
        if res.status == "converged":
            for s in res.solutions:
                assert np.all(np.isfinite(s))
                pe, re = _fk_errors(kin, target, s)
                assert pe <= FK_TOL and re <= FK_TOL, (pe, re, res.message)


def test_supports_checks_the_geometry(tmp_path):
    """A model named ur5e whose last two axes do not meet is not supported, with the reason."""
    text = (ROOT / "robots" / "models" / "ur5e.xml").read_text()
    old = '<body name="wrist_3_link" pos="0 0 0.0997"'
    assert old in text
    path = tmp_path / "ur5e.xml"
    path.write_text(text.replace(old, '<body name="wrist_3_link" pos="0.01 0 0.0997"'))
    kin = robots.load(path).kinematics()
    assert solvers.make("analytic").supports(kin) == (False, "ur5e: the axes of joints 5 and 6 do not meet")
    for robot in ARMS:
        assert solvers.make("analytic").supports(_kin(robot)) == (True, "")


def _answers(backend: str, n: int = 15) -> dict:
    out = {}
    for robot in ARMS:
        kin = _kin(robot)
        rng = np.random.default_rng(99)
        rows = []
        for _ in range(n):
            q = kin.robot.random_q(rng)
            res = solvers.make("analytic", backend=backend, **_params(robot, q)).solve(
                kin, Pose(*kin.fk(q)), kin.robot.random_q(rng))
            rows.append([] if res.solutions is None else res.solutions.tolist())
        out[robot] = rows
    return out


def _agree(a: dict, b: dict) -> None:
    for robot in ARMS:
        for ra, rb in zip(a[robot], b[robot]):
            assert len(ra) == len(rb)
            if ra:
                np.testing.assert_allclose(np.array(ra), np.array(rb), rtol=0, atol=1e-12)


def test_interpreted_fallback_agrees_in_process():
    """backend='python' (the kernel file loaded without numba) gives the compiled answers."""
    _agree(_answers("auto"), _answers("python"))


def test_fallback_without_numba_agrees_in_a_subprocess():
    """IKBENCH_NO_NUMBA=1 in a fresh interpreter: the same solutions as the compiled kernels here."""
    code = ("import json, sys; sys.path.insert(0, 'tests'); import test_analytic_arms as t; "
            "import solvers._analytickernel as k; assert k.PURE; print(json.dumps(t._answers('auto', 5)))")
    env = dict(os.environ, IKBENCH_NO_NUMBA="1", PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    _agree(json.loads(p.stdout.strip().splitlines()[-1]), _answers("auto", 5))


@pytest.mark.parametrize("robot", ARMS)
def test_solutions_call_returns_solves_solutions_as_one_array(robot):
    """``solutions(kin, target, q0)`` is the (k, dof) array ``solve`` puts in ``result.solutions``, bit for bit,
    under the same parameters (sweeps and limits="ignore" included), with q0 left as it was; an unreachable
    target gives (0, dof), and a q0 that is not finite one InputError."""
    kin = _kin(robot)
    rng = np.random.default_rng(5)
    params = [{}, {"limits": "ignore"}] + ([{"q7_samples": 4}] if robot == "panda" else
                                           [{"psi_samples": 3}] if robot in ("iiwa7", "iiwa14") else [])
    for kw in params:
        s = solvers.make("analytic", **kw)
        for _ in range(15):
            target = Pose(*kin.fk(kin.robot.random_q(rng)))
            q0 = kin.robot.random_q(rng) + (0.3 if kw.get("limits") == "ignore" else 0.0)
            before = q0.copy()
            got = s.solutions(kin, target, q0)
            assert np.array_equal(q0, before)
            res = s.solve(kin, target, q0, record=False)
            want = res.solutions if res.solutions is not None else np.zeros((0, kin.dof))
            assert got.shape == want.shape and np.array_equal(got, want), kw
    far = Pose(np.array([5.0, 0.0, 0.5]))
    assert solvers.make("analytic").solutions(kin, far, kin.home).shape == (0, kin.dof)
    bad = kin.home.copy()
    bad[1] = math.inf
    with pytest.raises(robots.InputError, match="q0 must be finite"):
        solvers.make("analytic").solutions(kin, far, bad)


# --- the UR5e near its wrist singularity ---------------------------------------------------------

WRIST_Q5 = 1e-7  # [rad] |q5| (or |q5 - pi|): joints 4 and 6 nearly parallel
WRIST_POSE_TOL = 1e-9  # [m], [rad]: IK-Geo's accuracy there


def _near_wrist(rng, n):
    """n UR5e configurations with |q5| = WRIST_Q5 or |q5 -+ pi| = WRIST_Q5, both signs, and the elbow
    away from its own singularity (|sin q3| > 0.1, where the true q is matched to 1e-6)."""
    kin = _kin("ur5e")
    out = []
    while len(out) < n:
        q = kin.robot.random_q(rng)
        if abs(math.sin(q[2])) <= 0.1:
            continue
        k = len(out)
        q[4] = (WRIST_Q5 if k % 2 else -WRIST_Q5) + (math.pi if k % 4 >= 2 else 0.0)
        out.append(q)
    return out


def _wrist_cases(backend: str, n: int = 100) -> list:
    """Every solution of the near-wrist targets (from a random start) as hex floats, with the target's
    configuration: what the compiled, interpreted and cached kernels must agree on."""
    kin = _kin("ur5e")
    rng = np.random.default_rng(57)
    solver = solvers.make("analytic", backend=backend)
    rows = []
    for q in _near_wrist(rng, n):
        S = solver.solutions(kin, Pose(*kin.fk(q)), kin.robot.random_q(rng))
        rows.append({"q": [float(x).hex() for x in q], "solutions": [[float(x).hex() for x in s] for s in S]})
    return rows


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_ur5e_near_the_wrist_singularity_every_solution_is_exact(backend):
    """|q5| = 1e-7 (and 1e-7 from pi): every solution reaches the target to 1e-9 m and rad by MuJoCo FK
    (the accuracy of IK-Geo there), the true q is among them to 1e-6 rad, and none is flagged singular.
    q5 comes from the cross product |h2 x R01^T R06 h6| and q6 from the parts perpendicular to h6, so
    the closed form keeps full precision down to |q5| of about 1e-12; before, q5^4 below 1e-24 (|q5|
    below about 1e-6) counted as exactly singular and q6 kept its start value, missing the pose by up to
    2e-6."""
    kin = _kin("ur5e")
    worst = 0.0
    for case in _wrist_cases(backend):
        q = np.array([float.fromhex(x) for x in case["q"]])
        target = Pose(*kin.fk(q))
        S = np.array([[float.fromhex(x) for x in s] for s in case["solutions"]])
        assert len(S) >= 2, case
        for s in S:
            worst = max(worst, *_fk_errors(kin, target, s))
        assert _joint_gap(kin, S, q).max(axis=1).min() <= 1e-6, (q, S)
    assert worst <= WRIST_POSE_TOL, worst
    res = solvers.make("analytic", backend=backend).solve(kin, target, kin.home)
    assert res.status == "converged" and "singular" not in res.message, res.message


def test_ur5e_exactly_at_the_wrist_singularity_keeps_the_start_q6():
    """q5 = 0 exactly: q4 and q6 trade along a continuum; the solutions reach the target to 1e-9 and the
    message says a free joint kept its start value."""
    kin = _kin("ur5e")
    rng = np.random.default_rng(58)
    for _ in range(20):
        q = kin.robot.random_q(rng)
        q[4] = 0.0
        target = Pose(*kin.fk(q))
        res = solvers.make("analytic").solve(kin, target, kin.robot.random_q(rng))
        assert res.status == "converged" and "a free joint kept its start value" in res.message, res.message
        for s in res.solutions:
            assert max(_fk_errors(kin, target, s)) <= WRIST_POSE_TOL


def test_ur5e_near_the_wrist_agrees_with_ik_geo():
    """IK-Geo's exact (not least-squares) solutions of the near-wrist targets are the closed form's, both
    ways, to 1e-6 rad (modulo 2 pi on the full-turn joints)."""
    try:
        import ik_geo  # noqa: F401
    except ImportError:
        pytest.skip("ik-geo not installed (pip install 'ikbench[peers]')")
    kin = _kin("ur5e")
    peer = solvers.make("ik-geo")
    rng = np.random.default_rng(59)
    compared = 0
    for q in _near_wrist(rng, 60):
        target = Pose(*kin.fk(q))
        q0 = kin.robot.random_q(rng)
        mine = solvers.make("analytic").solutions(kin, target, q0)
        theirs = peer.solve(kin, target, q0).solutions
        for a, b in ((mine, theirs), (theirs, mine)):
            for s in a:
                assert _joint_gap(kin, b, s).max(axis=1).min() <= 1e-6, (q, s)
        compared += len(mine)
    assert compared >= 200


_CACHE_SCRIPT = r"""
import json, sys
sys.path.insert(0, 'tests')
import test_analytic_arms as t
from solvers import _analytickernel as K
rows = t._wrist_cases('auto', 40)
hits = sum(f.stats.cache_hits.get(s, 0) for f in (K.solutions,) for s in f.signatures)
misses = sum(f.stats.cache_misses.get(s, 0) for f in (K.solutions,) for s in f.signatures)
print(json.dumps({"compiled": not K.PURE, "hits": hits, "misses": misses, "rows": rows}))
"""


def _cache_run(cache_dir) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(cache_dir))
    p = subprocess.run([sys.executable, "-c", _CACHE_SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.slow
def test_wrist_kernel_compiled_cold_and_loaded_from_cache_agree(tmp_path):
    """The closed-form kernel compiled cold (an empty NUMBA_CACHE_DIR: misses, no hits) and loaded from
    that cache by a second process give the near-wrist solutions bit for bit, and the interpreted kernel
    the same to 1e-12."""
    if not solvers.analytic_common.compiled():
        pytest.skip("numba not available: the kernels run interpreted")
    cold = _cache_run(tmp_path)
    warm = _cache_run(tmp_path)
    assert cold["compiled"] and cold["misses"] > 0 and cold["hits"] == 0
    assert warm["hits"] > 0 and warm["misses"] == 0
    assert cold["rows"] == warm["rows"]
    interp = _wrist_cases("python", 40)
    for a, b in zip(cold["rows"], interp):
        A = np.array([[float.fromhex(x) for x in s] for s in a["solutions"]])
        B = np.array([[float.fromhex(x) for x in s] for s in b["solutions"]])
        assert A.shape == B.shape and np.abs(A - B).max() <= 1e-12
