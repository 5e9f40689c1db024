"""Property-based tests (hypothesis): random robots, starts and targets, near-singular and unreachable ones included.

Every own solver returns a finite q with a status from STATUSES, keeps the limits when it claims to
(limits "clamp" or "wrap", and qp always), never reports an unreachable target as a success, and the
damped methods keep each step within their documented bounds.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robots
import solvers
from robots import Pose

ROBOTS = robots.names()
OWN = [n for n in solvers.names() if not solvers.get_class(n).peer]
# Configurations at (or next to) a singularity of each arm: the joints set here, the others random.
SINGULAR = {
    "planar2": {1: 0.0},                  # stretched
    "planar3": {1: 0.0, 2: 0.0},          # stretched
    "ur5e": {4: 0.0},                     # wrist: axes 4 and 6 aligned
    "panda": {3: -0.0698, 5: 0.0175},     # elbow at its stretched limit, wrist near aligned
    "iiwa7": {1: 0.0, 3: 0.0, 5: 0.0},    # straight up: axes 1, 3, 5, 7 aligned
    "iiwa14": {1: 0.0, 3: 0.0, 5: 0.0},   # the same
    "gen3": {1: 0.0, 3: 0.0, 5: 0.0},     # straight up: axes 1, 3, 5, 7 aligned
    "ur5e-rail": {5: 0.0},                # the ur5e's wrist: axes 5 and 7 aligned
    "scara": {1: 0.0},                    # stretched
}
def SETTINGS(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


@functools.cache
def kin(name: str):
    return robots.load(name).kinematics()


@st.composite
def problems(draw):
    """(kinematics, target, q0, kind): kind is 'reachable', 'near-singular' or 'unreachable'."""
    name = draw(st.sampled_from(ROBOTS))
    k = kin(name)
    lo, hi = k.joint_limits[:, 0], k.joint_limits[:, 1]
    unit = st.floats(0.0, 1.0, allow_nan=False)

    def config():
        return lo + (hi - lo) * np.array(draw(st.lists(unit, min_size=k.dof, max_size=k.dof)))

    kind = draw(st.sampled_from(["reachable", "near-singular", "unreachable"]))
    qt = config()
    if kind == "near-singular":
        eps = draw(st.floats(0.0, 1e-3))
        for j, v in SINGULAR[name].items():
            qt[j] = min(hi[j], max(lo[j], v + eps))
    p, R = k.fk(qt)
    if kind == "unreachable":
        d = p.copy() if not k.position_only else np.array([p[0], p[1], 0.0])
        d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0, 0.0])
        p = p + 4.0 * d  # 4 m further out: beyond every arm's reach (all reach < 2.5 m)
    q0 = config()
    if draw(st.booleans()):  # start at the singular configuration itself
        for j, v in SINGULAR[name].items():
            q0[j] = min(hi[j], max(lo[j], v))
    return k, Pose(p, R), q0, kind


def _claims_limits(solver) -> bool:
    if solver.name == "qp":
        return True
    if solver.name == "restarts":
        return _claims_limits(solver.inner_solver)
    limits = solver.params.get("limits")
    return limits in ("clamp", "wrap")


@SETTINGS(150)
@given(problem=problems(), name=st.sampled_from(OWN), seed=st.integers(0, 2**32 - 1))
def test_any_solver_returns_finite_q_in_limits_and_no_false_success(problem, name, seed):
    """Finite q, a valid status, limits kept when the solver keeps them, an unreachable target never a success."""
    k, target, q0, kind = problem
    solver = solvers.make(name, count=3) if name == "restarts" else solvers.make(name)
    if not solver.supports(k)[0]:
        return
    res = solver.solve(k, target, q0, max_iters=30, seed=seed)
    assert np.all(np.isfinite(res.q)) and res.q.shape == (k.dof,)
    assert res.status in solvers.STATUSES
    if res.answered:
        assert math.isfinite(res.pos_err) and math.isfinite(res.rot_err)
    else:  # a closed form without a solution has no answer of its own: NaN errors, never a success
        assert not res.success and math.isnan(res.pos_err) and math.isnan(res.rot_err)
    if _claims_limits(solver):
        assert k.within_limits(res.q)
    if kind == "unreachable":
        assert not res.success


def _bound(solver, J, e):
    """The documented bound on the step of a damped method: (kind, value)."""
    n = float(np.linalg.norm(e))
    if solver.name == "dls":
        return "norm", n / (2 * solver.damping)
    if solver.name == "dls-adaptive":
        return "norm", n * solver.gain_bound()
    if solver.name == "sdls":
        return "max", solver.gamma_max
    if solver.name == "lm":  # W_E = I: |dq| <= |e| / (2 sqrt(E + w_bar))
        return "norm", n / (2 * math.sqrt(0.5 * n * n + solver.bias))
    raise AssertionError(solver.name)


@SETTINGS(80)
@given(problem=problems(), name=st.sampled_from(["dls", "dls-adaptive", "sdls", "lm", "qp"]))
def test_damped_methods_keep_every_step_within_their_bounds(problem, name):
    """dls |dq| <= |e|/(2 lambda); dls-adaptive |dq| <= |e| gain_bound; sdls max|dq| <= gamma_max;
    lm |dq| <= |e|/(2 sqrt(E + w_bar)); qp |dq_i| <= v_i dt and q + dq within the limits."""
    k, target, q0, _ = problem
    solver = solvers.make(name)
    steps = []
    inner = solver.step

    def recorded(J, e, q):
        dq = inner(J, e, q)
        steps.append((J.copy(), e.copy(), q.copy(), np.array(dq, copy=True)))
        return dq

    solver.step = recorded
    solver.solve(k, target, q0, max_iters=25)
    lo, hi = k.joint_limits[:, 0], k.joint_limits[:, 1]
    for J, e, q, dq in steps:
        assert np.all(np.isfinite(dq))
        if name == "qp":
            assert np.all(np.abs(dq) <= k.velocity_limits * solver.dt + 1e-9)
            assert np.all(q + dq >= lo - 1e-9) and np.all(q + dq <= hi + 1e-9)
            continue
        kind, b = _bound(solver, J, e)
        size = float(np.max(np.abs(dq))) if kind == "max" else float(np.linalg.norm(dq))
        assert size <= b * (1 + 1e-9) + 1e-15, (name, size, b)
