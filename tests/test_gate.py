"""`ikbench gate DIR --rules FILE`: rules, baselines, the table, exit codes, and bad rules."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness import cli
from harness.ci.gate import RULE_KEYS, load_rules
from runfixtures import make_run, standard_groups

ROOT = Path(__file__).resolve().parents[1]
KEY = ("panda", "dls", "reachable")

RULES = """
baseline = "baselines/ref"

[[rule]]
name = "reliable"
solver = "dls"
suite = "reachable"
success_rate = ">= 0.95"
iters_median = "<= 20"

[[rule]]
name = "speed"
suite = "reachable"
time_norm_median = "<= 1.25 * baseline"
"""


def setup(tmp_path, rules=RULES, new_over=None, base_over=None):
    make_run(tmp_path / "rules" / "baselines" / "ref", standard_groups(base_over))
    (tmp_path / "rules" / "gates.toml").write_text(rules)
    run = make_run(tmp_path / "run", standard_groups(new_over))
    return run, tmp_path / "rules" / "gates.toml"


def gate(capsys, run, rules):
    rc = cli.main(["gate", str(run), "--rules", str(rules)])
    out, err = capsys.readouterr()
    return rc, out, err


def rows_of(out: str) -> list[list[str]]:
    lines = out.splitlines()
    return [line.split() for line in lines[1:lines.index("")]]


def test_a_run_like_its_baseline_passes_every_check(tmp_path, capsys):
    """Unchanged figures: exit 0, one table row per rule x selected group x metric, all pass."""
    run, rules = setup(tmp_path)
    rc, out, err = gate(capsys, run, rules)
    assert (rc, err) == (0, "")
    rows = rows_of(out)
    # rule 1: dls/reachable on 2 robots x 2 metrics; rule 2: reachable on 2 robots x 2 solvers x 1 metric
    assert len(rows) == 4 + 4
    assert all("pass" in r and "FAIL" not in r for r in rows)
    assert out.splitlines()[-1] == "gate: all 8 checks passed"
    assert rows[0][:9] == ["reliable", "panda", "dls", "reachable", "success_rate", "1", ">=", "0.95", "0.95"]


def test_a_fifty_percent_slower_solver_fails_its_baseline_rule_with_the_limit_shown(tmp_path, capsys):
    """time_norm_median 1.5x the baseline's: that check fails with measured 0.75 against 1.25 x 0.5 = 0.625."""
    run, rules = setup(tmp_path, new_over={KEY: {"slowdown": 1.5}})
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 1
    failed = [r for r in rows_of(out) if "FAIL" in r]
    assert failed == [["speed", "panda", "dls", "reachable", "time_norm_median", "0.75", "<=", "1.25", "*",
                       "baseline", "0.625", "FAIL", "baseline", "0.5;", "not", "re-measured:", "run.json", "has",
                       "no", "run", "arguments", "to", "repeat"]]  # a made-up run: nothing to rerun
    assert out.splitlines()[-1] == "gate: 1 of 8 checks failed"


def test_a_uniformly_slower_machine_passes_the_normalised_baseline_rule(tmp_path, capsys):
    """Seconds and the calibration both 1.6x longer: time_norm_median is unchanged and the gate passes."""
    host = {(r, s, u): {"machine": 1.6} for r in ("panda", "ur5e") for s in ("dls", "lm")
            for u in ("reachable", "unreachable")}
    run, rules = setup(tmp_path, new_over=host)
    assert gate(capsys, run, rules)[0] == 0


def test_a_success_floor_and_an_iteration_ceiling_fail_when_crossed(tmp_path, capsys):
    """18/20 successes and 25 median iterations break ">= 0.95" and "<= 20"."""
    run, rules = setup(tmp_path, new_over={("ur5e", "dls", "reachable"): {"successes": 18, "iters": 25}})
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 1
    failed = [r[:9] + [r[-1]] for r in rows_of(out) if "FAIL" in r]
    assert ["reliable", "ur5e", "dls", "reachable", "success_rate", "0.9", ">=", "0.95", "0.95", "FAIL"] in failed
    assert ["reliable", "ur5e", "dls", "reachable", "iters_median", "25", "<=", "20", "20", "FAIL"] in failed


def test_wildcards_and_lists_select_rows(tmp_path, capsys):
    """robot = "pan*" and solver = ["dls", "lm"] select the two panda solvers only."""
    run, rules = setup(tmp_path, rules='[[rule]]\nrobot = "pan*"\nsolver = ["dls", "lm"]\nsuite = "unreachable"\n'
                                       'max_dq_norm_p95 = "<= 1"\n')
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 0
    assert [r[1:4] for r in rows_of(out)] == [["panda", "dls", "unreachable"], ["panda", "lm", "unreachable"]]


def test_a_rule_that_selects_nothing_fails(tmp_path, capsys):
    """A gate that checks nothing must not pass: no row for suite near-singular is a FAIL."""
    run, rules = setup(tmp_path, rules='[[rule]]\nsuite = "near-singular"\nsuccess_rate = ">= 0.5"\n')
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 1
    assert "no row matches robot=*, solver=*, suite=near-singular" in out


def test_a_group_missing_from_the_baseline_fails_its_baseline_check(tmp_path, capsys):
    """A run row the baseline does not have cannot be compared: FAIL "not in the baseline"."""
    run, rules = setup(tmp_path, base_over=None)
    make_run(tmp_path / "rules" / "baselines" / "ref", [g for g in standard_groups() if g["robot"] == "panda"])
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 1
    failed = [r for r in rows_of(out) if "FAIL" in r]
    assert {tuple(r[1:3]) for r in failed} == {("ur5e", "dls"), ("ur5e", "lm")}
    assert all(" ".join(r).endswith("not in the baseline") for r in failed)


def test_an_empty_measured_value_fails(tmp_path, capsys):
    """A run without time_norm_median in a selected row fails that check with "no value"."""
    run, rules = setup(tmp_path, new_over={KEY: {"norm": False}})
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 1
    assert [r[-3:] for r in rows_of(out) if "FAIL" in r] == [["FAIL", "no", "value"]]


@pytest.mark.parametrize("rules, message", [
    ('[[rule]]\nsolver = "dls"\nsucess_rate = ">= 0.9"\n',
     "unknown key 'sucess_rate' in rule 1 of {rules}; known: " + ", ".join(sorted(RULE_KEYS))
     + "; did you mean 'success_rate'?"),
    ('baselines = "x"\n[[rule]]\nsuccess_rate = ">= 0.9"\n',
     "unknown key 'baselines' at the top of {rules}; known: baseline, rule; did you mean 'baseline'?"),
    ('[[rule]]\nsolver = "dsl"\nsuccess_rate = ">= 0.9"\n',
     "unknown solver 'dsl' in rule 1 of {rules}; known: {solvers}; did you mean 'dls'?"),
    ('[[rule]]\nsuite = "reachble"\nsuccess_rate = ">= 0.9"\n',
     "unknown suite 'reachble' in rule 1 of {rules}; known: near-singular, reachable, scene-shelf, scene-table, sim-path, sim-reach, sim-servo, sim-singular, trajectory, "
     "unreachable; "
     "did you mean 'reachable'?"),
    ('[[rule]]\nsuccess_rate = 0.9\n',
     "rule 1 of {rules}: success_rate = 0.9 must be a string like \">= 0.95\" or \"<= 1.25 * baseline\""),
    ('[[rule]]\nsuccess_rate = "at least 0.9"\n',
     "rule 1 of {rules}: success_rate = 'at least 0.9' must start with one of <=, <, >=, >, =="),
    ('[[rule]]\ntime_norm_median = "<= 1.25 * baseline"\n',
     "rule 1 of {rules}: needs a baseline run but neither the rule nor the file names one"),
    ('baseline = "baselines/ref"\n[[rule]]\ntime_ratio = "<= 1.25 * baseline"\n',
     "rule 1 of {rules}: time_ratio is already relative to the baseline; compare it with a number, e.g. \"<= 1.25\""),
    ('[[rule]]\ntime_norm_median = "<= 1.25 * basline"\n',
     "unknown name 'basline' in rule 1 of {rules}: time_norm_median '<= 1.25 * basline'; known: baseline; "
     "did you mean 'baseline'?"),
    ('[[rule]]\ntime_norm_median = "<= __import__(\'os\')"\n',
     "rule 1 of {rules}: time_norm_median: \"<= __import__('os')\": only numbers, + - * /, parentheses and "
     "'baseline' are allowed"),
    ('[[rule]]\nsolver = "dls"\n', "rule 1 of {rules}: no metric to check; give one of n, success_rate, "
     "success_ci_low, success_ci_high, pose_ok_rate, iters_median, searches_median, time_median_s, time_p95_s, "
     "time_fail_median_s, time_norm_median, pos_err_median, pos_err_p95, pos_err_p99, pos_err_excess_median, "
     "rot_err_median, rot_err_p95, rot_err_p99, max_dq_norm_p95, max_dq_raw_p95, limit_violations, collision_rate, branches, "
     "solutions_median, wrong_rate, missing_rate, sim_time_s_median, sim_time_s_p95, steps_median, steps_p95, track_err_max_median, track_err_max_p95, "
     "track_err_rms_median, track_err_rms_p95, qd_demand_peak_median, qd_demand_peak_p95, qd_peak_median, "
     "qd_peak_p95, vel_limit_hits_median, vel_limit_hits_p95, jerk_rms_median, jerk_rms_p95, flips_median, "
     "flips_p95, step_time_p50_s_median, step_time_p50_s_p95, step_time_p99_s_median, step_time_p99_s_p95, "
     "deadline_misses_median, deadline_misses_p95, track_err_cmd_max_median, track_err_cmd_max_p95, "
     "track_err_cmd_rms_median, track_err_cmd_rms_p95, unstable, time_floor_norm, time_ratio"),
    ('baseline = "baselines/none"\n[[rule]]\ntime_norm_median = "<= baseline"\n',
     "baseline (rule 1 of {rules}): not a run directory: {dir}/baselines/none does not exist"),
    ('rule = 3\n', "rules {rules}: no [[rule]] tables"),
])
def test_bad_rules_exit_2_with_one_line(tmp_path, capsys, rules, message):
    """Unknown keys, names and baseline names, non-string or malformed conditions, missing baselines: exit 2."""
    import solvers

    run, path = setup(tmp_path, rules=rules)
    rc, out, err = gate(capsys, run, path)
    assert (rc, out) == (2, "")
    assert err == "ikbench: error: " + message.format(rules=path, dir=path.parent,
                                                        solvers=", ".join(solvers.names())) + "\n"


def test_invalid_toml_and_a_directory_that_is_not_a_run_exit_2(tmp_path, capsys):
    """A TOML syntax error names the file; a DIR without summary.csv is not a run."""
    run, rules = setup(tmp_path, rules="[[rule]\n")
    rc, _, err = gate(capsys, run, rules)
    assert rc == 2 and err.startswith(f"ikbench: error: rules {rules}: not valid TOML: ")
    run, rules = setup(tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    rc, _, err = gate(capsys, empty, rules)
    assert (rc, err) == (2, f"ikbench: error: run: not a run directory: {empty} has no summary.csv\n")
    rc, _, err = gate(capsys, tmp_path / "nothing", rules)
    assert (rc, err) == (2, f"ikbench: error: run: not a run directory: {tmp_path / 'nothing'} does not exist\n")


def test_time_ratio_pairs_the_run_with_the_baseline_and_fails_a_fifty_percent_slowdown(tmp_path, capsys):
    """time_ratio <= 1.25: 1.5 for the slowed group (FAIL), 1 for the others (pass)."""
    rules = 'baseline = "baselines/ref"\n[[rule]]\nsuite = "reachable"\ntime_ratio = "<= 1.25"\n'
    run, path = setup(tmp_path, rules=rules, new_over={KEY: {"slowdown": 1.5}})
    rc, out, _ = gate(capsys, run, path)
    assert rc == 1
    rows = rows_of(out)
    assert [r[:9] for r in rows if "FAIL" in r] == [["#1", "panda", "dls", "reachable", "time_ratio", "1.5", "<=",
                                                    "1.25", "1.25"]]
    assert sum("pass" in r for r in rows) == 3


def test_time_ratio_without_trials_fails_with_the_reason(tmp_path, capsys):
    """A run without trials.csv has no paired floor: FAIL with "no value: needs trials.csv ..."."""
    rules = 'baseline = "baselines/ref"\n[[rule]]\nrobot = "panda"\nsolver = "dls"\nsuite = "reachable"\n' \
            'time_ratio = "<= 1.25"\n'
    run, path = setup(tmp_path, rules=rules)
    make_run(run, standard_groups(), trials=False)
    (run / "trials.csv").unlink()
    rc, out, _ = gate(capsys, run, path)
    assert rc == 1
    assert "no value: needs trials.csv and calibration.call_floor_s in the run and the baseline" in out


def test_expressions_support_offsets_and_parentheses(tmp_path, capsys):
    """"<= (baseline + 0.1) * 1.1" on time_norm_median 0.5: limit 0.66."""
    run, rules = setup(tmp_path, rules='baseline = "baselines/ref"\n[[rule]]\nrobot = "panda"\nsolver = "dls"\n'
                                       'suite = "reachable"\ntime_norm_median = "<= (baseline + 0.1) * 1.1"\n')
    rc, out, _ = gate(capsys, run, rules)
    assert rc == 0
    assert rows_of(out)[0][-4] == "0.66"


def test_the_committed_rules_parse_and_the_committed_baseline_passes_them():
    """results/gates.toml is valid, and its baseline run passes it (CI gates fresh runs against it)."""
    rules = ROOT / "results" / "gates.toml"
    assert load_rules(rules)
    rc = cli.main(["gate", str(ROOT / "results" / "baselines" / "ci"), "--rules", str(rules)])
    assert rc == 0
