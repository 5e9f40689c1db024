"""What the peers that return every solution of a pose share (EAIK, IK-Geo, frankik): the parameters
of a 7-joint arm's held joint, the per-value model cache, and the answer built from the solution set.

The answer (:meth:`SolutionSetPeer.answer`, after the clock): each solution the library returns as
exact (not least-squares) is moved joint by joint by whole turns to the representative nearest the
start, then into the limits where a whole turn gets it there; a solution with a joint that no whole
turn brings within the limits is dropped (the libraries know nothing of joint limits; this is the
closed form's ``limits="clamp"``), and so is a repeat (every joint within ``DUP_TOL``). What is left
is ``result.solutions``, nearest to the start (in joint distance) first, and ``result.q`` is the first.
When nothing is left, ``q`` is the library's own best answer: of every solution it returned (the
least-squares ones and those outside the limits), the one nearest the target by MuJoCo FK; when it
returned none, the start, and the message says so. Statuses: "converged" (the first solution within
tolerance), "singular" (it misses the tolerance: the library lost accuracy), "unreachable" (no exact
solution within the limits). One call is one iteration; the history has the start's and the answer's
errors.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from ..base import IKResult, Param
from ..limits import FULL_TURN
from ..loop import pose_errors
from robots.errors import InputError

from ._common import PeerSolver, import_peer

DUP_TOL = 1e-9
"""Two solutions whose joints all agree to DUP_TOL [rad] are one."""
LIMIT_TOL = 1e-12
"""A joint up to LIMIT_TOL [rad] outside a limit is clipped onto it."""
MODELS_KEPT = 8
"""Models of a 7-joint arm kept per robot, one per held value (the start's value changes per target)."""


def _joint_or_auto(x) -> bool:
    return x == "auto" or (isinstance(x, (int, np.integer)) and not isinstance(x, bool) and 1 <= x <= 7)


def _angle_or_none(x) -> bool:
    return x is None or (isinstance(x, (int, float, np.floating)) and not isinstance(x, bool) and math.isfinite(x))


HELD_PARAMS = {
    "fixed_joint": Param("auto", _joint_or_auto, "auto or a joint number 1..7",
                         "7-joint arms: the joint held fixed (auto: the first of 7, 3, 1, 2, 4, 5, 6 that the "
                         "library decomposes)"),
    "fixed_value": Param(None, _angle_or_none, "None (the start's value) or a finite angle [rad]",
                         "7-joint arms: the held joint's value"),
}


def admit(raw, q0, lo, hi) -> np.ndarray:
    """The solutions (k, dof) of ``raw`` (m, dof) that have a representative within the limits, each joint
    the one nearest q0 (moved by whole turns), repeats dropped, nearest to q0 first."""
    raw = np.asarray(raw, dtype=float).reshape(-1, len(q0))
    if not len(raw):
        return raw
    X = raw + FULL_TURN * np.round((q0 - raw) / FULL_TURN)  # exact where no turn is added
    X = np.where(X > hi + LIMIT_TOL, X - FULL_TURN, X)
    X = np.where(X < lo - LIMIT_TOL, X + FULL_TURN, X)
    ok = np.all(np.isfinite(X) & (X <= hi + LIMIT_TOL) & (X >= lo - LIMIT_TOL), axis=1)
    X = np.clip(X[ok], lo, hi)
    same = (np.abs(X[:, None, :] - X[None, :, :]).max(axis=2) <= DUP_TOL).tolist()
    keep = []
    for i, row in enumerate(same):
        if not any(row[j] for j in keep):
            keep.append(i)
    X = X[keep]
    return X[np.argsort(np.sum((X - q0) ** 2, axis=1), kind="stable")]


class SolutionSetPeer(PeerSolver):
    """Base of the adapters of libraries that return every solution of a pose (see the module).

    Subclasses implement ``_plan(kin) -> (plan, why)`` (what the library needs of the robot, checked
    against MuJoCo's FK, or None and why not), ``_model(plan, value)`` (the library's model with the held
    joint at ``value``; ``value`` None for a 6-joint arm) and ``prepare``; ``held(plan)`` gives the robot's
    joint index that is held (None for none)."""

    NEEDS_URDF = False
    LIBRARY = ""

    def __init__(self, **params):
        super().__init__(**params)
        self._plans: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def require(self, kin):
        """The plan of ``kin``'s robot for a solve: PeerUnavailableError with the pip command when the library
        is missing, InputError saying why when it does not apply to the robot."""
        for module in self.MODULES:
            import_peer(module, self.HINT, self.name)
        plan, why = self.plan_for(kin)
        if plan is None:
            raise InputError(f"solver {self.name!r} does not apply to {kin.robot.name}: {why}")
        return plan

    def plan_for(self, kin):
        """(plan, "") or (None, why), read once per robot."""
        got = self._plans.get(kin.robot)
        if got is None:
            ok, hint = self.available()
            if not ok:
                return None, hint
            try:
                got = self._plan(kin)
            except ValueError as e:
                got = (None, f"{self.LIBRARY} cannot take {kin.robot.name}: {e}")
            got = (got[0], got[1], {})  # and the models by held value
            self._plans[kin.robot] = got
        return got[0], got[1]

    def supports(self, kin):
        plan, why = self.plan_for(kin)
        return (plan is not None), why

    def model_at(self, kin, value):
        """The library's model of ``kin``'s robot with the held joint at ``value`` (built once per value, the
        last MODELS_KEPT values kept)."""
        plan, why, models = self._plans.get(kin.robot) or (None, None, None)
        if plan is None:
            plan, why = self.plan_for(kin)
            if plan is None:
                raise ValueError(why)
            models = self._plans[kin.robot][2]
        key = None if value is None else float(value)
        m = models.get(key)
        if m is None:
            if len(models) >= MODELS_KEPT:
                models.pop(next(iter(models)))
            m = models[key] = self._model(plan, key)
        return plan, m

    def held_value(self, kin, plan, q0) -> float | None:
        """The held joint's value for a solve from q0: ``fixed_value``, else q0's (within the limits)."""
        j = self.held(plan)
        if j is None:
            return None
        if getattr(self, "fixed_value", None) is not None:
            return float(self.fixed_value)
        lo, hi = kin.joint_limits[j]
        return float(min(hi, max(lo, float(q0[j]))))

    def solution_family(self, kin):
        plan, _ = self.plan_for(kin)
        if plan is None:
            return None
        j = self.held(plan)
        return ("pose",) if j is None else ("joint", j)

    def answer(self, kin, target, q0, raw, ls, tol_pos, tol_rot, record, note="") -> IKResult:
        """The IKResult of the library's solutions ``raw`` (m, dof) in the robot's joint order, with
        ``ls`` (m,) True for a least-squares (inexact) one (see the module)."""
        q0 = np.asarray(q0, dtype=float)
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        raw = np.asarray(raw, dtype=float).reshape(-1, kin.dof)
        ls = np.asarray(ls, dtype=bool).reshape(-1)
        S = admit(raw[~ls], q0, lo, hi)
        e0 = pose_errors(kin, target, q0) if record or not len(S) else None
        m = len(S)
        if m:
            q = S[0].copy()
            pe, re = pose_errors(kin, target, q)
            ok = pe <= tol_pos and re <= tol_rot
            status = "converged" if ok else "singular"
            msg = f"{m} solution(s)" + ("" if ok else "; the nearest misses the tolerances")
        else:
            finite = raw[np.all(np.isfinite(raw), axis=1)]
            if len(finite):
                errs = [pose_errors(kin, target, x) for x in finite]
                k = min(range(len(finite)), key=lambda i: errs[i][0] + errs[i][1])
                q, (pe, re) = finite[k].copy(), errs[k]
                msg = (f"no exact solution within the joint limits; q is the nearest to the target of the "
                       f"{len(finite)} {self.LIBRARY} returned")
            else:  # no answer of the library's own to report
                q, (pe, re) = q0.copy(), (math.nan, math.nan)
                msg = f"{self.LIBRARY} returned no solution"
            status = "unreachable"
        if note:
            msg += f"; {note}"
        hist = None
        if record:
            hist = np.array([[e0[0], e0[1], float(np.linalg.norm(q - q0))], [pe, re, 0.0]])
        return IKResult(q=q, success=status == "converged", iterations=1, pos_err=pe, rot_err=re, status=status,
                        history=hist, message=msg, solutions=S, answered=not math.isnan(pe))
