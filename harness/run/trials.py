"""One trial, in a worker: the searches under the run's protocol, the FK re-check, and the trials.csv row.

A trial depends only on (seed, robot, suite, index) and solvers get seeds derived from the
trial's, so the same arguments give the same rows apart from the time columns.

**Success** is the harness's re-check, never the solver's flag: the pose within tolerance AND
q inside the joint limits (to ``LIMIT_TOL``) AND, where the robot has a collision model, the answer
penetrating neither the arm itself nor the suite's scene (``--allow-collisions`` drops this part).
``pose_ok`` keeps the pose-only verdict, ``collision_ok`` the collision check of the answer kept, made
after the timed calls. The protocol's searches end at the first answer within tolerance and limits for
every solver alike; searching on past an answer in collision is a solver's own ability
(``collision_free=true`` of lm-fast and restarts, the collision constraints of qp and mink).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..rundir.io import vector_cell
from ..rundir.schema import TRIAL_COLUMNS
from ..task import suites
from ..task.branches import BranchOracle
from ..task.check import Checker
from .config import FRAME_TRIALS, SIM_FRAME_TRIALS, RunConfig
from .plan import Combo
from .protocol import Searcher, starts
from .timing import no_tick, one_line, timed


class Context:
    """A worker's objects for one robot x solver: the robot, the solver and its kinematics, the checker
    and the closed-form ground truth (:class:`~harness.task.branches.BranchOracle`).

    Args:
        robot: the robot's :class:`~harness.run.specs.RobotRef`.
        solver: the solver's :class:`~harness.run.specs.SolverSpec` (its parameters).
    """

    def __init__(self, robot, solver):
        self.robot = robot.load()
        self.kin = self.robot.kinematics()  # the solver's
        self.checker = Checker(self.robot)  # the harness's own, for the FK re-check
        self.branches = BranchOracle(self.robot, self.checker.kin)
        self.error = ""
        self.solver = None
        self.tick = no_tick  # called before every solve: a watchdog's hard time limit counts from it
        self._searcher = None
        self._envs = {}  # suite -> the reach environment of a sim suite, reused across its episodes
        self._truth = None  # the closed-form solution sets, made on the first solver that returns several
        self._suite = None  # the suite whose collision models are set (see use_suite)
        self.collision = None  # the harness's collision model of that suite (None: no collision geometry)
        try:
            self.solver = solver.make()
        except Exception as e:
            self.error = f"solver could not be constructed: {one_line(e)}"

    def use_suite(self, suite: str) -> None:
        """Set the collision models of ``suite`` (its scene's for a scene suite): the harness's, for the check
        of the answers, and a copy for the solver's kinematics (a collision-aware solver checks with it)."""
        if suite == self._suite:
            return
        cm = suites.collision_model(suite, self.robot)
        self.collision = cm if cm.active else None
        self.kin.collision = cm.copy()
        self._suite = suite

    def contact(self, q):
        """The collision check of an answer (None without collision geometry), after the timed calls."""
        return None if self.collision is None else self.collision.check(q)

    def searcher(self, cfg: RunConfig) -> Searcher:
        if self._searcher is None:
            self._searcher = Searcher(self.solver, self.kin, self.checker, cfg, lambda: self.tick())
        return self._searcher

    def solution_truth(self):
        """The robot's closed-form solution sets (:class:`~harness.task.solution_sets.SolutionTruth`), made once."""
        if self._truth is None:
            from ..task.solution_sets import SolutionTruth

            self._truth = SolutionTruth(self.robot, self.checker.kin)
        return self._truth

    def sim_env(self, suite: str, cfg: RunConfig):
        """The reach environment of sim suite ``suite`` in the run's mode, tolerances and control rate (the
        suite's own, for ``sim-servo``), made once."""
        if suite not in self._envs:
            from ..task.env import ReachEnv
            from ..task.paths import reach_steps

            hz = suites.control_hz(suite, cfg.control_hz)
            self._envs[suite] = ReachEnv(self.robot, suite, mode=cfg.sim, tol_pos=cfg.tol_pos, tol_rot=cfg.tol_rot,
                                         max_steps=reach_steps(1.0 / hz) if suite == "sim-reach" else None,
                                         start=cfg.start, control_hz=hz)
        return self._envs[suite]


@dataclass(frozen=True)
class TrialId:
    """A trial as far as a row needs it: its index and seed."""

    index: int
    seed: int


def trial_row(combo: Combo, trial, **kw) -> list:
    """A trials.csv row of ``trial``; what is not given is the row of a trial that failed with an error."""
    v = dict.fromkeys(TRIAL_COLUMNS)
    v.update(robot=combo.robot, solver=combo.solver, suite=combo.suite, trial=trial.index, seed=trial.seed,
             success=False, pose_ok=False, status="error", error="")
    v.update(kw)
    return [v[c] for c in TRIAL_COLUMNS]


def _times(elapsed, iterations, floor_s):
    per = elapsed / iterations if iterations else elapsed
    return {"time_s": elapsed, "time_per_iter_s": per, "time_norm": elapsed / floor_s if floor_s else None}


def _excess(ctx: Context, combo: Combo, target, pos_err: float) -> float | None:
    """On the unreachable suite: the position error above the suite's distance beyond the reach [m]."""
    if combo.suite != "unreachable":
        return None
    c = suites.constants(ctx.robot)
    return pos_err - max(0.0, float(np.linalg.norm(target.p - c["center"])) - c["reach"])


def _verdict(chk, cfg: RunConfig, contact=None) -> tuple[bool, bool]:
    """(success, pose_ok) of a re-check and the answer's collision check (None: no collision model)."""
    pose_ok = chk.pose_ok(cfg.tol_pos, cfg.tol_rot)
    collision_ok = contact is None or contact.ok or cfg.allow_collisions
    return pose_ok and chk.within_limits and collision_ok, pose_ok


def collision_cells(contact) -> dict:
    """The collision columns of one answer's check (all empty without a collision model)."""
    if contact is None:
        return {}
    return {"collision_ok": contact.ok, "self_collision": contact.self_collision,
            "env_collision": contact.env_collision, "min_distance": contact.min_distance}


def _collision_note(contact) -> str:
    where = "itself" if contact.self_collision else "the scene"
    a, b = (x.removeprefix("scene/") for x in contact.closest)
    return f"the answer is in collision with {where} ({a} and {b}, {contact.depth:.3g} m deep)"


def _note(res, chk, success: bool, pose_ok: bool, contact=None) -> str:
    """The error text of a point trial: empty on a success (whatever the solver's status said: the re-check
    decides), else why it failed."""
    if success:
        return ""
    if res.status in ("error", "timeout"):
        return res.message or res.status
    if pose_ok and not success and chk.within_limits and contact is not None and not contact.ok:
        return _collision_note(contact)
    if pose_ok and not success:
        return f"pose within tolerance but q outside the joint limits by {chk.limit_violation:.3g}"
    if res.success and not success:
        return "solver reported success; the FK re-check did not confirm it"
    return ""


def _ground_truth(ctx: Context, trial, chk, success: bool) -> dict:
    """branch and seed_gap of a successful answer on an arm with a closed form (else empty), measured
    after the timed calls."""
    if not (success and ctx.branches.applies):
        return {}
    b = ctx.branches.label(chk.q)
    return {"branch": b, "seed_gap": ctx.branches.nearest_gap(trial.target, chk.q, trial.q0, label=b)}


def _given(trial) -> dict:
    """The answer columns every row has: the trial's target poses (p then R row-major, one after the other
    for a path's frames) and its start."""
    poses = np.array([np.concatenate((t.p, np.asarray(t.R).ravel())) for t in trial.targets])
    return {"target": vector_cell(poses), "q_start": vector_cell(trial.q0)}
def _solution_set(ctx: Context, trial, res, cfg: RunConfig) -> dict:
    """solutions, wrong and missing of a solver that returns several solutions (else empty), measured after
    the timed calls against the closed form (:mod:`harness.task.solution_sets`)."""
    family = ctx.solver.solution_family(ctx.kin) if ctx.solver is not None else None
    if family is None:
        return {}
    from ..task.solution_sets import solution_metrics

    return solution_metrics(ctx.solution_truth(), ctx.checker, trial.target, res, family, cfg.tol_pos, cfg.tol_rot)


def point_row(ctx: Context, combo: Combo, trial, found, cfg: RunConfig, floor_s: float) -> list:
    """The trials.csv row of a one-target trial's searches (``protocol.Searched``)."""
    given = _given(trial)
    if found.res is None:
        return trial_row(combo, trial, time_s=found.elapsed, searches=found.searches or None, error=found.error,
                         **given)
    res = found.res
    if found.check is None and found.error == "" and not res.answered:  # failed, and the library kept no answer
        return trial_row(combo, trial, status=res.status, iterations=found.iterations, searches=found.searches,
                         error=res.message or "the solver returned no answer of its own", **given,
                         **_solution_set(ctx, trial, res, cfg), **_times(found.elapsed, found.iterations, floor_s))
    if found.check is None:
        return trial_row(combo, trial, time_s=found.elapsed, iterations=found.iterations, searches=found.searches,
                         error=found.error, **given)
    chk = found.check
    contact = ctx.contact(chk.q)
    success, pose_ok = _verdict(chk, cfg, contact)
    status, note = res.status, _note(res, chk, success, pose_ok, contact)
    if success and found.over_budget:
        success, status = False, "over_budget"
        note = (f"the answer came from a call that ended {1e3 * found.elapsed:.3g} ms into the "
                f"{cfg.budget_ms:g} ms budget")
    hist = res.history
    max_dq = float(np.max(hist[:, 2])) if hist is not None and len(hist) else None
    return trial_row(combo, trial, success=success, pose_ok=pose_ok, status=status, iterations=found.iterations,
                     searches=found.searches, pos_err=chk.pos_err, rot_err=chk.rot_err,
                     pos_err_excess=_excess(ctx, combo, trial.target, chk.pos_err), max_dq_norm=max_dq,
                     max_dq_raw=found.max_dq_raw, min_manipulability=ctx.searcher(cfg).min_manipulability(found),
                     limit_violation=chk.limit_violation, error=note, q_answer=vector_cell(chk.q), **given,
                     **_ground_truth(ctx, trial, chk, success), **_solution_set(ctx, trial, res, cfg),
                     **collision_cells(contact), **_times(found.elapsed, found.iterations, floor_s))


def run_point_trial(ctx: Context, combo: Combo, trial, cfg: RunConfig, floor_s: float):
    """(trials.csv row, histories rows, frames rows) of a one-target trial."""
    ctx.use_suite(combo.suite)
    found = ctx.searcher(cfg).run(trial.target, trial.q0, trial.seed)
    row = point_row(ctx, combo, trial, found, cfg, floor_s)
    hist = found.history
    hrows = []
    if found.check is not None and hist is not None and trial.index < cfg.history_trials:
        hrows = [[combo.robot, combo.solver, combo.suite, trial.index, i, float(h[0]), float(h[1]), float(h[2])]
                 for i, h in enumerate(np.asarray(hist, dtype=float))]
    return row, hrows, []


def batchable(ctx: Context, cfg: RunConfig) -> bool:
    """Whether ``--batch`` can solve this combination's point trials in one ``solve_batch`` call: one
    search per target (single), or all of a target's searches in one call of a solver that takes the
    protocol's starts (searches)."""
    s = ctx.searcher(cfg)
    return cfg.protocol == "single" or (cfg.protocol == "searches" and s.many is not None)


def run_batch_trials(ctx: Context, combo: Combo, trials, cfg: RunConfig, floor_s: float):
    """Rows of one-target trials solved together by one ``solve_batch`` call (``--batch``).

    The batch is timed alone with gc off, like a single solve; each trial's time_s is the batch's
    wall time divided by the batch size, so the time columns stay per solve. Each trial gets its own
    seed, so a result does not depend on how the trials were cut into units. Every returned q is
    re-checked with the harness's own FK, as in a single solve. A batch that raises costs only
    its own trials (each recorded with the error). Targets the reach certificate proves
    unreachable get one search, as in a single solve.
    """
    ctx.use_suite(combo.suite)
    s = ctx.searcher(cfg)
    rows: list = [None] * len(trials)
    groups = {}
    for b, t in enumerate(trials):
        one = cfg.protocol == "single" or s.certified_unreachable(t.target)
        groups.setdefault(one, []).append(b)
    for one, idx in groups.items():
        part = [trials[b] for b in idx]
        B = len(part)
        P = np.array([t.target.p for t in part], dtype=float)
        R = np.array([t.target.R for t in part], dtype=float)
        Q0 = np.array([t.q0 for t in part], dtype=float)
        seeds = [t.seed for t in part]
        extra = {}
        if one:
            solver, cap = s.single, s.cap
        else:
            solver, cap = s.many, s.many_n * s.cap
            extra["starts"] = np.array([starts(ctx.robot, t.q0, t.seed, 0, s.many_n) for t in part])
        solve_batch, kin, tp, tr = solver.solve_batch, ctx.kin, cfg.tol_pos, cfg.tol_rot
        batch, err, elapsed = timed(lambda deadline: solve_batch(kin, (P, R), Q0, tp, tr, cap, seed=seeds,
                                                                 deadline_ns=deadline, **extra),
                                    int(cfg.timeout * 1e9) * B, ctx.tick)
        per = elapsed / B
        if not err and (batch is None or len(batch) != B):
            err = f"solve_batch returned {0 if batch is None else len(batch)} results for {B} targets"
        for j, (b, t) in enumerate(zip(idx, part)):
            if err:
                rows[b] = trial_row(combo, t, time_s=per, error=err, **_given(t))
                continue
            res = batch[j]
            why = ctx.checker.invalid(res.q, res.status)
            found = _Found(res, None if why else ctx.checker.check(t.target, res.q), why, per, int(res.iterations),
                           1 + int(res.restarts), None, res.max_dq_raw)
            rows[b] = point_row(ctx, combo, t, found, cfg, floor_s)
    return [(row, [], []) for row in rows]


@dataclass
class _Found:
    """A batch result in the shape of ``protocol.Searched``."""

    res: object
    check: object
    error: str
    elapsed: float
    iterations: int
    searches: int
    history: object
    max_dq_raw: float | None
    over_budget: bool = False


def run_trajectory_trial(ctx: Context, combo: Combo, trial, cfg: RunConfig, floor_s: float):
    """A path tracked frame by frame with warm starts: one row, and one frames.csv row per frame.

    Each frame is one search from the previous frame's answer, in every protocol.
    success: every frame passes the re-check (pose and limits); pose_ok: every frame's pose.
    status: "converged" when every frame's solve converged, else the status of the first frame
    that did not. pos_err, rot_err and limit_violation: the largest over the frames; iterations
    and time: summed; max_dq_norm: the largest joint step |q_k - q_(k-1)| between consecutive
    frames (k >= 1); max_dq_raw: the largest step any frame's solve asked for;
    min_manipulability: the smallest over the frames' iterates. branch and seed_gap stay empty: each
    frame's branch (on an arm with a closed form, for a frame that passes) goes to frames.csv, and
    :func:`~harness.task.branches.count_flips` of them counts the path's configuration flips.
    """
    ctx.use_suite(combo.suite)
    s = ctx.searcher(cfg)
    q = np.array(trial.q0, dtype=float)
    total, iters = 0.0, 0
    contacts = []  # each frame's collision check (None without a collision model)
    status, note = "converged", ""
    ok = pose_all = True
    pos_max = rot_max = viol_max = 0.0
    manip_min = math.inf
    step_max = 0.0
    raw_max = None
    frows = []
    labels = []  # each frame's branch (None: no closed form, or the frame failed)
    answers = []  # each frame's answer
    given = _given(trial)
    for k, target in enumerate(trial.targets):
        found = s.run(target, q, trial.seed, warm=True)
        total += found.elapsed
        if found.res is None or found.check is None:
            why = found.error or (found.res.message if found.res is not None else "") or "no answer"
            return trial_row(combo, trial, time_s=total, iterations=iters, error=f"frame {k}: {why}",
                             **given), [], frows
        res, chk = found.res, found.check
        iters += found.iterations
        if res.status != "converged" and status == "converged":
            status = res.status
            if res.status in ("error", "timeout"):
                note = f"frame {k}: {res.message or res.status}"
        contact = ctx.contact(chk.q)
        contacts.append(contact)
        success, pose_ok = _verdict(chk, cfg, contact)
        if pose_ok and chk.within_limits and not success and not note:
            note = f"frame {k}: {_collision_note(contact)}"
        ok, pose_all = ok and success, pose_all and pose_ok
        if found.max_dq_raw is not None:
            raw_max = max(raw_max or 0.0, found.max_dq_raw)
        dq = float(np.linalg.norm(chk.q - q))
        if k:
            step_max = max(step_max, dq)
        pos_max = max(pos_max, chk.pos_err)
        rot_max = max(rot_max, chk.rot_err)
        viol_max = max(viol_max, chk.limit_violation)
        manip_min = min(manip_min, s.min_manipulability(found))
        labels.append(ctx.branches.label(chk.q) if success and ctx.branches.applies else None)
        if trial.index < FRAME_TRIALS:
            frows.append([combo.robot, combo.solver, combo.suite, trial.index, k, chk.pos_err, chk.rot_err, dq,
                          chk.manipulability, labels[-1], None, None, None, None, None, None, None])
        q = chk.q.copy()
        answers.append(q)
    row = trial_row(combo, trial, success=ok, pose_ok=pose_all, status=status, iterations=iters,
                    searches=len(trial.targets), pos_err=pos_max, rot_err=rot_max, max_dq_norm=step_max,
                    max_dq_raw=raw_max, min_manipulability=manip_min, limit_violation=viol_max,
                    error="" if ok else note, q_answer=vector_cell(np.array(answers)), **given,
                    **_path_collisions(contacts),
                    **_times(total, iters, floor_s))
    return row, [], frows


def _path_collisions(contacts) -> dict:
    """The collision columns of a path (every frame, or every control period): in collision anywhere, and the
    smallest distance; empty without a collision model."""
    if not contacts or contacts[0] is None:
        return {}
    selfc = any(c.self_collision for c in contacts)
    envc = any(c.env_collision for c in contacts)
    return {"collision_ok": not (selfc or envc), "self_collision": selfc, "env_collision": envc,
            "min_distance": min(c.min_distance for c in contacts)}


def run_sim_trial(ctx: Context, combo: Combo, trial, cfg: RunConfig, floor_s: float):
    """An episode of the reach task in simulation (``harness.task.episode``): one row, and one
    frames.csv row per control period for the first ``SIM_FRAME_TRIALS`` episodes.

    The solver drives the arm each control period from the measured state: one step of a
    differential method, or one search of any other solver warm-started at the measured q, in
    every protocol. success: sim-reach, the target reached within tolerance inside the step
    budget; the timed paths, every period's tracking error inside ``paths.TRACK_BAND``. pose_ok is
    the same verdict (the physics keeps q inside the limits; limit_violation reports by how much
    the simulated arm pressed past one). pos_err, rot_err: the final error (sim-reach) or the
    largest tracking error (paths); iterations: summed over periods; searches: one per period;
    time_s: the solver's compute summed over periods; max_dq_norm: the largest command sent
    [rad]; max_dq_raw: the largest step asked for; min_manipulability: along the episode; flips:
    the events of joints moving faster than ``paths.FLIP_SPEED`` of their velocity limits, or
    (sim-path) of a branch change of the measured q on an arm with a closed form (frames.csv has each
    period's branch). In real time (``cfg.realtime``, and always on ``sim-servo``) each command acts
    after the solver's measured compute time, a solve as long as the period misses its deadline
    (``deadline_misses``), and a solver's deadline is the period (or ``--timeout`` if shorter); status
    ``unstable`` when the dynamic simulation became unstable (the episode stops there).
    """
    from ..task.episode import Servo, run_episode

    ctx.use_suite(combo.suite)
    env = ctx.sim_env(combo.suite, cfg)
    searcher = ctx.searcher(cfg)
    single, cap = searcher.single, searcher.cap
    realtime = suites.realtime(combo.suite, cfg.realtime)
    budget_ns = int(min(cfg.timeout, env.dt if realtime else cfg.timeout) * 1e9)

    def timer(call):
        return timed(call, budget_ns, ctx.tick)

    servo = Servo(single, ctx.kin, cfg.tol_pos, cfg.tol_rot, cap, timer, trial.seed)
    ep = run_episode(env, single, options={"trial": trial}, servo=servo, detail=True, realtime=realtime)
    labels = [ctx.branches.label(q) for q in ep.qs] if ctx.branches.applies and ep.timed_path else None
    # A branch change is a flip on sim-path (and sim-servo, its paths), which stay clear of singularities;
    # crossing one (sim-singular) changes the branch label however smoothly the arm moves.
    m = ep.metrics(labels if combo.suite in ("sim-path", "sim-servo") else None)
    ok = ep.success
    row = trial_row(combo, trial, success=ok, pose_ok=ok, status=ep.status, iterations=ep.iterations,
                    searches=ep.steps, pos_err=ep.pos_err, rot_err=ep.rot_err,
                    max_dq_norm=max(ep.step_norm) if ep.step_norm else None,
                    max_dq_raw=max(ep.demand_norm) if ep.demand_norm else None,
                    min_manipulability=min(ep.manipulability) if ep.manipulability else None,
                    limit_violation=ep.limit_violation, error=ep.error, **m, **_given(trial),
                    **_sim_collisions(ep),
                    q_answer=vector_cell(ep.qs[-1]) if ep.qs else None, **_times(ep.time_s, ep.iterations, floor_s))
    frows = []
    if trial.index < SIM_FRAME_TRIALS:
        for k in range(len(ep.t)):
            frows.append([combo.robot, combo.solver, combo.suite, trial.index, k, ep.track_pos[k], ep.track_rot[k],
                          ep.step_norm[k], ep.manipulability[k + 1], None if labels is None else labels[k + 1],
                          ep.t[k], ep.qd_demand[k], ep.qd[k], int(ep.clipped[k]), ep.step_time[k], ep.cmd_pos[k],
                          int(ep.missed[k])])
    return row, [], frows


def _sim_collisions(ep) -> dict:
    """The collision columns of an episode (its measured q after every period; empty without a model)."""
    contacts = getattr(ep, "contacts", None)
    if not contacts:
        return {}
    return {**_path_collisions(contacts), "collision_periods": sum(not c.ok for c in contacts),
            "penetration_max": max(c.depth for c in contacts)}


def warm_up(ctx: Context, trial, cfg: RunConfig) -> float:
    """One solve whose result is dropped: imports, caches and first-call costs (compiled kernels
    load here), so that no trial pays them (with ``--batch``, a batch of two, which also starts
    a compiled solver's thread pool). It gets no trial seed (it is no trial) and does not tick
    the watchdog: its time is no solve's. Returns its wall time [s]."""
    tick, ctx.tick = ctx.tick, no_tick
    t0 = time.perf_counter()
    ctx.use_suite(trial.suite)
    try:
        s = ctx.searcher(cfg)
        q0 = np.array(trial.q0, dtype=float)
        if cfg.batch and trial.kind != "trajectory" and batchable(ctx, cfg):
            solver = s.many if s.many is not None and cfg.protocol != "single" else s.single
            solver.solve_batch(ctx.kin, [trial.target, trial.target], np.array([q0, q0]), cfg.tol_pos, cfg.tol_rot,
                               s.cap, seed=[None, None])
        else:
            s.single.solve(ctx.kin, trial.target, q0, cfg.tol_pos, cfg.tol_rot, s.cap, seed=None)
            if s.many is not None:
                s.many.solve(ctx.kin, trial.target, q0, cfg.tol_pos, cfg.tol_rot, s.many_n * s.cap, seed=None,
                             starts=np.array([q0, q0]))
    except (Exception, KeyboardInterrupt, SystemExit):  # noqa: BLE001 (the trial itself records what goes wrong;
        pass  # a worker never gets Ctrl-C, so a KeyboardInterrupt or sys.exit here is the solver's own)
    finally:
        ctx.tick = tick
    return time.perf_counter() - t0
