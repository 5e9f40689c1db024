"""The compiled fast path (solvers/fast.py, solvers/_lmkernel.py): kernels against the numpy Chain,
solves against MuJoCo FK, batches against single solves, and the interpreted fallback."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

import robots
import solvers
from robots.errors import InputError
from solvers import fast
from solvers.base import BatchResult

ARMS = ("panda", "ur5e", "iiwa7", "iiwa14")
TOL_POS, TOL_ROT = 1e-5, 1e-4  # the strict tolerances of the goal
BUDGET = 3000


@pytest.fixture(scope="module")
def kins():
    return {name: robots.load(name).kinematics() for name in robots.names()}


def reachable(kin, n, seed):
    """n reachable targets (FK of uniform random configurations) and n random starts, within limits."""
    rng = np.random.default_rng(seed)
    robot = kin.robot
    Qt = robot.random_q(rng, n)
    Q0 = robot.random_q(rng, n)
    targets = [robots.Pose(*kin.fk(q)) for q in Qt]
    return targets, Q0


def mujoco_ok(kin, target, q, tol_pos=TOL_POS, tol_rot=TOL_ROT):
    """The harness's verdict: MuJoCo FK of q within tolerance of the target, and q within the limits."""
    p, R = kin.fk(q)
    pe, re = target.error(robots.Pose(p, R))
    if kin.position_only:
        re = 0.0
    return pe <= tol_pos and re <= tol_rot and kin.within_limits(q)


@pytest.mark.parametrize("name", robots.names())
def test_compiled_fk_and_jacobian_equal_the_numpy_chain(kins, name):
    """Compiled FK and Jacobian agree with robots.Chain to 1e-12, inside and far outside the limits, with
    and without the z-hinge shortcut."""
    kin = kins[name]
    rng = np.random.default_rng(7)
    Q = np.vstack([kin.robot.random_q(rng, 64), rng.uniform(-7.0, 7.0, (64, kin.dof))])
    chain = kin.robot.chain()
    P_ref, R_ref = chain.fk_batch(Q)
    J_ref = chain.jacobian_batch(Q)
    for shortcuts in (True, False):  # the z-hinge shortcut and the general Rodrigues path
        P, R, J = fast.chain_fk_jacobian(kin, Q, shortcuts=shortcuts)
        assert np.abs(P - P_ref).max() <= 1e-12
        assert np.abs(R - R_ref).max() <= 1e-12
        assert np.abs(J - J_ref).max() <= 1e-12
    # and MuJoCo agrees with both (looser: a third implementation)
    for q, p in zip(Q[:8], P[:8]):
        assert np.abs(kin.fk(q)[0] - p).max() <= 1e-9


@pytest.mark.parametrize("name", ["planar3", "panda"])
def test_interpreted_fk_and_jacobian_equal_the_numpy_chain(kins, name):
    """The numpy fallback (the same kernels, interpreted) agrees with robots.Chain to 1e-12."""
    kin = kins[name]
    Q = kin.robot.random_q(np.random.default_rng(8), 6)
    P, R, J = fast.chain_fk_jacobian(kin, Q, backend="python")
    chain = kin.robot.chain()
    P_ref, R_ref = chain.fk_batch(Q)
    assert np.abs(P - P_ref).max() <= 1e-12
    assert np.abs(R - R_ref).max() <= 1e-12
    assert np.abs(J - chain.jacobian_batch(Q)).max() <= 1e-12


def test_kernel_pose_error_is_so3_log_including_near_pi():
    """The kernel's rotation error equals robots.so3_log(Rt R^T), also at angles near and at pi."""
    K = fast.kernels()
    rng = np.random.default_rng(3)
    e = np.zeros(6)
    for angle in (0.0, 1e-9, 1e-3, 1.0, 3.0, np.pi - 1e-5, np.pi):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = robots.so3_exp(rng.normal(size=3))
        Rt = robots.so3_exp(axis * angle) @ R
        pe, re = K.pose_error(np.zeros(3), Rt, np.ones(3), R, e, False)
        assert np.allclose(e[3:], robots.so3_log(Rt @ R.T), atol=1e-9)
        assert pe == pytest.approx(np.sqrt(3.0))
        assert re == pytest.approx(np.linalg.norm(robots.so3_log(Rt @ R.T)), abs=1e-9)


def test_restart_rng_is_identical_compiled_and_interpreted():
    """Seeding and the MRG32k3a stream agree bit for bit between compiled and interpreted kernels."""
    Kc, Kp = fast.kernels(), fast.kernels("python")
    for seed in (0, 1, 12345, (1 << 63) - 1):
        sc, sp = np.empty(6), np.empty(6)
        Kc.rng_seed(seed, sc)
        Kp.rng_seed(seed, sp)
        assert np.array_equal(sc, sp)
        u = [Kc.rng_uniform(sc) for _ in range(200)]
        assert u == [Kp.rng_uniform(sp) for _ in range(200)]
        assert 0.0 < min(u) and max(u) < 1.0


@pytest.mark.parametrize("name", ARMS)
def test_solves_reach_reachable_targets_by_mujoco_fk(kins, name):
    """From random starts, lm-fast solves >= 99% of 150 reachable targets at 1e-5 m / 1e-4 rad, and every
    success it claims passes the MuJoCo FK re-check with the answer inside the joint limits."""
    kin = kins[name]
    targets, Q0 = reachable(kin, 150, seed=11)
    solver = solvers.make("lm-fast")
    ok = 0
    for i, (t, q0) in enumerate(zip(targets, Q0)):
        r = solver.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
        assert r.status in solvers.STATUSES and np.all(np.isfinite(r.q)) and kin.within_limits(r.q, tol=0.0)
        if r.success:
            assert mujoco_ok(kin, t, r.q), (i, r)
            ok += 1
    assert ok >= 0.99 * len(targets)


@pytest.mark.parametrize("name", ["planar2", "planar3"])
def test_position_only_robots_ignore_rotation(kins, name):
    """Planar arms: targets with a nonsense rotation are still solved for position, rot_err reported 0."""
    kin = kins[name]
    targets, Q0 = reachable(kin, 30, seed=5)
    solver = solvers.make("lm-fast")
    for i, (t, q0) in enumerate(zip(targets, Q0)):
        r = solver.solve(kin, robots.Pose(t.p, robots.so3_exp(np.array([0.3, -1.0, 2.0]))), q0, TOL_POS, TOL_ROT,
                         BUDGET, seed=i)
        assert r.success and r.rot_err == 0.0
        assert mujoco_ok(kin, t, r.q)


def test_history_rows_follow_the_iterations(kins):
    """record=True gives (iterations + 1, 3) rows whose last error row is the reported error."""
    kin = kins["panda"]
    targets, Q0 = reachable(kin, 5, seed=2)
    solver = solvers.make("lm-fast", restarts=0)
    for t, q0 in zip(targets, Q0):
        r = solver.solve(kin, t, q0, TOL_POS, TOL_ROT, 100, seed=0)
        assert r.history.shape == (r.iterations + 1, 3)
        if r.success:
            assert r.history[-1, 0] == r.pos_err and r.history[-1, 1] == r.rot_err
            assert r.history[-1, 2] == 0.0 and r.max_dq_norm > 0.0


def test_unreachable_target_is_not_a_success(kins):
    """A target 3 m away ends with max_iters, a finite q inside the limits, and the error it really has."""
    kin = kins["ur5e"]
    target = robots.Pose([3.0, 0.0, 0.5], np.eye(3))
    r = solvers.make("lm-fast", restarts=5).solve(kin, target, kin.home, TOL_POS, TOL_ROT, 500, seed=1)
    assert not r.success and r.status == "max_iters" and r.restarts == 5
    assert kin.within_limits(r.q)
    pe, _ = target.error(robots.Pose(*kin.fk(r.q)))
    assert r.pos_err == pytest.approx(pe, abs=1e-9) and pe > 1.5


def test_deadline_in_the_past_times_out(kins):
    """A deadline already passed ends an impossible solve with status timeout within a few iterations."""
    kin = kins["panda"]
    target = robots.Pose([3.0, 0.0, 0.5], np.eye(3))
    r = solvers.make("lm-fast").solve(kin, target, kin.home, TOL_POS, TOL_ROT, 10**6, seed=1,
                                      deadline_ns=time.perf_counter_ns() - 1)
    assert r.status == "timeout" and not r.success and r.iterations <= 8


def test_same_seed_same_result_and_seed_drives_restarts(kins):
    """Identical seeds give identical solves; the restart stream depends on the seed."""
    kin = kins["panda"]
    targets, Q0 = reachable(kin, 40, seed=4)
    solver = solvers.make("lm-fast")
    a = [solver.solve(kin, t, q, TOL_POS, TOL_ROT, BUDGET, seed=9) for t, q in zip(targets, Q0)]
    b = [solver.solve(kin, t, q, TOL_POS, TOL_ROT, BUDGET, seed=9) for t, q in zip(targets, Q0)]
    assert all(np.array_equal(x.q, y.q) and x.iterations == y.iterations for x, y in zip(a, b))
    restarted = [i for i, x in enumerate(a) if x.restarts > 0]
    assert restarted, "no solve restarted; the test needs a harder sample"
    c = [solver.solve(kin, targets[i], Q0[i], TOL_POS, TOL_ROT, BUDGET, seed=10) for i in restarted]
    assert any(not np.array_equal(a[i].q, x.q) for i, x in zip(restarted, c))


def test_batch_item_b_equals_single_solve_with_seed_plus_b(kins):
    """solve_batch(seed=s)[b] is bit for bit solve(seed=s + b), whatever thread ran it; same seed, same batch."""
    kin = kins["iiwa7"]
    targets, Q0 = reachable(kin, 64, seed=6)
    solver = solvers.make("lm-fast")
    batch = solver.solve_batch(kin, targets, Q0, TOL_POS, TOL_ROT, BUDGET, seed=100)
    assert isinstance(batch, BatchResult) and len(batch) == 64
    for b, (t, q0) in enumerate(zip(targets, Q0)):
        r = solver.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=100 + b, record=False)
        assert np.array_equal(batch.q[b], r.q)
        assert (batch[b].status, batch[b].iterations, batch[b].restarts) == (r.status, r.iterations, r.restarts)
    again = solver.solve_batch(kin, targets, Q0, TOL_POS, TOL_ROT, BUDGET, seed=100)
    assert np.array_equal(again.q, batch.q) and np.array_equal(again.iterations, batch.iterations)


def test_batch_success_rate_matches_single_solves(kins):
    """On 400 panda targets, batch and single-solve success rates (different seeds) agree within 2%, every
    batch success passes the MuJoCo re-check, and arrays in and (P, R) arrays in give the same batch."""
    kin = kins["panda"]
    targets, Q0 = reachable(kin, 400, seed=12)
    solver = solvers.make("lm-fast")
    batch = solver.solve_batch(kin, targets, Q0, TOL_POS, TOL_ROT, BUDGET, seed=1)
    single = [solver.solve(kin, t, q, TOL_POS, TOL_ROT, BUDGET, seed=10**6 + i, record=False)
              for i, (t, q) in enumerate(zip(targets, Q0))]
    rate_b = batch.success.mean()
    rate_s = np.mean([r.success for r in single])
    assert rate_b >= 0.99 and abs(rate_b - rate_s) <= 0.02
    assert all(mujoco_ok(kin, targets[i], batch.q[i]) for i in np.flatnonzero(batch.success))
    P = np.array([t.p for t in targets])
    R = np.array([t.R for t in targets])
    arrays = solver.solve_batch(kin, (P, R), Q0, TOL_POS, TOL_ROT, BUDGET, seed=1)
    assert np.array_equal(arrays.q, batch.q)
    assert P.flags.writeable and R.flags.writeable  # the caller's arrays are left alone


def test_base_solve_batch_loops_over_solve(kins):
    """The Solver base's default solve_batch is solve per target with seed + b."""
    kin = kins["planar3"]
    targets, Q0 = reachable(kin, 5, seed=1)
    solver = solvers.make("dls")
    batch = solvers.Solver.solve_batch(solver, kin, targets, Q0, seed=3)
    for b, (t, q0) in enumerate(zip(targets, Q0)):
        r = solver.solve(kin, t, q0, seed=3 + b, record=False)
        assert np.array_equal(batch.q[b], r.q) and batch[b].status == r.status


def test_interpreted_fallback_solves_like_the_compiled_kernels(kins):
    """backend='python' runs the same kernels interpreted: same status, iterations and q to 1e-9."""
    kin = kins["panda"]
    targets, Q0 = reachable(kin, 3, seed=21)
    compiled = solvers.make("lm-fast")
    interp = solvers.make("lm-fast", backend="python")
    assert compiled.compiled and not interp.compiled
    for i, (t, q0) in enumerate(zip(targets, Q0)):
        a = compiled.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
        b = interp.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
        assert (a.status, a.iterations, a.restarts) == (b.status, b.iterations, b.restarts)
        assert np.abs(a.q - b.q).max() <= 1e-9
        assert b.success and mujoco_ok(kin, t, b.q)
    batch = interp.solve_batch(kin, targets, Q0, TOL_POS, TOL_ROT, BUDGET, seed=0)
    assert batch.success.all()


def test_env_var_switches_to_the_interpreted_fallback():
    """IKBENCH_NO_NUMBA=1 makes a fresh process run the interpreted kernels, which still solve."""
    code = ("import numpy as np, robots, solvers; from solvers import fast\n"
            "kin = robots.load('ur5e').kinematics(); rng = np.random.default_rng(0)\n"
            "t = robots.Pose(*kin.fk(kin.robot.random_q(rng)))\n"
            "r = solvers.make('lm-fast').solve(kin, t, kin.robot.random_q(rng), 1e-5, 1e-4, 3000, seed=0)\n"
            "print(fast.numba_available(), r.success)\n")
    env = dict(os.environ, IKBENCH_NO_NUMBA="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True"]


def test_bad_input_raises_input_errors(kins):
    """Wrong q0 shape, non-finite q0, bad tolerances and a bad parameter raise the project's errors."""
    kin = kins["panda"]
    solver = solvers.make("lm-fast")
    t = robots.Pose(*kin.fk(kin.home))
    with pytest.raises(InputError, match=r"^q0 must have shape \(7,\), got \(6,\)$"):
        solver.solve(kin, t, np.zeros(6))
    with pytest.raises(InputError, match=r"^q0 must be finite, got \[nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0\]$"):
        solver.solve(kin, t, [np.nan, 0, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match=r"^tolerances must be > 0, got tol_pos=0.0, tol_rot=0.001$"):
        solver.solve(kin, t, kin.home, 0.0, 1e-3)
    with pytest.raises(InputError, match=r"^Q0 must be \(1, 7\) finite numbers, got shape \(1, 6\)$"):
        solver.solve_batch(kin, [t], np.zeros((1, 6)))
    with pytest.raises(InputError, match=r"^solver 'lm-fast': backend='gpu' is invalid; valid: auto or numba or python$"):
        solvers.make("lm-fast", backend="gpu")


def test_warmup_reports_compile_and_cache():
    """warmup() readies every kernel group, says which it had to compile, and after it none is missing."""
    from solvers import compiled

    info = fast.warmup()
    assert info["compiled"] and info["seconds"] > 0.0
    assert set(info["built"]) <= set(compiled.GROUPS)
    assert compiled.missing(compiled.GROUPS) == []
    assert not fast.kernels().solve_single._can_compile  # held to its one signature


@pytest.mark.slow
@pytest.mark.slow
def test_a_cold_run_compiles_its_kernels_once_before_the_trials(tmp_path):
    """With an empty numba cache, ikbench run compiles the kernels its solvers and ground truth call before
    any trial, says so on one line with the time it took, and a second run compiles nothing."""
    cache = tmp_path / "cache"
    cache.mkdir()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    cmd = [sys.executable, "-m", "harness.cli", "run", "--robots", "ur5e", "--solvers", "lm-fast,dls",
           "--suites", "reachable", "--n", "2", "--workers", "1", "--no-progress"]
    first = subprocess.run(cmd + ["--out", str(tmp_path / "a")], env=env, capture_output=True, text=True,
                           timeout=900)
    assert first.returncode == 0, first.stderr
    lines = [x for x in first.stderr.splitlines() if x.startswith("ikbench run: compil")]
    assert lines[0] == "ikbench run: compiling the kernels of lm, analytic (first run only: numba caches them)"
    assert lines[1].startswith("ikbench run: compiled in ") and lines[1].endswith(" s")
    second = subprocess.run(cmd + ["--out", str(tmp_path / "b")], env=env, capture_output=True, text=True,
                            timeout=900)
    assert second.returncode == 0 and "ikbench run: compil" not in second.stderr, second.stderr


ODD_ARM = """<mujoco model="odd">
  <worldbody>
    <body name="base" pos="0.1 -0.2 0.3" quat="0.9 0.1 0.3 -0.2">
      <joint name="j0" type="hinge" axis="0.3 0.5 0.8" pos="0.05 0.02 -0.01" range="-2 2"/>
      <geom type="sphere" size="0.05"/>
      <body name="slider" pos="0 0 0.4" quat="0.7 0.7 0 0">
        <joint name="j1" type="slide" axis="1 0.2 0" range="-0.3 0.3"/>
        <geom type="sphere" size="0.05"/>
        <body name="fixed" pos="0.2 0.1 0" euler="0.3 0.2 0.1">
          <geom type="sphere" size="0.05"/>
          <body name="double" pos="0 0.3 0">
            <joint name="j2" type="hinge" axis="0 1 0" pos="0 0 0.1" range="-2 2"/>
            <joint name="j3" type="hinge" axis="1 0 0" range="-2 2"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
            <site name="ee" pos="0.3 0.01 0.02" quat="0.5 0.5 0.5 0.5"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_kernels_handle_slides_anchors_fixed_links_and_multi_joint_bodies(tmp_path):
    """A user arm with an off-axis anchored hinge, a slide, a fixed body and two joints in one body: the
    compiled and interpreted FK/Jacobian equal robots.Chain to 1e-12, and lm-fast solves position targets."""
    path = tmp_path / "odd.xml"
    path.write_text(ODD_ARM)
    robot = robots.load(path, task_rows=(0, 1, 2))
    kin = robot.kinematics()
    chain = robot.chain()
    Q = robot.random_q(np.random.default_rng(1), 32)
    P_ref, R_ref = chain.fk_batch(Q)
    J_ref = chain.jacobian_batch(Q)
    for backend in ("auto", "python"):
        P, R, J = fast.chain_fk_jacobian(kin, Q, backend=backend)
        assert np.abs(P - P_ref).max() <= 1e-12
        assert np.abs(R - R_ref).max() <= 1e-12
        assert np.abs(J - J_ref).max() <= 1e-12
    targets, Q0 = reachable(kin, 20, seed=3)
    solver = solvers.make("lm-fast")
    for i, (t, q0) in enumerate(zip(targets, Q0)):
        r = solver.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
        assert r.success and mujoco_ok(kin, t, r.q)


def test_full_turn_hinge_wraps_instead_of_stopping_at_its_limit(kins):
    """UR5e's shoulder pan spans +-2 pi: a target 0.2 rad past the upper limit is reached in one search by
    wrapping to q - 2 pi, inside the limits; a panda joint (less than a turn) cannot wrap and stays inside."""
    kin = kins["ur5e"]
    q0 = kin.home.copy()
    q0[0] = kin.joint_limits[0, 1] - 0.01
    beyond = q0.copy()
    beyond[0] += 0.2
    target = robots.Pose(*kin.robot.chain().fk(beyond))
    r = solvers.make("lm-fast", restarts=0).solve(kin, target, q0, TOL_POS, TOL_ROT, 100, seed=0)
    assert r.success and r.restarts == 0 and mujoco_ok(kin, target, r.q)
    assert r.q[0] == pytest.approx(beyond[0] - 2 * np.pi, abs=1e-4)
    pk = fast.packed_for(kins["panda"])
    assert not np.any(pk.MF[-7:])  # no panda joint has a period


def test_empty_batch_gives_an_empty_result(kins):
    """B = 0 targets: an empty BatchResult with q of shape (0, dof), from lm-fast and from the base loop."""
    kin = kins["panda"]
    for solver in (solvers.make("lm-fast"), solvers.make("dls")):
        batch = solver.solve_batch(kin, [], np.zeros((0, 7)))
        assert len(batch) == 0 and batch.q.shape == (0, 7) and list(batch) == []


def test_closed_form_start_is_the_nearest_solution_polished(kins):
    """analytic+lm: on the UR5e the answer is the closed form's solution nearest q0 (every UR5e target has
    its solutions within the limits), met at iteration 0; on the iiwa7 it is the solution at q0's arm angle
    where one lies within the limits, and otherwise lm-fast's numerical solve from q0 bit for bit; compiled
    and interpreted agree; a robot without a closed form is not supported (it would be lm-fast renamed)."""
    analytic = solvers.make("analytic")
    seeded, plain = solvers.make("analytic+lm"), solvers.make("lm-fast")
    assert (seeded.family, plain.family) == ("hybrid", "numerical")
    kin = kins["ur5e"]
    targets, Q0 = reachable(kin, 40, seed=11)
    for i, (t, q0) in enumerate(zip(targets, Q0)):
        r = seeded.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
        a = analytic.solve(kin, t, q0, TOL_POS, TOL_ROT, record=False)
        assert r.iterations == 0 and r.restarts == 0 and mujoco_ok(kin, t, r.q)
        assert np.abs(r.q - a.q).max() <= 1e-12
    kin = kins["iiwa7"]
    targets, Q0 = reachable(kin, 60, seed=12)
    python = solvers.make("analytic+lm", backend="python")
    kinds = set()
    for i, (t, q0) in enumerate(zip(targets, Q0)):
        r = seeded.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
        assert r.success and mujoco_ok(kin, t, r.q)
        a = analytic.solve(kin, t, q0, TOL_POS, TOL_ROT, record=False)
        if a.success:
            kinds.add("closed form")
            assert r.restarts == 0 and r.iterations <= 3
            assert np.abs(r.q - a.q).max() <= 1e-6
        else:
            kinds.add("numerical")
            p = plain.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
            assert np.array_equal(r.q, p.q) and (r.iterations, r.restarts) == (p.iterations, p.restarts)
        if i < 10:
            rp = python.solve(kin, t, q0, TOL_POS, TOL_ROT, BUDGET, seed=i)
            assert (rp.status, rp.iterations, rp.restarts) == (r.status, r.iterations, r.restarts)
            assert np.abs(rp.q - r.q).max() <= 1e-9
    assert kinds == {"closed form", "numerical"}
    assert seeded.supports(kins["planar3"]) == (False, "no closed form to start from: no closed form for planar3")
    assert plain.supports(kins["planar3"]) == (True, "")


def test_closed_form_start_keeps_the_input_checks(kins):
    """A q0 that is not finite is still one InputError with the closed-form start; lm-fast itself has no
    closed-form start to ask for; analytic+lm's batch starts at the closed form too."""
    kin = kins["ur5e"]
    t = robots.Pose(*kin.fk(kin.home))
    q0 = kin.home.copy()
    q0[2] = np.nan
    with pytest.raises(InputError, match="q0 must be finite"):
        solvers.make("analytic+lm").solve(kin, t, q0)
    with pytest.raises(InputError, match="unknown parameter of solver 'lm-fast': 'start'"):
        solvers.make("lm-fast", start="closed-form")
    batch = solvers.make("analytic+lm").solve_batch(kin, [t, t], np.stack([kin.home, kin.home]), seed=0)
    assert batch.success.all() and (batch.iterations == 0).all()


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_the_kernel_reads_no_work_memory_before_writing_it(kins, backend):
    """solve_one gives the same answer whatever its work buffer held before (zeros, NaN, huge values):
    a read of memory the solve did not write first would change it, or turn it into an error, and would
    make a compiled solve differ from call to call."""
    if backend == "numba" and not fast.numba_available():
        pytest.skip("numba not installed")
    K = fast.kernels(backend)
    kin = kins["panda"]
    pk = fast.packed_for(kin)
    targets, Q0 = reachable(kin, 6, seed=21)
    lm = solvers.make("lm-fast").for_searches(4, 30)
    cfg = lm._cfg(TOL_POS, TOL_ROT, 4 * 30)
    rng_q = np.random.default_rng(22)
    for t, q0 in zip(targets, Q0):
        starts = np.array([q0] + [kin.robot.random_q(rng_q) for _ in range(3)])
        got = []
        for fill in (0.0, np.nan, 1e300, -7.0):
            work = np.full(K.work_size(pk.dof), fill)
            rng = np.empty(6)
            K.rng_seed(5, rng)
            q, info = np.empty(pk.dof), np.empty(K.NINFO)
            K.solve_one(pk.MF, pk.MI, t.p, t.R, q0, q0, starts, cfg, 0.0, rng, q, info, np.empty((0, 3)), work,
                        np.zeros(2, np.int64))
            got.append((q.tolist(), info.tolist()))
        assert all(g == got[0] for g in got[1:])
        assert got[0][1][0] in (0, 1)  # converged or out of iterations, never an error
