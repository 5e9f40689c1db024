"""The Jacobian methods of the lecture notes: each step against its formula, on seeded configurations."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import robots
import solvers
from robots import Pose
from solvers.jacobian import lu_factor, lu_solve, pinv_apply


@functools.cache
def kin(name: str):
    return robots.load(name).kinematics()


def task(k, q):
    """The task Jacobian (m, dof) at q."""
    return k.jacobian(q)[list(k.task_rows)]


def reset(solver, k, q):
    solver.reset(k, Pose(*k.fk(q)), np.asarray(q, float))
    return solver


def test_lu_solve_equals_a_direct_solve():
    """LU with partial pivoting, forward and back substitution, equals numpy.linalg.solve (1 and 3 right-hand sides)."""
    rng = np.random.default_rng(0)
    for k in (1, 2, 3, 6, 7):
        A = rng.normal(size=(k, k))
        if k > 1:
            A[0, 0] = 0.0  # forces a row swap
        for b in (rng.normal(size=k), rng.normal(size=(k, 3))):
            LU, piv = lu_factor(A.copy())
            np.testing.assert_allclose(lu_solve(LU, piv, b), np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


def test_lu_factors_reproduce_the_permuted_matrix():
    """L U equals the rows of A in the pivot order, L unit lower triangular."""
    A = np.random.default_rng(1).normal(size=(5, 5))
    LU, piv = lu_factor(A.copy())
    L = np.tril(LU, -1) + np.eye(5)
    U = np.triu(LU)
    np.testing.assert_allclose(L @ U, A[piv], atol=1e-12)
    assert np.all(np.abs(np.tril(LU, -1)) <= 1.0 + 1e-12)  # partial pivoting: |l_ij| <= 1


def test_lu_reports_a_singular_matrix():
    """A rank-deficient matrix raises LinAlgError naming the column."""
    A = np.array([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(np.linalg.LinAlgError, match="singular matrix: pivot"):
        lu_factor(A)


@pytest.mark.parametrize("shape", [(6, 7), (2, 3), (6, 6), (7, 3)])
def test_pinv_equals_numpy_pinv(shape):
    """pinv_apply(J, V) = numpy.linalg.pinv(J) @ V for a full-rank J, wide (right inverse) and tall (left inverse)."""
    rng = np.random.default_rng(sum(shape))
    J = rng.normal(size=shape)
    V = rng.normal(size=shape[0])
    np.testing.assert_allclose(pinv_apply(J, V), np.linalg.pinv(J) @ V, rtol=1e-9, atol=1e-12)


def test_pinv_step_on_robot_jacobians():
    """The pinv solver's step on panda (6 x 7) and planar3 (2 x 3) equals numpy.linalg.pinv(J) @ V."""
    rng = np.random.default_rng(2)
    for name in ("panda", "planar3", "ur5e"):
        k = kin(name)
        q = k.robot.random_q(rng)
        J = task(k, q)
        V = rng.normal(size=J.shape[0])
        dq = solvers.make("pinv").step(J, V, q)
        np.testing.assert_allclose(dq, np.linalg.pinv(J) @ V, rtol=1e-8, atol=1e-12)


def test_pinv_right_inverse_solves_the_lu_system():
    """For a wide J: dq = J^T beta with beta the LU solution of (J J^T) beta = V, equal to a direct solve."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 7))
    V = rng.normal(size=6)
    beta = np.linalg.solve(J @ J.T, V)
    np.testing.assert_allclose(pinv_apply(J, V), J.T @ beta, rtol=1e-10)


def test_jacobian_inverse_reports_singular_at_the_stretched_planar2():
    """At q = (0, 0) planar2's J is singular: jacobian-inverse ends with status 'singular', q finite."""
    k = kin("planar2")
    res = solvers.make("jacobian-inverse").solve(k, Pose([0.5, 1.0, 0.0]), np.zeros(2))
    assert res.status == "singular"
    assert res.iterations == 0
    assert "condition number" in res.message
    np.testing.assert_array_equal(res.q, np.zeros(2))


def test_jacobian_inverse_step_solves_j_dq_equals_v():
    """Away from singularities J dq = V exactly, on planar2 and ur5e."""
    rng = np.random.default_rng(4)
    for name, q in (("planar2", np.array([0.3, 1.1])), ("ur5e", kin("ur5e").home + 0.2)):
        k = kin(name)
        J = task(k, q)
        V = rng.normal(size=J.shape[0])
        np.testing.assert_allclose(J @ solvers.make("jacobian-inverse").step(J, V, q), V, atol=1e-10)


def test_jacobian_inverse_applies_only_to_square_tasks():
    """supports() is true for planar2 and ur5e and says why not for panda and planar3."""
    s = solvers.make("jacobian-inverse")
    assert s.supports(kin("planar2")) == (True, "")
    assert s.supports(kin("ur5e")) == (True, "")
    ok, why = s.supports(kin("panda"))
    assert not ok and why == ("needs a square task Jacobian (task rows = joints), e.g. planar2 or a 6-DoF arm with a "
                              "pose target; panda has 7 joints for a 6-row pose task")
    assert not s.supports(kin("planar3"))[0]


def test_dls_step_is_bounded_at_an_exactly_singular_configuration():
    """At the stretched planar2 (rank 1) |dq| <= |V| / (2 lambda) for every V, and the bound is reached."""
    k = kin("planar2")
    q = np.zeros(2)
    J = task(k, q)
    assert np.linalg.matrix_rank(J) == 1
    rng = np.random.default_rng(5)
    for lam in (0.01, 0.05, 0.3):
        s = solvers.make("dls", damping=lam)
        for _ in range(50):
            V = rng.normal(size=2)
            assert np.linalg.norm(s.step(J, V, q)) <= np.linalg.norm(V) / (2 * lam) + 1e-12
    # the worst V: along the left singular vector whose sigma equals lambda
    U, sv, _ = np.linalg.svd(J)
    lam = sv[0]
    dq = solvers.make("dls", damping=lam).step(J, U[:, 0], q)
    assert np.linalg.norm(dq) == pytest.approx(1.0 / (2 * lam), rel=1e-9)


def test_dls_tends_to_pinv_as_damping_vanishes():
    """Away from singularities the dls step approaches the pinv step as lambda -> 0 (error O(lambda^2))."""
    k = kin("panda")
    q = k.home + 0.1
    J = task(k, q)
    V = np.random.default_rng(6).normal(size=6)
    ref = np.linalg.pinv(J) @ V
    errs = [np.linalg.norm(solvers.make("dls", damping=lam).step(J, V, q) - ref) for lam in (1e-1, 1e-2, 1e-3)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-3 * np.linalg.norm(ref)
    assert errs[1] / errs[2] > 50  # quadratic in lambda


@pytest.mark.parametrize("name", ["panda", "iiwa7", "planar3"])
def test_nullspace_term_leaves_the_task_untouched(name):
    """J (J^+ J - I) z = 0 to 1e-10: the step for V = 0 moves no task coordinate."""
    k = kin(name)
    rng = np.random.default_rng(7)
    s = solvers.make("nullspace", gains=0.5)
    for _ in range(5):
        q = k.robot.random_q(rng)
        reset(s, k, q)
        J = task(k, q)
        z = s.posture_gradient(q).copy()
        dq = s.step(J, np.zeros(J.shape[0]), q)
        np.testing.assert_allclose(dq, (np.linalg.pinv(J) @ J - np.eye(k.dof)) @ z, atol=1e-9)
        assert np.max(np.abs(J @ dq)) < 1e-10


def test_nullspace_step_is_the_formula():
    """dq = J^+ V + (J^+ J - I) z with z = 2 alpha (q - qc), per-joint gains as in the notes."""
    k = kin("planar3")
    q = np.array([0.4, -0.9, 1.3])
    s = reset(solvers.make("nullspace", gains=[0.1, 0.5, 0.1]), k, q)
    J = task(k, q)
    V = np.array([0.03, -0.02])
    z = 2 * np.array([0.1, 0.5, 0.1]) * (q - k.home)
    Jp = np.linalg.pinv(J)
    np.testing.assert_allclose(s.step(J, V, q), Jp @ V + (Jp @ J - np.eye(3)) @ z, atol=1e-12)


def test_nullspace_lowers_the_posture_cost_against_pinv():
    """On planar3, same targets and starts: nullspace ends with a lower posture cost than pinv on most targets."""
    k = kin("planar3")
    rng = np.random.default_rng(8)
    ns = solvers.make("nullspace", gains=[0.1, 0.5, 0.1])
    pv = solvers.make("pinv")
    lower, solved = 0, 0
    for _ in range(20):
        target = Pose(*k.fk(k.robot.random_q(rng)))
        q0 = k.robot.random_q(rng)
        a = ns.solve(k, target, q0, tol_pos=1e-6)
        b = pv.solve(k, target, q0, tol_pos=1e-6)
        if not (a.success and b.success):
            continue
        solved += 1
        lower += ns.posture_cost(a.q) < ns.posture_cost(b.q)
    assert solved >= 12
    assert lower >= 0.8 * solved


def test_alt_jacobian_columns_use_the_goal():
    """J_alt[:3, i] = w_i x (G - p_i) (p_i the joint's anchor, from the chain) and J_alt[3:] = J[3:]."""
    k = kin("panda")
    chain = k.robot.chain()
    q = k.home + 0.2
    G = np.array([0.4, -0.3, 0.6])
    p, R, J6 = k.fk_jacobian(q)
    e6 = np.concatenate((G - p, np.zeros(3)))
    s = reset(solvers.make("alt-jacobian"), k, q)
    Ja = s.jacobian_for(J6, e6)
    _, _, axes, anchors = chain._walk(q[None], True)
    for i in range(k.dof):
        np.testing.assert_allclose(Ja[:3, i], np.cross(axes[0, i], G - anchors[0, i]), atol=1e-10)
    np.testing.assert_allclose(Ja[3:], J6[3:], atol=0)


def test_alt_jacobian_converges_on_reachable_planar_targets():
    """alt-jacobian reaches seeded reachable planar3 targets from home (the method's own test)."""
    k = kin("planar3")
    rng = np.random.default_rng(9)
    s = solvers.make("alt-jacobian")
    results = [s.solve(k, Pose(*k.fk(k.robot.random_q(rng))), k.home) for _ in range(20)]
    assert sum(r.success for r in results) >= 16


def test_transpose_with_small_alpha_decreases_the_error_monotonically():
    """dq = alpha J^T V with a small fixed alpha: |e| falls at every iteration (planar3 and panda position)."""
    rng = np.random.default_rng(10)
    for name, alpha in (("planar3", 0.05), ("panda", 0.05)):
        k = kin(name)
        for _ in range(3):
            target = Pose(*k.fk(k.robot.random_q(rng)))
            res = solvers.make("jacobian-transpose", alpha=alpha, limits="ignore").solve(k, target, k.home,
                                                                                         max_iters=60)
            err = np.hypot(res.history[:, 0], res.history[:, 1])
            assert np.all(np.diff(err) < 0), name


def test_transpose_auto_alpha_is_the_formula_and_reduces_the_error_each_step():
    """alpha = <V, J J^T V> / <J J^T V, J J^T V>, and with it the error falls at every step (targets ~0.3 rad away)."""
    k = kin("planar2")
    q = np.array([0.2, 1.2])
    J = task(k, q)
    V = np.array([0.05, -0.02])
    JJV = J @ J.T @ V
    alpha = (V @ JJV) / (JJV @ JJV)
    s = solvers.make("jacobian-transpose")
    reset(s, k, q)
    np.testing.assert_allclose(s.step(J, V, q), alpha * J.T @ V, rtol=1e-12)
    rng = np.random.default_rng(11)
    free = solvers.make("jacobian-transpose", limits="ignore")
    for name in ("planar2", "planar3"):
        kk = kin(name)
        for _ in range(5):
            target = Pose(*kk.fk(kk.home + rng.normal(scale=0.3, size=kk.dof)))  # within the linear regime
            res = free.solve(kk, target, kk.home, max_iters=40)
            assert np.all(np.diff(res.history[:, 0]) < 0)


def test_transpose_reports_singular_when_the_error_is_orthogonal_to_every_motion():
    """Stretched planar2 and a target straight ahead: J^T e = 0, status 'singular'."""
    res = solvers.make("jacobian-transpose").solve(kin("planar2"), Pose([2.5, 0.0, 0.0]), np.zeros(2))
    assert res.status == "singular"
    assert res.message == "J^T e = 0: the error is orthogonal to every joint motion"
