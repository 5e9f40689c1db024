"""The protocols: how many searches every solver gets for a target, from which starts, and how they are
run and timed.

A *search* is one attempt from one start configuration, of at most ``max_iters`` iterations (the
per-search cap, ``--max-iters``, the same for every solver and recorded once in run.json). Every
search of every solver starts from one seeded sequence of start configurations (:func:`starts`):
the trial's own start first, then configurations drawn uniformly inside the limits from (trial
seed, k). The protocols (``--protocol``):

``single``
    One search from the trial's start, run to the cap: a solver's own restarts are off, and a rule
    that abandons a stalled search (lm-fast's) may end one only where a later search exists, so it
    does not end this one. It compares the methods' own convergence.
``searches`` (the default)
    Every solver gets the same number of searches (``--searches N``) from the same starts, until the
    first that succeeds. A solver with a restart loop of its own that takes a start sequence
    (``Solver.takes_starts``: lm-fast, restarts) gets all N starts in one call and makes at most N
    searches of at most the cap each (``Solver.for_searches``); the harness restarts any other
    solver one search per call (rtb-lm too: its ``ik_LM`` takes one start). Deterministic, so its
    success rules can be exact in CI.
``time``
    Every solver gets the same wall-clock budget per target (``--budget-ms``) and the same starts,
    searched until one succeeds or the budget is spent: one search per call, or, for a solver that
    takes starts, ``TIME_CHUNK`` starts per call with the budget left as its deadline. A success
    found by a call that ended past the budget is a failure, status ``over_budget``. It is what a user
    gets in practice; it varies with the machine's load, so gates never use it for exact rules.

Every protocol stops early, for every solver alike, where no search can succeed: a target that
the reach certificate (:func:`solvers.restarts.reach_bound`, a strict bound on the distance of
the end effector from the shoulder) proves unreachable gets one search.

Success of a search is the harness's own re-check (:mod:`harness.task.check`): the pose within
tolerance and q inside the joint limits. A trial keeps the first search that succeeded, else the
best answer over its searches: inside the limits before outside, then the lowest
max(pos_err / tol_pos, rot_err / tol_rot) by the re-check (a solver that runs its searches in one
call returns its own best by the same measure). Only the solver's call is timed
(``Solver.prepare``); drawing the starts, converting and re-checking happen outside the clock.
The times of a trial's searches add up in ``time_s`` (and the ``time`` budget counts them, not
the harness's work between them), their iterations in ``iterations``. A frame of a path (the
trajectory suite) is one search warm-started from the previous frame's answer, in every protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solvers.restarts import reach_bound

from .config import RunConfig
from .timing import one_line, timed

MANIPULABILITY_ITERATES = 100  # at most this many iterates (evenly spaced) of the kept search are measured


TIME_CHUNK = 8  # starts per call under the time protocol for a solver that takes a start sequence


def start(robot, trial_seed: int, k: int) -> np.ndarray:
    """Start configuration of search ``k`` >= 1 of a trial: uniform inside the limits, from (trial seed, k)."""
    return robot.random_q(np.random.default_rng([trial_seed, k]))


def starts(robot, q0, trial_seed: int, k0: int, m: int) -> np.ndarray:
    """(m, dof) the starts of searches k0 .. k0 + m - 1 of a trial: q0 for search 0, else :func:`start`."""
    return np.array([np.asarray(q0, dtype=float) if k == 0 else start(robot, trial_seed, k)
                     for k in range(k0, k0 + m)], dtype=float)


def search_seed(trial_seed: int, k: int) -> int:
    """The seed handed to the solver for search ``k`` (the trial seed for the first)."""
    return trial_seed if k == 0 else int(np.random.default_rng([trial_seed, k, 1]).integers(0, 2**62))


@dataclass
class Searched:
    """The outcome of a trial's searches for one target.

    Attributes:
        res: the result kept: the first search that succeeded, else the best answer (see the module);
            None when a call raised.
        check: its re-check (None when unusable, or when the solver gave no answer of its own).
        error: why the result is unusable or the call failed ("" when fine).
        elapsed: the timed calls' time, summed [s].
        iterations: the searches' iterations, summed.
        searches: searches made.
        history: the first call's history (the method's own convergence from the trial's start).
        max_dq_raw: the largest step any search asked for before a cap [rad]; None when not exposed.
        over_budget: (time protocol) the success came from a call that ended past the budget.
    """

    res: object = None
    check: object = None
    error: str = ""
    elapsed: float = 0.0
    iterations: int = 0
    searches: int = 0
    history: np.ndarray | None = None
    max_dq_raw: float | None = None
    over_budget: bool = False

    @property
    def ok(self) -> bool:
        return self.check is not None and self.error == ""


class Searcher:
    """Runs one solver's searches for targets of one robot under the run's protocol.

    Args:
        solver: the solver as configured (its own parameters).
        kin: the solver's kinematics object.
        checker: the harness's re-check (:class:`harness.task.check.Checker`).
        cfg: the run's configuration (protocol, searches, budget, tolerances, cap, timeout).
        tick: called before every timed call (a watchdog's clock).
        record: ask the solver for its iteration history (``ikbench bench`` times solves as users make
            them, without).
    """

    def __init__(self, solver, kin, checker, cfg: RunConfig, tick, record: bool = True):
        self.kin, self.checker, self.cfg, self.tick = kin, checker, cfg, tick
        self.record = record
        self.robot = checker.robot
        self.solver = solver
        self.timeout_ns = int(cfg.timeout * 1e9)
        self.cap = cfg.max_iters
        self.single = solver.for_searches(1, self.cap)
        many = {"searches": cfg.searches, "time": TIME_CHUNK}.get(cfg.protocol, 1)
        self.many = solver.for_searches(many, self.cap) if solver.takes_starts and many > 1 else None
        self.many_n = many if self.many is not None else 1
        bound = reach_bound(self.robot.chain())
        self._bound = bound
        self._rows = [r for r in self.robot.task_rows if r < 3]

    def certified_unreachable(self, target) -> bool:
        """The reach certificate proves that no configuration reaches the target's position."""
        if self._bound is None:
            return False
        c, B = self._bound
        d = target.p[self._rows] - c[self._rows]
        return math.sqrt(float(d @ d)) - B > self.cfg.tol_pos

    def _call(self, solver, target, q0, max_iters, seed, budget_ns, starts=None):
        """(IKResult or None, error text, elapsed [s]) of one timed call."""
        try:
            extra = {} if starts is None else {"starts": starts}  # only a solver that takes_starts gets them
            call, finish = solver.prepare(self.kin, target, q0, self.cfg.tol_pos, self.cfg.tol_rot, max_iters,
                                          seed=seed, record=self.record, **extra)
        except Exception as e:
            return None, one_line(e), 0.0
        raw, err, elapsed = timed(call, budget_ns, self.tick)
        if err:
            return None, err, elapsed
        try:
            return finish(raw), "", elapsed
        except Exception as e:
            return None, f"solver result unusable: {one_line(e)}", elapsed

    def _score(self, chk) -> tuple[bool, float]:
        """The order of answers: inside the limits first, then the lowest error in tolerances."""
        cfg = self.cfg
        return (not chk.within_limits, max(chk.pos_err / cfg.tol_pos, chk.rot_err / cfg.tol_rot))

    def run(self, target, q0, trial_seed: int, warm: bool = False) -> Searched:
        """The searches for ``target`` from ``q0`` (``warm``: a frame of a path, one search from the last answer)."""
        cfg = self.cfg
        out = Searched()
        one = warm or cfg.protocol == "single" or self.certified_unreachable(target)
        n = 1 if one else (cfg.searches if cfg.protocol == "searches" else math.inf)
        per_call = 1 if one or self.many is None else self.many_n
        solver = self.single if per_call == 1 else self.many
        timed_budget = cfg.protocol == "time" and not warm
        budget_s = cfg.budget_ms * 1e-3
        best = None
        k = 0
        while k < n:
            m = int(min(per_call, n - k))
            budget_ns = self.timeout_ns
            if timed_budget:
                left = budget_s - out.elapsed
                if k and left <= 0:
                    break
                budget_ns = max(1, min(budget_ns, int(left * 1e9)))
            if m == 1:
                qk = np.array(q0, dtype=float) if k == 0 else start(self.robot, trial_seed, k)
                res, err, elapsed = self._call(solver if per_call == 1 else self.single, target, qk, self.cap,
                                               search_seed(trial_seed, k), budget_ns)
            else:
                S = starts(self.robot, q0, trial_seed, k, m)
                variant = solver if m == per_call else solver.for_searches(m, self.cap)
                res, err, elapsed = self._call(variant, target, S[0], m * self.cap, search_seed(trial_seed, k),
                                               budget_ns, S)
            out.elapsed += elapsed
            out.searches += min(m, 1 + (res.restarts if res is not None else 0))
            k += m
            if err:
                out.res, out.check, out.error = None, None, err
                break
            why = self.checker.invalid(res.q, res.status)
            out.iterations += int(res.iterations)
            if out.history is None:
                out.history = res.history
            if res.max_dq_raw is not None:
                out.max_dq_raw = max(out.max_dq_raw or 0.0, float(res.max_dq_raw))
            if why:
                out.res, out.check, out.error = res, None, why
                break
            chk = self.checker.check(target, res.q, manipulability=self.record) if res.answered else None
            if chk is not None and chk.within_limits and chk.pose_ok(cfg.tol_pos, cfg.tol_rot):
                out.res, out.check, out.error = res, chk, ""
                out.over_budget = timed_budget and out.elapsed > budget_s
                return out
            if best is None or (chk is not None and (best[1] is None or self._score(chk) < self._score(best[1]))):
                best = (res, chk)
            if res.status in ("error", "timeout"):
                break
        if out.error == "" and best is not None:
            out.res, out.check = best
        return out

    def min_manipulability(self, searched: Searched) -> float:
        """The smallest manipulability along the kept search's iterates (evenly spaced, at most
        MANIPULABILITY_ITERATES, and the returned q); at the returned q alone where the solver
        does not record its iterates."""
        m = searched.check.manipulability
        its = getattr(searched.res, "iterates", None)
        if its is not None and len(its):
            idx = np.unique(np.linspace(0, len(its) - 1, min(len(its), MANIPULABILITY_ITERATES)).round().astype(int))
            manip = self.checker.kin.manipulability
            m = min(m, min(manip(its[i]) for i in idx))
        return m

