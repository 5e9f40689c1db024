"""`ikbench compare BASE NEW`: exit codes, the table, the rules, and bad input."""

from __future__ import annotations

import csv
import json
import math

import pytest

from harness import cli
from harness.ci.compare import compare
from harness.ci.runs import load_run
from harness.rundir import SUMMARY_COLUMNS, newcombe_drop_interval
from harness.rundir.stats import mcnemar_exact, paired_drop_interval
from runfixtures import make_run, standard_groups, wilson

KEY = ("panda", "dls", "reachable")


def run_cli(capsys, *argv):
    rc = cli.main(["compare", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def line_of(out: str, robot: str, solver: str, suite: str) -> str:
    for line in out.splitlines():
        if line.split()[:3] == [robot, solver, suite]:
            return line
    raise AssertionError(f"no table line for {robot} {solver} {suite} in:\n{out}")


def test_newcombe_interval_matches_the_published_example():
    """Newcombe (1998), method 10: 56/70 against 48/80 gives a difference of 0.2000 with interval 0.0524..0.3339."""
    lo_b, hi_b = wilson(56, 70)
    lo_n, hi_n = wilson(48, 80)
    lo, hi = newcombe_drop_interval(56 / 70, lo_b, hi_b, 48 / 80, lo_n, hi_n)
    assert lo == pytest.approx(0.0524, abs=5e-5)
    assert hi == pytest.approx(0.3339, abs=5e-5)


def test_identical_runs_compare_clean_with_every_group_ok(tmp_path, capsys):
    """Two copies of the same run: exit 0, every group's verdict is ok, and the tally says so."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups())
    rc, out, err = run_cli(capsys, base, new)
    assert (rc, err) == (0, "")
    for robot in ("panda", "ur5e"):
        for solver in ("dls", "lm"):
            for suite in ("reachable", "unreachable"):
                assert line_of(out, robot, solver, suite).split("  ")[-1].startswith("ok (")
    assert "no regression in 8 groups" in out
    assert "slower when the time_floor_norm ratio (paired by blocks of trials) or the iterations per solve > 1.25" in out


def test_a_fifty_percent_slower_solver_is_a_regression_named_in_the_table(tmp_path, capsys):
    """One group 1.5x slower in normalised time: exit 1, that group's line says x1.50 > 1.25, others stay ok."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups({KEY: {"slowdown": 1.5}}))
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 1
    line = line_of(out, *KEY)
    assert "REGRESSION: time x1.50 > 1.25" in line
    assert "1ms -> 1.5ms" in line  # the median time in seconds, BASE -> NEW
    assert line_of(out, "ur5e", "dls", "reachable").split("  ")[-1].startswith("ok (")
    assert "1 of 8 groups regressed" in out


SLOW_HOST = {(r, s, u): {"machine": 1.6} for r in ("panda", "ur5e") for s in ("dls", "lm")
             for u in ("reachable", "unreachable")}


def test_a_uniformly_slower_machine_is_not_a_regression_when_times_are_normalised(tmp_path, capsys):
    """Every time 1.6x longer in seconds, calibration floor too: the floor ratio is 1, exit 0."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups(SLOW_HOST), call_floor=1.6e-5)
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 0
    assert "1.60" in line_of(out, *KEY)  # the raw-seconds ratio is shown, not gated


def test_the_floor_is_the_fastest_iteration_over_one_calibration_call(tmp_path):
    """time_floor_norm = min over trials of time_s / iterations, over call_floor_s: 0.5 ms / 12 / 10 us."""
    run = load_run(make_run(tmp_path / "r", standard_groups()), "BASE")
    assert run.has_floor
    assert run.rows[KEY]["time_floor_norm"] == pytest.approx(0.5e-3 / 12 / 1e-5, rel=1e-12)


def test_medians_of_normalised_times_are_the_basis_without_trials_csv(tmp_path, capsys):
    """NEW without trials.csv: time_norm_median decides, and a 1.6x slower host with its calibration passes."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups(SLOW_HOST), call_floor=1.6e-5, trials=False)
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 0
    assert "slower when the time_norm_median ratio or the iterations per solve > 1.25" in out
    new = make_run(tmp_path / "new2", standard_groups({KEY: {"slowdown": 1.5}}), trials=False)
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 1
    assert "REGRESSION: time x1.50 > 1.25" in line_of(out, *KEY)


def test_seconds_are_the_basis_when_a_run_lacks_normalised_times(tmp_path, capsys):
    """Without trials.csv nor time_norm_median in BASE, the seconds ratio decides: a 1.6x slower host then fails."""
    base = make_run(tmp_path / "base", standard_groups({KEY: {"norm": False}}), trials=False)
    new = make_run(tmp_path / "new", standard_groups({KEY: {"machine": 1.6}}))
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 1
    assert "slower when the time_median_s ratio or the iterations per solve > 1.25" in out
    assert "REGRESSION: time x1.60 > 1.25" in line_of(out, *KEY)


def test_max_slowdown_option_raises_the_tolerated_ratio(tmp_path, capsys):
    """A 1.5x slowdown passes with --max-slowdown 1.6 and fails with the default."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups({KEY: {"slowdown": 1.5}}))
    assert run_cli(capsys, base, new, "--max-slowdown", "1.6")[0] == 0
    assert run_cli(capsys, base, new)[0] == 1


def test_a_success_drop_within_sampling_noise_is_quiet(tmp_path, capsys):
    """20/20 -> 16/20 is a 20 pp drop, but its 95% interval reaches below 1 pp: exit 0, verdict ok."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups({KEY: {"successes": 16}}))
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 0
    line = line_of(out, *KEY)
    assert "100.0 -> 80.0" in line and "-20.0" in line and line.split("  ")[-1].startswith("ok (")


def test_a_success_drop_beyond_its_interval_is_a_regression(tmp_path, capsys):
    """20/20 -> 14/20 on the same targets: 6 solved by BASE alone, none by NEW alone; the paired 95% interval
    of the drop lies above 1 pp, so exit 1 with the discordant counts, McNemar's p and the interval."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups({KEY: {"successes": 14}}))
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 1
    d, lo, hi = paired_drop_interval(6, 0, 20)
    line = line_of(out, *KEY)
    assert (f"REGRESSION: success -30.0 pp (paired: 6 targets solved in BASE alone, 0 in NEW alone, McNemar p "
            f"{mcnemar_exact(6, 0):.2g}; 95% interval of the drop {100 * lo:.1f}..{100 * hi:.1f} > 1)") in line
    assert " 6/0 " in line


def test_without_trials_the_drop_interval_is_newcombes(tmp_path, capsys):
    """Bare summaries cannot be paired: 20/20 -> 14/20 is judged by Newcombe's interval of the two rates."""
    base = make_run(tmp_path / "base", standard_groups(), trials=False)
    new = make_run(tmp_path / "new", standard_groups({KEY: {"successes": 14}}), trials=False)
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 1
    lo_b, hi_b = wilson(20, 20)
    lo_n, hi_n = wilson(14, 20)
    lo, hi = newcombe_drop_interval(1.0, lo_b, hi_b, 0.7, lo_n, hi_n)
    assert f"REGRESSION: success -30.0 pp (95% interval of the drop {100 * lo:.1f}..{100 * hi:.1f} > 1)" \
        in line_of(out, *KEY)


def test_lost_and_gained_targets_offset_only_when_paired(tmp_path):
    """Paired, a change that loses 2 targets and gains 2 others is no drop at all, and McNemar's p is 1."""
    base = load_run(make_run(tmp_path / "base", standard_groups({KEY: {"successes": 18}})), "BASE")
    flipped = make_run(tmp_path / "new", standard_groups({KEY: {"successes": 18}}))
    rows = list(csv.reader(open(flipped / "trials.csv")))
    h = rows[0]
    for r in rows[1:]:  # trials 0 and 1 now fail, 18 and 19 succeed
        if (r[0], r[1], r[2]) == KEY and int(r[3]) in (0, 1, 18, 19):
            ok = int(r[3]) >= 18
            r[h.index("success")] = r[h.index("pose_ok")] = str(int(ok))
    with open(flipped / "trials.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    g = next(g for g in compare(base, load_run(flipped, "NEW")).groups if g.key == KEY)
    assert g.pairs == (20, 2, 2, 1.0) and g.success_drop_pp == 0.0 and not g.regressed


def test_more_iterations_per_solve_is_a_regression(tmp_path, capsys):
    """2.5x the iterations at the same time per iteration: the time floor cannot see it, the iteration check
    does (exit 1, "iterations per solve x2.50 > 1.25")."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups({KEY: {"iters": 30, "time_s": 2.5e-3}}))
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 1
    assert "iterations per solve x2.50 > 1.25" in line_of(out, *KEY)


@pytest.mark.parametrize("change, phrase", [
    ({"n": 50}, "n (BASE 20, NEW 50)"),
    ({"protocol": "single"}, "protocol (BASE 'searches', NEW 'single')"),
    ({"searches": 100}, "searches (BASE 10, NEW 100)"),
    ({"max_iters": 300}, "max_iters (BASE 200, NEW 300)"),
    ({"timeout": 5.0}, "timeout (BASE 30.0, NEW 5.0)"),
    ({"start": "home"}, "start (BASE 'random', NEW 'home')"),
    ({"seed": 1}, "seed (BASE 0, NEW 1)"),
])
def test_runs_made_under_other_rules_are_refused_in_one_line(tmp_path, capsys, change, phrase):
    """A change of n, protocol, searches, cap, timeout, start or seed is not a regression of the code: exit 2,
    one line naming what differs."""
    rules = {"tol_pos": 1e-4, "tol_rot": 1e-3, "strict": False, "n": 20, "seed": 0, "start": "random",
             "protocol": "searches", "searches": 10, "max_iters": 200, "timeout": 30.0}
    base = make_run(tmp_path / "base", standard_groups(), args=rules)
    new = make_run(tmp_path / "new", standard_groups(), args=dict(rules, **change))
    rc, out, err = run_cli(capsys, base, new)
    assert (rc, out) == (2, "")
    assert err == (f"ikbench: error: runs made under different rules are not compared: {phrase}; re-run one with "
                   f"the other's arguments\n")


def test_runs_with_other_plugins_are_refused(tmp_path, capsys):
    """The plugins recorded in run.json are part of the rules: a solver may come from one."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups())
    for d, plugins in ((base, []), (new, ["my_solver"])):
        meta = json.loads((d / "run.json").read_text())
        meta["plugins"] = plugins
        (d / "run.json").write_text(json.dumps(meta))
    rc, _, err = run_cli(capsys, base, new)
    assert rc == 2 and "plugins (BASE none, NEW my_solver)" in err


def test_a_success_drop_on_large_samples_is_caught_at_a_few_points(tmp_path):
    """With n=400 per group, 400/400 -> 380/400 (5 pp) is a regression; 400/400 -> 398/400 is not."""
    big = {KEY: {"n": 400, "successes": 400}}
    base = load_run(make_run(tmp_path / "base", standard_groups(big)), "BASE")
    drop5 = load_run(make_run(tmp_path / "n5", standard_groups({KEY: {"n": 400, "successes": 380}})), "NEW")
    drop05 = load_run(make_run(tmp_path / "n05", standard_groups({KEY: {"n": 400, "successes": 398}})), "NEW")
    assert [g.key for g in compare(base, drop5).regressions] == [KEY]
    assert compare(base, drop05).regressions == []


def test_groups_in_only_one_run_are_listed_not_judged(tmp_path, capsys):
    """A solver added in NEW shows "only in NEW"; a solver dropped shows "only in BASE"; exit 0."""
    base = make_run(tmp_path / "base", [g for g in standard_groups() if g["solver"] == "dls"] +
                    [g for g in standard_groups() if g["solver"] == "lm" and g["robot"] == "ur5e"])
    new = make_run(tmp_path / "new", [g for g in standard_groups() if g["robot"] == "panda"])
    rc, out, _ = run_cli(capsys, base, new)
    assert rc == 0
    assert line_of(out, "panda", "lm", "reachable").endswith("only in NEW")
    assert line_of(out, "ur5e", "lm", "reachable").endswith("only in BASE")
    assert "no regression in 2 groups" in out


def test_a_summary_csv_file_is_accepted_in_place_of_a_directory(tmp_path, capsys):
    """BASE given as DIR/summary.csv, NEW as DIR: same result as two directories."""
    base = make_run(tmp_path / "base", standard_groups())
    new = make_run(tmp_path / "new", standard_groups({KEY: {"slowdown": 1.5}}))
    assert run_cli(capsys, base / "summary.csv", new)[0] == 1


def rewrite_summary(path, transform):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(transform(rows))


@pytest.mark.parametrize("case, expected", [
    ("missing", "ikbench: error: NEW: not a run directory: {new} does not exist\n"),
    ("not_a_run", "ikbench: error: NEW: not a run directory: {new} has no summary.csv\n"),
    ("columns", "ikbench: error: NEW {new}/summary.csv: columns do not match summary.csv: "
                "missing time_norm_median; unexpected time_norm\n"),
    ("suites", "ikbench: error: runs of different suites: BASE has reachable, unreachable; NEW has reachable\n"),
    ("tolerance", "ikbench: error: runs made under different rules are not compared: tol_pos (BASE 0.0001, NEW 1e-05); "
                  "re-run one with the other's arguments\n"),
    ("value", "ikbench: error: NEW {new}/summary.csv line 2: success_rate='high' is not a number\n"),
    ("slowdown", "ikbench: error: --max-slowdown must be a ratio >= 1 (1.25 = 25% slower), got 0.9\n"),
    ("not_number", "ikbench: error: argument --max-success-drop: must be a number, got 'one'\n"),
])
def test_bad_input_exits_2_with_one_line_naming_the_problem(tmp_path, capsys, case, expected):
    """Missing files, a non-run directory, mismatched columns, different suites or tolerances, a bad cell or option."""
    base = make_run(tmp_path / "base", standard_groups())
    new = tmp_path / "new"
    extra = []
    if case == "not_a_run":
        new.mkdir()
    elif case == "columns":
        make_run(new, standard_groups())
        rewrite_summary(new / "summary.csv",
                        lambda rows: [["time_norm" if c == "time_norm_median" else c for c in rows[0]]] + rows[1:])
    elif case == "suites":
        make_run(new, [g for g in standard_groups() if g["suite"] == "reachable"])
    elif case == "tolerance":
        make_run(new, standard_groups(), args={"tol_pos": 1e-5, "tol_rot": 1e-3, "strict": False})
    elif case == "value":
        make_run(new, standard_groups())
        rewrite_summary(new / "summary.csv",
                        lambda rows: [rows[0], rows[1][:5] + ["high"] + rows[1][6:]] + rows[2:])
    elif case in ("slowdown", "not_number"):
        make_run(new, standard_groups())
        extra = ["--max-slowdown", "0.9"] if case == "slowdown" else ["--max-success-drop", "one"]
    if case == "not_number":  # an argparse type error: argparse exits 2
        with pytest.raises(SystemExit) as e:
            run_cli(capsys, base, new, *extra)
        rc, (out, err) = e.value.code, capsys.readouterr()
    else:
        rc, out, err = run_cli(capsys, base, new, *extra)
    assert (rc, out) == (2, "")
    assert err == expected.format(new=new)


def test_summary_columns_are_those_of_design_md():
    """The columns compare insists on are DESIGN.md's list, in order (with the pose-only rate and the
    unreachable suite's excess error besides; the analytic ground truth's branches and the solution-set
    metrics come with it), then the median and p95 of each sim column, then the unstable episodes."""
    assert SUMMARY_COLUMNS == (
        "robot", "solver", "family", "suite", "n", "success_rate", "success_ci_low", "success_ci_high", "pose_ok_rate",
        "iters_median", "searches_median", "time_median_s", "time_p95_s", "time_fail_median_s", "time_norm_median",
        "pos_err_median", "pos_err_p95", "pos_err_p99", "pos_err_excess_median", "rot_err_median", "rot_err_p95",
        "rot_err_p99", "max_dq_norm_p95", "max_dq_raw_p95", "limit_violations", "collision_rate", "branches",
        "solutions_median",
        "wrong_rate", "missing_rate",
        *(f"{c}_{s}" for c in ("sim_time_s", "steps", "track_err_max", "track_err_rms", "qd_demand_peak", "qd_peak",
                               "vel_limit_hits", "jerk_rms", "flips", "step_time_p50_s", "step_time_p99_s",
                               "deadline_misses", "track_err_cmd_max", "track_err_cmd_rms")
          for s in ("median", "p95")), "unstable")


def test_empty_cells_read_as_missing_values(tmp_path):
    """An empty time_norm_median is None, not 0 or NaN, so it never passes as a number."""
    run = load_run(make_run(tmp_path / "r", standard_groups({KEY: {"norm": False}})), "BASE")
    assert run.rows[KEY]["time_norm_median"] is None
    assert math.isfinite(run.rows[("ur5e", "dls", "reachable")]["time_norm_median"])


def test_the_time_ratio_pairs_blocks_of_trials_so_cheap_targets_do_not_fake_a_speedup(tmp_path):
    """Trial 0 iterates 2x cheaper but is slowed in BASE only: paired blocks still give x1.0; unpaired would not."""
    import harness.ci.runs as hc

    base = load_run(make_run(tmp_path / "base", standard_groups({KEY: {"n": 200}})), "BASE")
    new = load_run(make_run(tmp_path / "new", standard_groups({KEY: {"n": 200}})), "NEW")
    a, b = dict(base.per_iter[KEY]), dict(new.per_iter[KEY])
    floor = min(a.values())
    a[0], b[0] = 1.4 * floor, 0.5 * floor  # the cheap target: quiet in NEW, disturbed in BASE
    assert hc.paired_floor_ratio(a, b) == pytest.approx(1.0)
    assert min(b.values()) / min(a.values()) < 0.5  # unpaired floors would call NEW twice as fast


def test_runs_with_different_seeds_compare_plain_floors(tmp_path):
    """Another seed means another target at each index: the ratio is then min(NEW) / min(BASE)."""
    base = load_run(make_run(tmp_path / "base", standard_groups()), "BASE")
    new = load_run(make_run(tmp_path / "new", standard_groups({KEY: {"slowdown": 1.5}}), seed=1), "NEW")
    from harness.ci.runs import same_trials, time_ratio

    assert not same_trials(base, new)
    assert time_ratio(base, new, KEY) == pytest.approx(1.5)
