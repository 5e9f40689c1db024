"""The protocols and the success rule: every solver gets the same targets, searches and verdict."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import faulty_solvers  # fault-turn and test-one-step, registered by the fixture below
import robots
import solvers
from harness import cli, rundir
from harness.run import config, loop, protocol
from harness.task import suites

TIME_COLS = list(rundir.TIME_COLUMNS)


@pytest.fixture(scope="module", autouse=True)
def _test_solvers():
    faulty_solvers.install()
    yield
    faulty_solvers.uninstall()


def _run(out, **kw):
    base = dict(robots=("planar2",), solvers=("dls",), suites=("reachable",), n=12, seed=2, workers=1, max_iters=100)
    base.update(kw)
    loop.run(config.RunConfig(**base), out, progress=False)
    return pd.read_csv(out / "trials.csv", keep_default_na=False)


def test_success_is_the_pose_and_the_limits_pose_ok_the_pose_alone(tmp_path):
    """fault-turn returns dls's answer turned by a whole turn on joint 1: the same pose outside the limits,
    so pose_ok is dls's success while success is 0, and the note says by how much."""
    t = _run(tmp_path / "r", robots=("panda",), solvers=("dls", "fault-turn"), protocol="single")
    dls, turn = (t[t.solver == s].set_index("trial") for s in ("dls", "fault-turn"))
    assert dls.success.sum() > 0
    assert (turn.pose_ok == dls.pose_ok).all() and (turn.success == 0).all()
    hit = turn[turn.pose_ok == 1]
    assert (hit.limit_violation.astype(float) > 2 * np.pi - 2 * 2.8973 - 1e-9).all()  # panda q1 in +-2.8973
    assert hit.error.str.startswith("pose within tolerance but q outside the joint limits by ").all()
    s = pd.read_csv(tmp_path / "r" / "summary.csv").set_index("solver")
    assert s.loc["fault-turn", "success_rate"] == 0.0
    assert s.loc["fault-turn", "pose_ok_rate"] == s.loc["dls", "pose_ok_rate"] >= s.loc["dls", "success_rate"] > 0


def test_single_is_one_search_for_every_solver(tmp_path):
    """--protocol single: one search per target, lm-fast's own restarts off as well."""
    t = _run(tmp_path / "r", robots=("panda",), solvers=("dls", "lm-fast", "test-one-step"), protocol="single")
    assert (t.searches == 1).all()
    assert (t[t.solver == "test-one-step"].iterations <= 1).all()


def test_searches_restart_until_the_first_success_within_the_count(tmp_path):
    """--protocol searches: a failing method is restarted up to N times; a success ends the trial at once;
    the harness's starts are the same for every solver."""
    t = _run(tmp_path / "r", robots=("panda",), solvers=("dls", "test-one-step"), protocol="searches", searches=4)
    one = t[t.solver == "test-one-step"]
    assert (one.searches == 4).all() and (one.success == 0).all() and (one.iterations == 4).all()
    dls = t[t.solver == "dls"]
    assert dls.searches.between(1, 4).all()
    # a search ends the trial when its answer passes pose and limits (a solver's answer in collision is
    # its own: the harness restarts a search that failed, not one that converged into a collision)
    assert (dls[dls.searches < 4].pose_ok == 1).all()


def test_own_restarts_stand_in_bounded_to_the_same_count(tmp_path):
    """lm-fast's in-kernel restarts take the harness's starts, never more searches than the protocol gives,
    each capped like every solver's search."""
    t = _run(tmp_path / "r", robots=("panda", "ur5e"), solvers=("lm-fast",), suites=("reachable", "near-singular"),
             protocol="searches", searches=3, n=20)
    assert t.searches.between(1, 3).all()
    assert (t[t.pose_ok == 0].searches == 3).all()
    variant = solvers.make("lm-fast").for_searches(3, 100)
    assert (variant.restarts, variant.search_iters) == (2, 100)
    one = solvers.make("lm-fast").for_searches(1, 100)
    assert (one.restarts, one.search_iters) == (0, 100)


class _Recording:
    """A solver seen through the protocol: every call's start(s), iteration cap and per-search settings."""

    def __init__(self, solver, log):
        self.solver, self.log = solver, log
        self.takes_starts = solver.takes_starts

    def for_searches(self, searches, cap):
        return _Recording(self.solver.for_searches(searches, cap), self.log)

    def prepare(self, kin, target, q0, tol_pos, tol_rot, max_iters, *, seed=None, record=True, **kw):
        call, finish = self.solver.prepare(kin, target, q0, tol_pos, tol_rot, max_iters, seed=seed, record=record,
                                           **kw)

        def finish_logged(raw):
            res = finish(raw)
            S = kw.get("starts")
            made = 1 + res.restarts if S is not None else 1
            used = [np.array(q0, dtype=float)] + ([] if S is None else [np.array(r) for r in S[1:made]])
            self.log.append({"starts": used, "max_iters": max_iters, "params": dict(self.solver.params),
                             "many": S is not None})
            return res

        return call, finish_logged


def _given_starts(name, protocol_name, robot, trials, cap=60, searches=4):
    """What the protocol gave ``name`` on ``trials``: (the starts its searches used, per trial; the calls)."""
    from harness.task.check import Checker

    cfg = config.RunConfig(robots=(robot.name,), solvers=(name,), suites=("reachable",), protocol=protocol_name,
                           max_iters=cap, **({"searches": searches} if protocol_name == "searches" else {}),
                           **({"budget_ms": 40.0} if protocol_name == "time" else {}))
    log = []
    kin = robot.kinematics()
    s = protocol.Searcher(_Recording(solvers.make(name), log), kin, Checker(robot), cfg, lambda: None)
    used = []
    for t in trials:
        del log[:]
        s.run(t.target, t.q0, t.seed)
        used.append([q for call in log for q in call["starts"]])
        yield name, t, used[-1], list(log)


@pytest.mark.parametrize("protocol_name", ["single", "searches", "time"])
def test_every_solver_searches_from_the_same_starts_with_the_same_cap(protocol_name):
    """The starts each solver was given, recorded: under every protocol every solver's k-th search starts at
    the k-th start of the trial's one seeded sequence (the trial's start, then protocol.start(seed, k)), and
    every search has the same iteration cap, whether the harness restarts the solver one search per call
    (dls, rtb-lm) or the solver's own loop takes the sequence in one call (lm-fast, restarts)."""
    robot = robots.load("panda")
    trials = suites.make("reachable", robot, 6, seed=3) + suites.make("near-singular", robot, 6, seed=3)
    names = ["dls", "lm-fast", "restarts", "analytic"] + (["rtb-lm"] if solvers.available("rtb-lm")[0] else [])
    cap = 60
    seen = set()
    for name in names:
        for _, t, used, calls in _given_starts(name, protocol_name, robot, trials, cap=cap):
            want = protocol.starts(robot, t.q0, t.seed, 0, len(used))
            assert np.array_equal(np.array(used), want), (name, t.index)
            if protocol_name == "single":
                assert len(used) == 1
            for call in calls:
                p = call["params"]
                if call["many"]:  # one call, its own loop: at most the cap per search
                    per = p.get("search_iters", p.get("attempt_iters"))
                    assert per == cap and call["max_iters"] >= cap, (name, call)
                else:
                    assert call["max_iters"] == cap, (name, call)
                if name == "rtb-lm":
                    assert (p["ilimit"], p["slimit"]) == (cap, 1)
                if name == "lm-fast" and not call["many"]:
                    assert (p["restarts"], p["search_iters"]) == (0, cap)
            seen.add((name, len(used) > 1))
    if protocol_name != "single":
        assert ("dls", True) in seen and ("lm-fast", True) in seen  # restarts happened, from the same starts


def test_lm_fast_restarts_at_the_given_starts():
    """The kernel's search k starts at starts[k]: with a one-iteration cap the first search cannot converge,
    and the second, started at a solution, returns it at once."""
    robot = robots.load("ur5e")
    kin = robot.kinematics()
    rng = np.random.default_rng(5)
    q_sol = robot.random_q(rng)
    target = robots.Pose(*kin.fk(q_sol))
    far = robot.random_q(rng)
    lm = solvers.make("lm-fast").for_searches(2, 1)
    res = lm.solve(kin, target, far, 1e-6, 1e-6, 2, seed=0, starts=np.array([far, q_sol]))
    assert res.success and res.restarts == 1 and np.array_equal(res.q, q_sol)


def test_single_runs_the_one_search_to_the_cap(tmp_path):
    """Under single, lm-fast's stall rule never ends its only search: a failed trial used the whole cap."""
    t = _run(tmp_path / "r", robots=("panda",), solvers=("lm-fast",), suites=("unreachable",), protocol="single",
             n=6)
    assert (t.iterations == 100).all() and (t.success == 0).all()


def test_a_failed_trial_reports_the_best_answer_of_its_searches(tmp_path):
    """The kept answer of a failed trial is its best search (the lowest error in tolerances), not the last:
    no other search of the trial, re-run alone from its start, ends nearer the target."""
    from harness.task.check import Checker

    robot = robots.load("panda")
    cap = 4  # too few iterations for dls to converge on most targets: they fail after 3 searches
    cfg = config.RunConfig(robots=("panda",), solvers=("dls",), suites=("reachable",), protocol="searches",
                           searches=3, max_iters=cap)
    kin, chk = robot.kinematics(), Checker(robot)
    s = protocol.Searcher(solvers.make("dls"), kin, chk, cfg, lambda: None)
    dls = solvers.make("dls")
    not_last = failed = 0
    for t in suites.make("reachable", robot, 12, seed=1):
        out = s.run(t.target, t.q0, t.seed)
        if out.check.pose_ok(cfg.tol_pos, cfg.tol_rot):
            continue
        failed += 1
        assert out.searches == 3
        scores = []
        for k, q0 in enumerate(protocol.starts(robot, t.q0, t.seed, 0, 3)):
            r = dls.solve(kin, t.target, q0, cfg.tol_pos, cfg.tol_rot, cap, seed=protocol.search_seed(t.seed, k))
            scores.append(s._score(chk.check(t.target, r.q)))
        assert s._score(out.check) == min(scores)
        not_last += min(scores) != scores[-1]
    assert failed >= 6 and not_last > 0  # the best was not always the last search: the rule was put to the test


def test_a_target_the_reach_certificate_rules_out_gets_one_search(tmp_path):
    """Unreachable targets of planar2 lie beyond the strict reach bound: one search for every solver."""
    t = _run(tmp_path / "r", solvers=("dls", "test-one-step", "lm-fast"), suites=("unreachable",),
             protocol="searches", searches=5)
    assert (t.searches == 1).all() and (t.success == 0).all()


@pytest.mark.slow
def test_searches_are_deterministic_whatever_the_worker_count(tmp_path):
    """Seeded starts: the same trials.csv apart from the times with one worker and with two."""
    kw = dict(robots=("panda",), solvers=("dls", "lm", "lm-fast"), suites=("reachable", "near-singular"),
              protocol="searches", searches=5, n=10)
    a = _run(tmp_path / "a", **kw, workers=1).drop(columns=TIME_COLS)
    b = _run(tmp_path / "b", **kw, workers=2).drop(columns=TIME_COLS)
    pd.testing.assert_frame_equal(a, b)


def test_the_starts_are_seeded_inside_the_limits_and_distinct():
    """Search k >= 1 starts from a uniform configuration of (trial seed, k): repeatable, inside the limits."""
    robot = robots.load("panda")
    lo, hi = robot.joint_limits.T
    qs = [protocol.start(robot, 12345, k) for k in range(1, 6)]
    assert all(np.all((q >= lo) & (q <= hi)) for q in qs)
    assert np.array_equal(qs[0], protocol.start(robot, 12345, 1))
    assert len({tuple(q) for q in qs}) == 5
    assert protocol.search_seed(7, 0) == 7 and len({protocol.search_seed(7, k) for k in range(5)}) == 5


def test_time_protocol_restarts_within_the_budget(tmp_path):
    """--protocol time: a method that fails every search is restarted until its calls have used the budget."""
    t = _run(tmp_path / "r", solvers=("test-one-step",), protocol="time", budget_ms=3.0, n=6)
    assert (t.searches > 1).all()
    assert (t.time_s.astype(float) >= 3e-3).all()
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["protocol"]["name"] == "time" and meta["protocol"]["budget_ms"] == 3.0
    assert "never gate exact rules on it" in meta["protocol"]["note"]


def test_raw_steps_show_what_the_cap_hides(tmp_path):
    """max_dq_raw is the step asked for before the 1 rad cap: never below the step taken, and on ur5e
    near-singular targets pinv asks for far more than dls."""
    t = _run(tmp_path / "r", robots=("ur5e",), solvers=("pinv", "dls"), suites=("near-singular",),
             protocol="single", n=20)
    assert (t.max_dq_raw.astype(float) >= t.max_dq_norm.astype(float) - 1e-12).all()
    assert (t.max_dq_norm.astype(float) <= 1.0 + 1e-12).all()
    raw = t.groupby("solver").max_dq_raw.apply(lambda x: np.percentile(x.astype(float), 95))
    assert raw["pinv"] > 10 * raw["dls"] and raw["pinv"] > 1.0
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["solvers"]["pinv"]["params"]["max_step"] == 1.0


def test_manipulability_is_the_smallest_along_the_iterates(tmp_path):
    """min_manipulability is at most the manipulability at the returned q (it covers the path there)."""
    out = tmp_path / "r"
    t = _run(out, robots=("panda",), solvers=("dls",), suites=("near-singular",), protocol="single", n=8)
    kin = robots.load("panda").kinematics()
    for _, row in t.iterrows():
        trial = suites.trial("near-singular", robots.load("panda"), int(row.trial), 2)
        res = solvers.make("dls").solve(kin, trial.target, trial.q0, 1e-4, 1e-3, 100, seed=trial.seed)
        assert float(row.min_manipulability) <= kin.manipulability(res.q) + 1e-15


def test_unreachable_excess_is_the_error_above_the_distance_bound(tmp_path):
    """pos_err_excess = pos_err - (|p_target - c| - reach) on the unreachable suite, empty elsewhere."""
    t = _run(tmp_path / "r", solvers=("lm",), suites=("reachable", "unreachable"), protocol="single", n=8)
    robot = robots.load("planar2")
    c = suites.constants(robot)
    un = t[t.suite == "unreachable"]
    for _, row in un.iterrows():
        target = suites.trial("unreachable", robot, int(row.trial), 2).target
        bound = float(np.linalg.norm(target.p - c["center"])) - c["reach"]
        assert float(row.pos_err_excess) == pytest.approx(float(row.pos_err) - bound, abs=1e-12)
        assert float(row.pos_err_excess) > -1e-6
    assert (t[t.suite == "reachable"].pos_err_excess == "").all()


@pytest.mark.parametrize("argv, expected", [
    (["--tol", "strict"], (1e-5, 1e-4, True)),
    (["--tol", "loose"], (5e-3, 0.05, False)),
    (["--strict"], (1e-5, 1e-4, True)),
    ([], (1e-4, 1e-3, False)),
])
def test_tolerance_presets(tmp_path, capsys, argv, expected):
    """--tol strict is TRAC-IK's 1e-5 m / 1e-4 rad, --tol loose 5 mm / 0.05 rad; run.json records them."""
    out = tmp_path / "r"
    rc = cli.main(["run", "--robots", "planar2", "--solvers", "dls", "--suites", "reachable", "--n", "2",
                   "--no-progress", "--out", str(out), *argv])
    assert rc == 0, capsys.readouterr().err
    args = json.loads((out / "run.json").read_text())["args"]
    assert (args["tol_pos"], args["tol_rot"], args["strict"]) == expected


@pytest.mark.parametrize("argv, message", [
    (["--tol", "loose", "--strict"], "--strict means --tol strict; do not combine it with --tol loose"),
    (["--tol", "strict", "--tol-pos", "1e-3"],
     "--tol strict sets the tolerances (1e-5 m, 1e-4 rad); do not combine it with --tol-pos/--tol-rot"),
    (["--protocol", "single", "--searches", "5"], "--searches is for --protocol searches, not single"),
    (["--budget-ms", "5"], "--budget-ms is for --protocol time, not searches"),
])
def test_protocol_and_tolerance_options_refuse_contradictions(tmp_path, capsys, argv, message):
    out = tmp_path / "r"
    rc = cli.main(["run", "--robots", "planar2", "--solvers", "dls", "--n", "2", "--out", str(out), *argv])
    assert (rc, capsys.readouterr().err) == (2, f"ikbench: error: {message}\n")
    assert not out.exists()
