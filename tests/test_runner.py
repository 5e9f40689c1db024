"""The runner: FK re-check, columns, summary, histories, frames, fault containment, determinism."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pandas as pd
import pytest

import faulty_solvers  # the fault solvers: registered by the fixture below; workers import it by name
import solvers
from harness.run import config, journal, loop, plan, timing
from harness import rundir
from harness.task import suites
from robots.errors import InputError, UnknownNameError

TIME_COLS = list(rundir.TIME_COLUMNS)


@pytest.fixture(scope="module", autouse=True)
def fault_solvers():
    """The test fault solvers, registered in this process for this module only."""
    faulty_solvers.install()
    yield
    faulty_solvers.uninstall()


def _cfg(**kw):
    base = dict(robots=("panda", "planar2"), solvers=("dls", "fault-lie", "fault-limits", "test-planar-only"),
                suites=("reachable", "unreachable", "trajectory"), n=6, seed=0, workers=2, max_iters=100,
                protocol="single")  # one search per target: a fault hits the trials its seed selects
    base.update(kw)
    return config.RunConfig(**base)


def _read(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _without_time(rows):
    header = rows[0]
    drop = {header.index(c) for c in TIME_COLS if c in header}
    return [[v for i, v in enumerate(r) if i not in drop] for r in rows]


@pytest.fixture(scope="module")
def basic(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "basic"
    res = loop.run(_cfg(), out, progress=False)
    return out, res


def test_run_writes_the_files_with_exactly_the_design_columns(basic):
    """trials.csv, summary.csv, histories.csv and frames.csv have exactly the documented columns."""
    out, _ = basic
    assert tuple(_read(out / "trials.csv")[0]) == (
        "robot", "solver", "suite", "trial", "seed", "success", "pose_ok", "status", "iterations", "searches",
        "pos_err", "rot_err", "pos_err_excess", "time_s", "time_per_iter_s", "time_norm", "max_dq_norm", "max_dq_raw",
        "min_manipulability", "limit_violation", "branch", "seed_gap", "solutions", "wrong", "missing", "error",
        "sim_time_s", "steps", "track_err_max", "track_err_rms", "qd_demand_peak", "qd_peak", "vel_limit_hits",
        "jerk_rms", "flips", "step_time_p50_s", "step_time_p99_s", "deadline_misses", "track_err_cmd_max",
        "track_err_cmd_rms", "collision_ok", "self_collision", "env_collision", "min_distance", "collision_periods",
        "penetration_max", "target", "q_start", "q_answer")
    assert tuple(_read(out / "summary.csv")[0]) == rundir.SUMMARY_COLUMNS
    assert tuple(_read(out / "histories.csv")[0]) == rundir.HISTORY_COLUMNS
    assert tuple(_read(out / "frames.csv")[0]) == rundir.FRAME_COLUMNS
    assert not (out / journal.JOURNAL).exists()
    assert sorted(p.name for p in out.iterdir()) == ["frames.csv", "histories.csv", "run.json", "summary.csv",
                                                     "trials.csv"]


def test_trials_are_sorted_and_complete(basic):
    """One row per robot x solver x suite x trial, sorted by robot, solver, suite, trial."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv", keep_default_na=False)
    keys = list(zip(t.robot, t.solver, t.suite, t.trial))
    assert keys == sorted(keys)
    assert len(keys) == len(set(keys))
    combos = {(r, s, x) for r, s, x, _ in keys}
    assert len(t) == 6 * len(combos)


def test_summary_recomputed_from_trials_matches(basic):
    """Every summary number follows from trials.csv: rates, Wilson intervals, medians, p95, violation counts."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv")
    s = pd.read_csv(out / "summary.csv")
    z = 1.959963984540054
    for _, row in s.iterrows():
        g = t[(t.robot == row.robot) & (t.solver == row.solver) & (t.suite == row.suite)]
        n = len(g)
        k = int(g.success.sum())
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert row.n == n
        assert row.success_rate == pytest.approx(p, abs=1e-15)
        assert row.success_ci_low == pytest.approx(max(0.0, centre - half), abs=1e-12)
        assert row.success_ci_high == pytest.approx(min(1.0, centre + half), abs=1e-12)
        assert row.iters_median == pytest.approx(g.iterations.median())
        ok, fail = g[g.success == 1], g[g.success == 0]
        if len(ok):  # the headline times are the successes'; the failures' apart
            assert row.time_median_s == pytest.approx(ok.time_s.median(), rel=1e-12)
            assert row.time_p95_s == pytest.approx(np.percentile(ok.time_s, 95), rel=1e-12)
            assert row.time_norm_median == pytest.approx(ok.time_norm.median(), rel=1e-12)
        else:
            assert math.isnan(row.time_median_s) and math.isnan(row.time_p95_s)
        if len(fail):
            assert row.time_fail_median_s == pytest.approx(fail.time_s.median(), rel=1e-12)
        else:
            assert math.isnan(row.time_fail_median_s)
        assert row.pos_err_median == pytest.approx(g.pos_err.median(), rel=1e-12)
        assert row.rot_err_median == pytest.approx(g.rot_err.median(), abs=1e-15)
        assert row.max_dq_norm_p95 == pytest.approx(np.percentile(g.max_dq_norm.dropna(), 95), rel=1e-12)
        assert row.limit_violations == int((g.limit_violation > 1e-9).sum())


def test_wilson_interval_known_values():
    """Wilson 95% intervals against published values (0/20, 10/20, 20/20)."""
    assert rundir.wilson(0, 20) == pytest.approx((0.0, 0.16112515805), abs=1e-9)
    assert rundir.wilson(10, 20) == pytest.approx((0.2993, 0.7007), abs=5e-5)
    assert rundir.wilson(20, 20) == pytest.approx((0.83887484195, 1.0), abs=1e-9)


def test_success_is_decided_by_the_fk_recheck_not_the_solver(basic):
    """fault-lie claims convergence at its start: those trials fail the re-check and say so."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv", keep_default_na=False)
    lie = t[(t.solver == "fault-lie") & (t.suite == "reachable")]
    hits = lie[lie.seed % 2 == 0]
    assert len(hits) > 0
    assert (hits.success == 0).all()
    assert (hits.status == "converged").all()
    assert (hits.error == "solver reported success; the FK re-check did not confirm it").all()
    assert (hits.pos_err.astype(float) > 1e-3).all()


def test_rows_of_trials_a_fault_missed_equal_the_healthy_solver(basic):
    """Where the fault solvers delegate to dls, their rows equal dls's rows (the same targets for every solver)."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv", keep_default_na=False).drop(columns=TIME_COLS)
    dls = t[t.solver == "dls"].set_index(["robot", "suite", "trial"]).drop(columns="solver")
    for name in ("fault-lie", "fault-limits"):
        f = t[(t.solver == name) & (t.seed % 2 == 1)].set_index(["robot", "suite", "trial"]).drop(columns="solver")
        if "trajectory" in f.index.get_level_values("suite"):
            f = f.drop(index="trajectory", level="suite")
        assert len(f) > 0
        pd.testing.assert_frame_equal(f, dls.loc[f.index])


def test_joint_limit_violation_is_measured(basic):
    """fault-limits returns q 0.1 rad past the upper limits: limit_violation = 0.1, counted in the summary."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv", keep_default_na=False)
    s = pd.read_csv(out / "summary.csv")
    f = t[(t.solver == "fault-limits") & (t.suite == "reachable")]
    hits = f[f.seed % 2 == 0]
    assert len(hits) > 0
    np.testing.assert_allclose(hits.limit_violation.astype(float), 0.1, atol=1e-12)
    for robot in ("panda", "planar2"):
        row = s[(s.robot == robot) & (s.solver == "fault-limits") & (s.suite == "reachable")].iloc[0]
        assert row.limit_violations == int((f[f.robot == robot].seed % 2 == 0).sum())
    assert (t[t.solver == "dls"].limit_violation.astype(float) == 0).all()


def test_unsupported_combination_is_skipped_with_its_reason(basic):
    """test-planar-only runs on planar2, is skipped on panda, and run.json says why."""
    out, res = basic
    t = pd.read_csv(out / "trials.csv")
    assert set(t[t.solver == "test-planar-only"].robot) == {"planar2"}
    meta = json.loads((out / "run.json").read_text())
    assert {"robot": "panda", "solver": "test-planar-only",
            "reason": "supports at most 3 joints, panda has 7"} in meta["skipped"]
    assert res.skipped == meta["skipped"]


def test_histories_cover_the_first_trials_with_one_row_per_iteration(basic):
    """histories.csv: trials 0..9 of each point combination, iterations + 1 rows each, none for trajectories."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv", keep_default_na=False)
    h = pd.read_csv(out / "histories.csv")
    assert "trajectory" not in set(h.suite)
    point = t[(t.suite != "trajectory") & (t.max_dq_norm != "")]  # solvers that recorded a history
    for _, row in point.iterrows():
        hh = h[(h.robot == row.robot) & (h.solver == row.solver) & (h.suite == row.suite) & (h.trial == row.trial)]
        assert list(hh.iter) == list(range(int(row.iterations) + 1))
        if row.solver == "dls":
            assert hh.pos_err.iloc[0] > hh.pos_err.iloc[-1]
            assert hh.dq_norm.max() == pytest.approx(float(row.max_dq_norm))


def test_trajectory_rows_summarise_their_frames(basic):
    """A trajectory trial: one frames.csv row per frame; its pos_err is the largest frame error, its
    max_dq_norm the largest joint step between frames, its success every frame within tolerance."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv", keep_default_na=False)
    f = pd.read_csv(out / "frames.csv")
    traj = t[(t.suite == "trajectory") & (t.solver == "dls")]
    assert len(traj) == 12
    for _, row in traj.iterrows():
        ff = f[(f.robot == row.robot) & (f.solver == "dls") & (f.trial == row.trial)]
        assert list(ff.frame) == list(range(suites.n_solves("trajectory")))
        assert float(row.pos_err) == ff.pos_err.max()
        assert float(row.max_dq_norm) == ff.dq_norm.iloc[1:].max()
        assert float(row.min_manipulability) <= ff.manipulability.min()  # the smallest along every frame's iterates
        tol_rot = 1e-3 if row.robot == "panda" else math.inf
        assert int(row.success) == int(((ff.pos_err <= 1e-4) & (ff.rot_err <= tol_rot)).all())


def test_time_norm_is_time_over_a_calibration_recorded_in_run_json(basic):
    """time_norm = time_s / the call floor of the worker that ran the trial (one listed in run.json);
    the run's call floor is no larger than any worker's."""
    out, _ = basic
    t = pd.read_csv(out / "trials.csv")
    meta = json.loads((out / "run.json").read_text())
    cal = meta["calibration"]
    floors = np.array([m for w in cal["workers"] for m in w["floors_s"]])
    assert len(cal["workers"]) == 2 and np.all(floors > 0)
    assert 0 < cal["call_floor_s"] <= floors.min()
    ratio = (t.time_s / t.time_norm).to_numpy()
    assert np.all(np.min(np.abs(ratio[:, None] / floors[None, :] - 1), axis=1) < 1e-9)
    assert cal["workload"] == timing.DESCRIPTION


def test_run_json_records_versions_machine_arguments_and_times(basic):
    """run.json: status, versions, git commit, CPU, arguments, seed, start and end times, plan."""
    out, _ = basic
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete"
    assert meta["seed"] == 0 and meta["args"]["n"] == 6 and meta["args"]["tol_pos"] == 1e-4
    assert meta["args"]["robots"] == ["panda", "planar2"]
    for pkg in ("mujoco", "numpy", "gymnasium", "python"):
        assert meta["versions"][pkg]
    assert "commit" in meta["git"]
    assert meta["machine"]["cpu"] and meta["machine"]["cores"] >= 1
    assert meta["start_time"] <= meta["end_time"]
    assert ["planar2", "test-planar-only", "reachable"] in meta["plan"]


@pytest.mark.slow
def test_worker_count_does_not_change_the_results(basic, tmp_path):
    """--workers 1 and --workers 2 give identical trials.csv apart from the time columns, and identical
    histories.csv and frames.csv."""
    out2, _ = basic
    out1 = tmp_path / "w1"
    loop.run(_cfg(workers=1), out1, progress=False)
    assert _without_time(_read(out1 / "trials.csv")) == _without_time(_read(out2 / "trials.csv"))
    assert (out1 / "histories.csv").read_bytes() == (out2 / "histories.csv").read_bytes()
    assert (out1 / "frames.csv").read_bytes() == (out2 / "frames.csv").read_bytes()
    s1, s2 = _read(out1 / "summary.csv"), _read(out2 / "summary.csv")
    drop = [s1[0].index(c) for c in rundir.SUMMARY_TIME_COLUMNS]
    assert [[v for i, v in enumerate(r) if i not in drop] for r in s1] == \
        [[v for i, v in enumerate(r) if i not in drop] for r in s2]


# --- faults --------------------------------------------------------------------------------

FAULTS = ("fault-raise", "fault-nan", "fault-garbage", "fault-hang", "fault-overrun", "fault-die")
EVERY = {"fault-raise": 2, "fault-nan": 2, "fault-garbage": 2, "fault-hang": 3, "fault-overrun": 3, "fault-die": 4}
N_FAULT = 6


def _fault_seed():
    """The first run seed whose trials include a hit and a miss of every fault (they select by trial seed)."""
    for seed in range(100):
        ts = [suites.trial_seed(seed, "planar2", "reachable", i) for i in range(N_FAULT)]
        if all(0 < sum(s % e == 0 for s in ts) < N_FAULT for e in EVERY.values()):
            return seed
    raise AssertionError("no seed")


@pytest.fixture(scope="module")
def faults(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "faults"
    cfg = config.RunConfig(robots=("planar2",), solvers=("dls",) + FAULTS, suites=("reachable",), n=N_FAULT,
                           seed=_fault_seed(), workers=2, timeout=0.3, protocol="single")
    loop.run(cfg, out, progress=False)
    return pd.read_csv(out / "trials.csv", keep_default_na=False), pd.read_csv(out / "summary.csv")


EXPECTED = {
    "fault-raise": ("error", "RuntimeError: injected fault"),
    "fault-nan": ("error", "solver returned a non-finite q"),
    "fault-garbage": ("error", "solver result unusable: AttributeError: 'NoneType' object has no attribute 'q'"),
    "fault-hang": ("timeout", "solve overran --timeout 0.3 s and ignored its deadline; worker killed and replaced"),
    "fault-overrun": ("timeout", "per-solve time budget exceeded"),
    "fault-die": ("error", "worker process died (killed by signal SIGKILL) while running this trial"),
}


@pytest.mark.parametrize("fault", FAULTS)
def test_a_fault_costs_only_its_own_trials(faults, fault):
    """Raise, NaN, hang past --timeout, overrun with the deadline, and a dying worker: the hit trials are
    recorded with status and message, the others equal the healthy dls rows, and the run finishes."""
    t, s = faults
    rows = t[t.solver == fault]
    assert len(rows) == N_FAULT
    hit = rows.seed % EVERY[fault] == 0
    status, message = EXPECTED[fault]
    assert (rows[hit].status == status).all(), rows[hit][["status", "error"]]
    assert (rows[hit].error == message).all(), rows[hit].error.tolist()
    assert (rows[hit].success == 0).all()
    cols = [c for c in t.columns if c not in TIME_COLS + ["solver", "trial"]]
    healthy = t[t.solver == "dls"].set_index("trial")
    mine = rows[~hit].set_index("trial")
    assert len(mine) > 0
    pd.testing.assert_frame_equal(mine[cols], healthy.loc[mine.index, cols])
    row = s[s.solver == fault].iloc[0]
    assert row.n == N_FAULT
    assert row.success_rate == pytest.approx(healthy.loc[mine.index].success.sum() / N_FAULT)


# --- configuration and units ---------------------------------------------------------------

def test_solver_groups_and_unknown_names():
    """all = every registered solver; peers = solvers.GROUPS["peers"]; an unknown name lists the valid ones."""
    labels = lambda tokens: tuple(s.label for s in config.resolve_solvers(tokens))  # noqa: E731
    assert labels(["all"]) == tuple(solvers.names())
    assert labels(["peers"]) == tuple(solvers.GROUPS["peers"]())
    assert labels(["dls", "all"])[0] == "dls"
    with pytest.raises(UnknownNameError) as e:
        config.resolve_solvers(["dsl"])
    assert str(e.value).startswith("unknown solver 'dsl'; known: ")
    assert str(e.value).endswith("; did you mean 'dls'?")
    with pytest.raises(UnknownNameError) as e:
        config.resolve_robots(["pnda"])
    assert str(e.value) == ("unknown robot 'pnda'; known: gen3, iiwa14, iiwa7, panda, planar2, planar3, scara, ur5e, "
                            "ur5e-rail; did you mean 'panda'?")


@pytest.mark.parametrize("kw, message", [
    ({"n": 0}, "n must be a positive integer, got 0"),
    ({"workers": 0}, "workers must be a positive integer, got 0"),
    ({"tol_pos": float("nan")}, "tol_pos must be a positive finite number, got nan"),
    ({"tol_rot": -1.0}, "tol_rot must be a positive finite number, got -1.0"),
    ({"timeout": float("inf")}, "timeout must be a positive finite number, got inf"),
    ({"seed": -1}, "seed must be a non-negative integer, got -1"),
])
def test_run_config_rejects_bad_numbers(kw, message):
    """RunConfig validates every number once, with the bad value in the message."""
    with pytest.raises(InputError) as e:
        _cfg(**kw)
    assert str(e.value) == message


def test_unknown_executor_and_scheduler_without_dask_are_refused():
    """An unknown executor lists the valid ones; a scheduler address needs the dask executor."""
    with pytest.raises(UnknownNameError) as e:
        _cfg(executor="slurm")
    assert str(e.value) == "unknown executor 'slurm'; known: dask, local"
    with pytest.raises(InputError) as e:
        _cfg(scheduler="tcp://localhost:8786")
    assert str(e.value) == "--scheduler needs --executor dask"


def test_journal_recovery_cuts_a_torn_last_line(tmp_path):
    """A line cut short by a kill is dropped; complete lines are kept."""
    j = journal.Journal(tmp_path)
    row = dict.fromkeys(rundir.TRIAL_COLUMNS, "")
    row.update(robot="panda", solver="dls", suite="reachable", trial=0, seed=1, success=True, status="converged")
    row = list(row.values())
    j.add(0, "trials", [row, row[:3] + [1] + row[4:]])
    j.flush(force=True)
    with open(j.path(0, "trials"), "a") as f:
        f.write("panda,dls,reachable,2,99,1,conv")
    j.recover()
    assert j.done(0) == {0, 1}
    assert j.path(0, "trials").read_text().endswith("\n")


def test_work_units_are_made_lazily_for_any_n():
    """With n = 1,000,000 the units are generated one combination at a time (bounded memory), lost ones first."""
    cfg = config.RunConfig(robots=("planar2",), solvers=("dls",), suites=("reachable", "unreachable"), n=10**6)
    combos = [plan.Combo(0, "planar2", "dls", "reachable"), plan.Combo(1, "planar2", "dls", "unreachable")]
    units = plan.Units(combos, cfg, lambda index: set(), workers=2)
    assert units.remaining == 2 * 10**6
    c, idx = units.popleft()
    assert c.index == 0 and idx == list(range(plan.UNIT_MAX))
    units.appendleft((combos[1], [7, 8]))
    assert units.popleft() == (combos[1], [7, 8])
    assert units.popleft()[1][0] == plan.UNIT_MAX
