"""Random restarts around any registered solver, as TRAC-IK and the Robotics Toolbox do."""

from __future__ import annotations

import functools
import math
import time

import numpy as np

from robots.errors import InputError, UnknownNameError

from .base import REGISTRY, IKResult, Param, Solver, positive_int, positive_or_inf, register
from .limits import FULL_TURN, full_turn_hinges

RESTARTS_COUNT = 100
"""Default largest number of restarts after the first attempt (the Robotics Toolbox's slimit)."""
ATTEMPT_ITERS = 60
"""Default iteration cap of one attempt: lm converges within 40 iterations on 90% of the Panda's
reachable targets from random starts when it converges at all, so a longer attempt mostly waits
at a joint limit that a fresh start escapes."""


PATIENCE = 20
"""Default number of consecutive attempts without a better minimum after which the search ends as
"unreachable" (when the best error is still over ``FAR`` tolerances). Chosen on restarts(lm) from
random starts at 1e-5 m / 1e-4 rad: on 1500 reachable panda, ur5e and iiwa7 targets the longest run
of non-improving attempts before a success was 11 (a panda target that needed 22 attempts)."""
PATIENCE_RTOL = 0.01
"""An attempt improves on the best when its score is below (1 - PATIENCE_RTOL) times the best's."""
FAR = 100.0
"""The patience stop applies only while the best score max(pos_err / tol_pos, rot_err / tol_rot) exceeds this."""


@functools.lru_cache(maxsize=64)
def reach_bound(chain) -> tuple[np.ndarray, float] | None:
    """A point c (3,) [m] and a radius B [m] with |p_ee(q) - c| <= B for every q; None if the chain has a slide.

    c is the projection of joint 2's anchor on joint 1's axis (joint 1's anchor for a one-joint
    chain), and, with o_k the anchor of hinge k and s the end-effector site,

        B = |o_2 - c| + sum_{k=2}^{n-1} |o_{k+1} - o_k| + |s - o_n|.

    Each term is the same in every configuration: o_{k+1} and o_k are both fixed to the body
    that hinge k turns about an axis through o_k (and c is a fixed point of joint 1's axis), so
    the triangle inequality bounds the distance. A slide changes such a distance, so no bound.
    Computed at the reference configuration qpos0, by walking ``chain.links``.
    """
    P, R = np.zeros(3), np.eye(3)
    anchors, axes = [], []
    for link in chain.links:
        P = P + R @ link.pos
        R = R @ link.R
        if link.joint == "slide":
            return None
        if link.joint == "hinge":  # at qpos0 the joint adds no motion
            anchors.append(P + R @ link.anchor)
            axes.append(R @ link.axis)
    if not anchors:
        return None
    ee = P + R @ chain.site_pos
    a1, x1 = anchors[0], axes[0]
    c = a1 if len(anchors) < 2 else a1 + x1 * float((anchors[1] - a1) @ x1)
    pts = [c] + anchors[1:] + [ee]
    B = float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])))
    c.setflags(write=False)
    return c, B


def _count_ok(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 0


@register
class Restarts(Solver):
    """Reruns an inner solver from fresh random configurations until it succeeds or a budget runs out.

    Attempt 0 starts from q0; attempt k >= 1 from ``starts[k]`` when a sequence of starts is given
    (``solve(..., starts=S)``, as the harness's protocols give theirs), else from a configuration drawn
    uniformly within the joint limits by ``numpy.random.default_rng(seed)``, so the same seed gives the
    same sequence.
    Each attempt runs the inner solver with min(max_iters, ``attempt_iters``) iterations (per
    attempt, as the Robotics Toolbox's ``ilimit``), a seed drawn from the same generator, and a deadline that is the
    earlier of the caller's ``deadline_ns`` and the start plus ``time_budget``. The loop stops at
    the first success, after ``count`` restarts, when the time is up, when the inner solver
    reports "unreachable" (a proof that no start helps, e.g. the analytic solver's), or with
    status "unreachable" on one of two early stops for targets outside the workspace:

    * reach certificate (``reach_check=True``, all-hinge chains only): after the first attempt,
      when the target position lies farther than B + tol_pos from c (see :func:`reach_bound`;
      distance over the task's position rows), no configuration comes within tol_pos: a proof.
    * patience (``patience`` = k > 0): k consecutive attempts without a better minimum (score
      below (1 - PATIENCE_RTOL) times the best) while the best is over FAR tolerances. Not a
      proof: k fresh random starts in a row found nothing better, so the target is almost surely
      outside the workspace. On reachable targets a success comes much sooner (see PATIENCE).

    The result: the successful attempt, or else the best one (smallest max(pos_err / tol_pos,
    rot_err / tol_rot)); ``iterations`` is the total over all attempts; ``restarts`` the
    attempts after the first; ``history`` every attempt's rows in order (each non-final
    attempt without its last, step-less row, so it has iterations + 1 rows). Status: "converged",
    "timeout" when the caller's deadline ended the search, "unreachable" after an early stop, else
    the best attempt's status (with
    "timeout" read as "max_iters" when it was ``time_budget`` that cut it).

    With ``closest=True`` a success does not end the search: the attempts go on within the same
    budget and the result is the successful attempt whose q (each full-turn hinge moved by whole
    turns toward q0 within the limits, the same pose) is nearest q0 in joint distance.

    Parameters: ``inner`` (a registered solver's name other than "restarts"), ``inner_params``
    (a dict of the inner solver's parameters, validated by it), ``count`` (restarts, >= 0),
    ``attempt_iters`` (> 0), ``time_budget`` [s] (> 0, inf for none), ``reach_check`` (bool),
    ``patience`` (>= 0, 0 disables) and ``closest`` (bool).
    """

    name = "restarts"
    description = "reruns an inner solver (default lm) from seeded random starts until it succeeds"
    family = "differential"  # its default inner solver's; a configured one takes its inner solver's family
    takes_starts = True
    PARAMS = {
        "inner": Param("lm", lambda x: isinstance(x, str), "the name of a registered solver other than 'restarts'",
                       "the solver to restart"),
        "inner_params": Param(None, lambda x: x is None or isinstance(x, dict), "None or a dict of the inner "
                              "solver's parameters", "parameters passed to the inner solver"),
        "count": Param(RESTARTS_COUNT, _count_ok, "an integer >= 0",
                       "largest number of restarts after the first attempt"),
        "attempt_iters": Param(ATTEMPT_ITERS, positive_int, "an integer > 0",
                               "iteration cap of one attempt (at most max_iters)"),
        "time_budget": Param(math.inf, positive_or_inf, "> 0 [s] (inf for none)",
                             "wall-time budget of the whole search [s]"),
        "reach_check": Param(True, lambda x: isinstance(x, bool), "True or False",
                             "end as 'unreachable' when the target lies beyond the chain's reach bound"),
        "patience": Param(PATIENCE, _count_ok, "an integer >= 0 (0 disables)",
                          "end as 'unreachable' after this many attempts without a better minimum"),
        "closest": Param(False, lambda x: isinstance(x, bool), "True or False",
                         "search on after a success and return the successful q nearest q0"),
        "collision_free": Param(False, lambda x: isinstance(x, bool), "True or False",
                                "an attempt that converged in collision (kin.collision) is a failed attempt: the "
                                "next starts"),
    }

    def validate(self):
        if self.collision_free and self.closest:
            raise InputError(f"solver {self.name!r}: collision_free=True with closest=True is not supported "
                             "(give one of them)")
        if self.inner == self.name:
            raise InputError(f"solver {self.name!r}: inner={self.inner!r} is invalid; valid: "
                             f"{self.PARAMS['inner'].valid}")
        if self.inner not in REGISTRY:
            raise UnknownNameError("inner solver", self.inner, [n for n in REGISTRY if n != self.name])
        self._inner = REGISTRY[self.inner](**(self.inner_params or {}))
        self.family = self._inner.family

    @property
    def inner_solver(self) -> Solver:
        """The configured inner solver."""
        return self._inner

    def supports(self, kin):
        return self._inner.supports(kin)

    def for_searches(self, searches: int, cap: int):
        """At most ``searches`` attempts (``count=searches - 1``) of at most ``cap`` iterations each
        (``attempt_iters=cap``), its inner solver set to one search of the cap."""
        variant = type(self)(**dict(self.params, count=searches - 1, attempt_iters=cap))
        variant._inner = self._inner.for_searches(1, cap)
        return variant

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None, starts=None):
        rng = np.random.default_rng(seed)
        if starts is not None:
            starts = np.asarray(starts, dtype=float)
            if starts.ndim != 2 or starts.shape[1] != kin.dof or not np.all(np.isfinite(starts)):
                raise InputError(f"starts must be (m, {kin.dof}) finite numbers, got shape {starts.shape}")
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        start = time.perf_counter_ns()
        budget_end = start + int(self.time_budget * 1e9) if math.isfinite(self.time_budget) else None
        if budget_end is None:
            dl = deadline_ns
        else:
            dl = budget_end if deadline_ns is None else min(deadline_ns, budget_end)
        inner = self._inner
        per_attempt = min(max_iters, self.attempt_iters)
        best, best_score = None, math.inf
        total, hists, attempts = 0, [], 0
        caller_timeout = False
        qk = np.array(q0, dtype=float)
        beyond = 0.0  # how far the target lies outside the reach bound [m] (0: inside or no bound)
        if self.reach_check:
            rb = reach_bound(kin.robot.chain())
            if rb is not None:
                rows = [r for r in kin.task_rows if r < 3]
                d = target.p[rows] - rb[0][rows]
                beyond = math.sqrt(float(d @ d)) - rb[1]
        certified = beyond > tol_pos
        stale, ref_score, stop_why = 0, math.inf, ""
        closest = self.closest
        if closest:
            q_start = np.array(q0, dtype=float)
            turns = full_turn_hinges(kin)
            best_q, best_d = None, math.inf
        cm = kin.collision if self.collision_free else None
        if cm is not None and not cm.active:
            cm = None
        collided = None  # collision_free: the first attempt that converged in collision
        while True:
            sub_seed = int(rng.integers(0, 2**63 - 1))
            res = inner.solve(kin, target, qk, tol_pos, tol_rot, per_attempt, seed=sub_seed, record=record,
                              deadline_ns=dl)
            if cm is not None and res.success and cm.collides(res.q):  # the solver's own check, inside its solve
                if collided is None:
                    collided = res
                res = IKResult(q=res.q, success=False, iterations=res.iterations, pos_err=res.pos_err,
                               rot_err=res.rot_err, status="max_iters", history=res.history, restarts=res.restarts,
                               message="converged in collision", max_dq_raw=res.max_dq_raw, iterates=res.iterates)
            attempts += 1
            total += res.iterations
            if record and res.history is not None:
                hists.append(res.history)
            score = max(res.pos_err / tol_pos, res.rot_err / tol_rot)
            if closest and res.success:
                qc = _toward(res.q, q_start, lo, hi, turns)
                d = float(np.linalg.norm(qc - q_start))
                if best is None or not best.success or d < best_d:
                    best, best_score, best_q, best_d = res, score, qc, d
            elif not (closest and best is not None and best.success) and (
                    res.success or best is None or score < best_score):
                best, best_score = res, score
            if (res.success and not closest) or res.status == "unreachable":
                break
            if certified:
                stop_why = f"the target lies {beyond:.6g} m beyond the reach bound of the chain"
                break
            if score < ref_score * (1.0 - PATIENCE_RTOL):
                stale, ref_score = 0, score
            else:
                stale += 1
            if self.patience and stale >= self.patience and best_score > FAR:
                stop_why = (f"{stale} attempts without a better minimum; the target is almost surely outside the "
                            f"workspace")
                break
            now = time.perf_counter_ns()
            if deadline_ns is not None and now > deadline_ns:
                caller_timeout = True
                break
            if attempts > self.count or (budget_end is not None and now > budget_end):
                break
            qk = np.clip(starts[attempts], lo, hi) if starts is not None and attempts < len(starts) else rng.uniform(lo, hi)
        if collided is not None and not best.success:  # the pose was met, in collision only: keep that answer
            best = collided
            status, message = "max_iters", f"no collision-free success in {attempts} attempt(s); the first answer " \
                                           "that converged (in collision) is kept"
            q = best.q.copy()
            hist = np.concatenate([h[:-1] for h in hists[:-1]] + [hists[-1]]) if record and hists else None
            return IKResult(q=q, success=False, iterations=total, pos_err=best.pos_err, rot_err=best.rot_err,
                            status=status, history=hist, restarts=attempts - 1, message=message,
                            max_dq_raw=best.max_dq_raw, iterates=best.iterates)
        if best.success:
            status, message = "converged", best.message
        elif caller_timeout:
            status, message = "timeout", "per-solve time budget exceeded"
        elif stop_why:
            status, message = "unreachable", f"no success in {attempts} attempt(s): {stop_why}"
        else:
            status = "max_iters" if best.status == "timeout" else best.status
            message = f"no success in {attempts} attempt(s); best: {best.status}"
        hist = None
        if record and hists:
            hist = np.concatenate([h[:-1] for h in hists[:-1]] + [hists[-1]])
        q = best_q if closest and best.success else best.q.copy()
        return IKResult(q=q, success=best.success, iterations=total, pos_err=best.pos_err,
                        rot_err=best.rot_err, status=status, history=hist, restarts=attempts - 1, message=message,
                        max_dq_raw=best.max_dq_raw, iterates=best.iterates)


def _toward(q, q0, lo, hi, turns) -> np.ndarray:
    """A copy of q with each full-turn hinge in ``turns`` moved by whole turns toward q0 while it stays
    within [lo, hi] (the same pose)."""
    q = np.array(q, dtype=float)
    if turns is None:
        return q
    for i in turns:
        while q[i] - q0[i] > 0.5 * FULL_TURN and q[i] - FULL_TURN >= lo[i]:
            q[i] -= FULL_TURN
        while q0[i] - q[i] > 0.5 * FULL_TURN and q[i] + FULL_TURN <= hi[i]:
            q[i] += FULL_TURN
    return q
