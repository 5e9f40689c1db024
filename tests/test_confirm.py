"""`--confirm N` of gate and compare: a timing failure is re-measured with the run's own arguments.

Real runs, small ones: planar2 x dls x reachable, 40 trials, one worker. A "noisy moment" is
made by multiplying the run's recorded times (the solver itself is unchanged, so a rerun
measures it as fast as the baseline); a real slowdown by IKBENCH_TEST_SLOWDOWN, which the
reruns inherit like any change in the code would be.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

import slowdown  # the test-only slowdown plugin
from harness import cli
from harness.run import config, loop
from harness.ci import remeasure
from harness.ci.remeasure import DEFAULT_CONFIRM
from harness.ci.runs import FLOOR_METRIC, Run, load_run, pool
from harness.rundir import RunMeta
from harness.ci.gate import confirm, evaluate, load_rules

KEY = ("planar2", "dls", "reachable")
# The limit is wide (a rerun's own noise must not fail it), the made-up noise and the
# test slowdown far beyond it.
RULES = 'baseline = "base"\n[[rule]]\nname = "speed"\ntime_ratio = "<= 2.0"\n' \
        '[[rule]]\nname = "success"\nsuccess_rate = ">= baseline"\n'


def _run(out, n=40):
    cfg = config.RunConfig(robots=(KEY[0],), solvers=(KEY[1],), suites=(KEY[2],), n=n, seed=3, workers=1)
    loop.run(cfg, out, progress=False)
    return out


@pytest.fixture
def dls_8x_slower(monkeypatch):
    """dls 8x slower (tests/slowdown.py) in this process and in the runner's worker processes."""
    monkeypatch.setenv(slowdown.ENV, "dls=8")
    slowdown.install()
    yield
    slowdown.uninstall()


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("gate-confirm") / "base")


def _rules(tmp_path, base):
    d = tmp_path / "rules"
    d.mkdir()
    (d / "base").symlink_to(base, target_is_directory=True)
    (d / "gates.toml").write_text(RULES)
    return d / "gates.toml"


def _inflate(run_dir, factor):
    """Multiply every recorded time of trials.csv by ``factor``: a run measured in a noisy window."""
    path = run_dir / "trials.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for c in ("time_s", "time_per_iter_s", "time_norm"):
            if r[c]:
                r[c] = repr(float(r[c]) * factor)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _gate(capsys, run, rules, *extra):
    rc = cli.main(["gate", str(run), "--rules", str(rules), *extra])
    out, err = capsys.readouterr()
    return rc, out, err


def _row(out, rule):
    return next(line for line in out.splitlines() if line.startswith(rule + " "))


def test_a_noisy_moment_fails_as_measured_and_passes_when_re_measured(tmp_path, capsys, base):
    """Times x10 in trials.csv: --confirm 0 fails time_ratio (about 10, the limit is 2); the default reruns the group
    and it passes with the rerun's value, and the note keeps the first measurement."""
    rules = _rules(tmp_path, base)
    run = _run(tmp_path / "run")
    _inflate(run, 10.0)
    rc, out, err = _gate(capsys, run, rules, "--confirm", "0")
    assert rc == 1 and err == ""
    assert float(_row(out, "speed").split()[5]) > 2.0 and " FAIL " in _row(out, "speed")
    rc, out, err = _gate(capsys, run, rules)
    assert rc == 0, out
    # normally one rerun; a second one if the first met a noisy moment of its own
    reruns = err.splitlines()
    assert reruns[0] == f"gate: timing of planar2/dls/reachable failed; re-measuring it (rerun 1 of {DEFAULT_CONFIRM})"
    assert 1 <= len(reruns) <= DEFAULT_CONFIRM
    speed = _row(out, "speed")
    assert float(speed.split()[5]) <= 2.0 and " pass " in speed
    assert f"passed on rerun {len(reruns)} (measured " in speed
    assert out.splitlines()[-1] == "gate: all 2 checks passed (1 timing check passed on re-measurement)"


@pytest.mark.slow
def test_a_real_slowdown_fails_the_run_and_every_rerun(tmp_path, capsys, base, dls_8x_slower):
    """IKBENCH_TEST_SLOWDOWN=dls=8 in the run and so in its reruns: time_ratio fails three times; the
    table shows the best of the three (still about 8) and every value."""
    rules = _rules(tmp_path, base)
    run = _run(tmp_path / "run")
    rc, out, err = _gate(capsys, run, rules, "--confirm", "2")
    assert rc == 1
    assert len(err.splitlines()) == 2 and err.splitlines()[1].endswith("(rerun 2 of 2)")
    speed = _row(out, "speed")
    assert " FAIL " in speed and "failed the run and 2 reruns (measured " in speed
    measured = [float(v) for v in speed.split("(measured ")[1].rstrip(")").split(", ")]
    assert len(measured) == 3 and all(v > 2.0 for v in measured)
    assert float(speed.split()[5]) == pytest.approx(min(measured), rel=1e-3)
    assert " pass " in _row(out, "success")  # the slowdown changes no result
    assert out.splitlines()[-1] == "gate: 1 of 2 checks failed"


def test_only_timing_checks_are_re_measured(tmp_path, capsys, base):
    """A failed success floor is deterministic for the seed: no rerun, the check fails as measured."""
    d = tmp_path / "rules"
    d.mkdir()
    (d / "base").symlink_to(base, target_is_directory=True)
    (d / "gates.toml").write_text('baseline = "base"\n[[rule]]\nsuccess_rate = ">= baseline + 0.5"\n')
    rc, out, err = _gate(capsys, _run(tmp_path / "run"), d / "gates.toml")
    assert (rc, err) == (1, "")
    assert "re-measure" not in out and "rerun" not in out


def test_confirm_keeps_results_that_passed_and_reruns_nothing_then(tmp_path, base):
    """A run like its baseline: confirm() returns the results unchanged and runs nothing."""
    rules = load_rules(_rules(tmp_path, base))
    run = load_run(base, "run")
    results = evaluate(rules, run)
    assert all(r.passed for r in results)
    assert confirm(rules, run, results, attempts=2) == results


@pytest.mark.parametrize("value", ["-1", "two", "1.5"])
def test_a_bad_confirm_count_exits_2_naming_the_value(tmp_path, capsys, base, value):
    rules = _rules(tmp_path, base)
    with pytest.raises(SystemExit) as e:
        cli.main(["gate", str(base), "--rules", str(rules), "--confirm", value])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--confirm" in err and repr(value) in err and "non-negative integer" in err


def _compare(capsys, base, new, *extra):
    rc = cli.main(["compare", str(base), str(new), *extra])
    out, err = capsys.readouterr()
    return rc, out, err


def _verdict(out):
    return next(line for line in out.splitlines() if line.startswith(" ".join(KEY[:1])))


def test_compare_re_measures_a_slower_group_of_new_and_calls_it_ok(tmp_path, capsys, base):
    """NEW's times x10: --confirm 0 says REGRESSION (time x~10); by default NEW's group is rerun and
    the verdict is ok, showing the first ratio and the re-measured one."""
    new = _run(tmp_path / "new")
    _inflate(new, 10.0)
    rc, out, err = _compare(capsys, base, new, "--confirm", "0", "--max-slowdown", "2")
    assert (rc, err) == (1, "") and "REGRESSION: time x" in out
    rc, out, err = _compare(capsys, base, new, "--max-slowdown", "2")
    assert rc == 0, out
    assert err.splitlines()[0].startswith("compare: planar2/dls/reachable is slower (x")
    assert err.splitlines()[0].endswith(f"re-measuring it (rerun 1 of {DEFAULT_CONFIRM})")
    line = _verdict(out)
    assert "ok (time floor x" in line and "re-measured: x" in line
    assert out.splitlines()[-1] == "no regression in 1 groups"


@pytest.mark.slow
def test_compare_keeps_a_real_slowdown_after_its_reruns(tmp_path, capsys, base, dls_8x_slower):
    """IKBENCH_TEST_SLOWDOWN=dls=8: slower in NEW and both reruns; the reason lists all three ratios."""
    new = _run(tmp_path / "new")
    rc, out, err = _compare(capsys, base, new, "--max-slowdown", "2", "--confirm", "2")
    assert rc == 1 and len(err.splitlines()) == 2
    line = _verdict(out)
    assert "REGRESSION: time x" in line and "> 2 in NEW and 2 reruns (x" in line
    ratios = [float(v) for v in line.split("reruns (x")[1].rstrip(")").split(", ")]
    assert len(ratios) == 3 and all(r > 2 for r in ratios)


def test_a_run_made_at_another_commit_is_not_re_measured(tmp_path, capsys, base, monkeypatch):
    """NEW's run.json names another commit than the code here: rerunning would time other code, so
    the reason says why it was not re-measured and nothing is run. (The commit of the code here
    is fixed for the test: an installed, non-editable ikbench has none.)"""
    monkeypatch.setattr(remeasure, "git_commit", lambda: {"commit": "a" * 40, "dirty": False})
    new = _run(tmp_path / "new")
    _inflate(new, 10.0)
    meta = json.loads((new / "run.json").read_text())
    meta["git"] = {"commit": "f" * 40, "dirty": False}
    (new / "run.json").write_text(json.dumps(meta))
    rc, out, err = _compare(capsys, base, new, "--max-slowdown", "2")
    assert (rc, err) == (1, "")
    assert "(not re-measured: the run was made at commit ffffffffffff, the code here is aaaaaaaaaaaa)" in _verdict(out)


def _fake(per_trial: dict, unit: float) -> Run:
    """A Run of one group whose per-trial times per iteration are ``per_trial`` [s], calibration ``unit`` [s]."""
    per_iter = {KEY: {t: v / unit for t, v in per_trial.items()}}
    rows = {KEY: {FLOOR_METRIC: min(per_iter[KEY].values())}}
    return Run("x", Path("x"), rows, RunMeta({"calibration": {"call_floor_s": unit}}), True, per_iter)


def test_pool_keeps_each_trials_fastest_time_in_units_of_the_faster_calibration():
    """Trial times 1,4,3 us (unit 2 us) and 2,2 us (unit 1 us): pooled per trial 1,2,3 us, all in
    units of 1 us, the floor 1; a trial only in the run is kept."""
    run = _fake({0: 1e-6, 1: 4e-6, 2: 3e-6}, unit=2e-6)
    rerun = _fake({0: 2e-6, 1: 2e-6}, unit=1e-6)
    pooled = pool(run, rerun, KEY)
    assert pooled.per_iter[KEY] == pytest.approx({0: 1.0, 1: 2.0, 2: 3.0})
    assert pooled.rows[KEY][FLOOR_METRIC] == pytest.approx(1.0)
    assert pooled.meta.call_floor_s == 1e-6
    assert run.per_iter[KEY] == pytest.approx({0: 0.5, 1: 2.0, 2: 1.5})  # the run itself is unchanged


def test_pool_without_a_floor_on_one_side_returns_the_run():
    run = _fake({0: 1e-6}, unit=1e-6)
    bare = Run("y", Path("y"), {KEY: {FLOOR_METRIC: None}}, RunMeta(), False, {})
    assert pool(run, bare, KEY) is run
