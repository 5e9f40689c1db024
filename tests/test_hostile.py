"""Hostile input and failing machines: nothing wrong gets into a table, nothing hangs, one line instead of a traceback."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from harness import rundir
from harness.run import config, journal, loop, plan
from harness.task import suites

HAVE_PLOTS = all(importlib.util.find_spec(m) is not None for m in ("matplotlib", "imageio"))
HAVE_DASK = importlib.util.find_spec("distributed") is not None

TESTS = Path(__file__).resolve().parent
ROBOT, SUITES_ = "planar2", ("reachable", "trajectory")


def _env(**kw):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["IKBENCH_PLUGINS"] = "faulty_solvers"
    env.update(kw)
    return env


# Limits of this module are generous or relative (to a command that fails at once, timed beside it): CI
# runs beside other work, and a loaded machine takes seconds to start an interpreter and import MuJoCo.
PROCESS_TIMEOUT = 300  # [s] for a command that must end by itself


def ikbench(*args, timeout=PROCESS_TIMEOUT, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.cli", *map(str, args)], env=_env(), capture_output=True,
                          text=True, timeout=timeout, **kw)


def _one_line_error(r, code=2) -> str:
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("ikbench: error: "), r.stderr
    return lines[0]


def _rows(path: Path, drop=rundir.TIME_COLUMNS):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    idx = {rows[0].index(c) for c in drop if c in rows[0]}
    return [[v for i, v in enumerate(r) if i not in idx] for r in rows]


# --- the journal on resume ----------------------------------------------------------------------

CFG = config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=SUITES_, n=4, seed=5, workers=1)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("hostile") / "reference"
    loop.run(CFG, out, progress=False)
    return out


def _as_journal(ref: Path, out: Path) -> Path:
    """``out``: the run of ``ref`` as if killed after every trial was journaled (run.json "running")."""
    out.mkdir()
    meta = json.loads((ref / "run.json").read_text())
    meta["status"] = "running"
    (out / "run.json").write_text(json.dumps(meta))
    j = journal.Journal(out)
    trials = list(csv.reader(open(ref / "trials.csv")))[1:]
    hist = list(csv.reader(open(ref / "histories.csv")))[1:]
    frames = list(csv.reader(open(ref / "frames.csv")))[1:]
    for ci, key in enumerate(tuple(k) for k in meta["plan"]):
        for r in trials:
            if tuple(r[:3]) == key:
                h = [x for x in hist if tuple(x[:3]) == key and x[3] == r[3]]
                f = [x for x in frames if tuple(x[:3]) == key and x[3] == r[3]]
                j.add_trial(ci, r, h, f)
    j.flush(force=True)
    return out


def _assert_like(out: Path, ref: Path) -> None:
    for name in ("trials.csv", "histories.csv", "frames.csv"):
        assert _rows(out / name) == _rows(ref / name), name
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


def _tear_last_line(p: Path) -> None:
    data = p.read_bytes()
    p.write_bytes(data[:-5])


@pytest.mark.parametrize("kind,ci", [("hist", 0), ("frames", 1)])
def test_a_torn_history_or_frame_line_reruns_its_trial(tmp_path, reference, capsys, kind, ci):
    """The last history (or frame) line torn, its trial row whole: resume runs that trial again, so
    histories.csv (frames.csv) is whole."""
    out = _as_journal(reference, tmp_path / "torn")
    _tear_last_line(out / journal.JOURNAL / f"c{ci:05d}.{kind}.csv")
    res = loop.run(CFG, out, resume=True, progress=False)
    assert res.trials == 1
    _assert_like(out, reference)
    assert "note: dropped 1 journal line(s)" in capsys.readouterr().err


def test_a_made_up_journal_row_is_not_a_result(tmp_path, reference, capsys):
    """A well-formed row for a trial that never ran, with a wrong seed and a made-up success, and one with an
    index out of range: dropped with a note, the trial runs."""
    out = _as_journal(reference, tmp_path / "forged")
    p = out / journal.JOURNAL / "c00000.trials.csv"
    lines = p.read_text().splitlines(keepends=True)
    real = next(csv.reader([lines[2]]))
    assert real[3] == "2"
    forged = list(real)
    forged[4] = str(int(real[4]) + 1)
    forged[5], forged[6], forged[8] = "1", "converged", "0.0"
    beyond = list(real)
    beyond[3] = "9"
    beyond[4] = str(suites.trial_seed(CFG.seed, ROBOT, "reachable", 9))
    lines[2] = journal.csv_line(forged)
    p.write_text("".join(lines) + journal.csv_line(beyond))
    res = loop.run(CFG, out, resume=True, progress=False)
    assert res.trials == 1
    _assert_like(out, reference)
    err = capsys.readouterr().err
    assert "note: dropped 2 journal line(s) of planar2 dls reachable (trial 2: seed=" in err


def test_garbage_journal_lines_are_dropped_with_a_note(tmp_path, reference, capsys):
    """A non-integer trial, invalid UTF-8 and pos_err=abc: no traceback, the trials run again."""
    out = _as_journal(reference, tmp_path / "garbage")
    p = out / journal.JOURNAL / "c00000.trials.csv"
    rows = [next(csv.reader([x])) for x in p.read_text().splitlines()]
    rows[0][3] = "zero"
    rows[1][8] = "abc"
    lines = [journal.csv_line(r).encode() for r in rows]
    lines[2] = lines[2].replace(b"dls", b"dl\xff\xfe")
    p.write_bytes(b"".join(lines) + b"\xff\xfe,,,\n")
    res = loop.run(CFG, out, resume=True, progress=False)
    assert res.trials == 3
    _assert_like(out, reference)
    assert "note: dropped 4 journal line(s) of planar2 dls reachable" in capsys.readouterr().err


def _set(**cells):
    def edit(row):
        for c, v in cells.items():
            row[rundir.TRIAL_COLUMNS.index(c)] = v
    return edit


@pytest.mark.parametrize("edit,why", [
    (_set(rot_err="3.0"), "success=1 with rot_err=3.0 above 0.001"),
    (_set(pos_err="0.5"), "success=1 with pos_err=0.5 above 0.0001"),
    (_set(limit_violation="0.5"), "success=1 with limit_violation=0.5 (q outside the joint limits)"),
    (_set(pose_ok="0"), "success=1 with pose_ok=0"),
    (_set(error="solver crashed"), "success=1 with an error ('solver crashed')"),
    (_set(pose_ok="banana"), "pose_ok='banana' is not 0 or 1"),
    (_set(time_s="-0.001"), "time_s='-0.001' is negative"),
    (_set(time_s="inf"), "time_s='inf' is not a finite number"),
    (_set(time_norm="nan"), "time_norm='nan' is not a finite number"),
    (_set(iterations="-3"), "iterations='-3' is negative"),
    (_set(iterations="2.5"), "iterations='2.5' is not an integer"),
    (_set(searches="abc"), "searches='abc' is not an integer"),
    (_set(status="tracked"), "status='tracked' is not a status of suite reachable"),
    (_set(steps="40"), "steps is given on the point suite reachable"),
    (_set(time_per_iter_s="1.0"), "time_per_iter_s=1.0 above time_s="),
])
def test_a_self_contradictory_journal_row_is_dropped_and_its_trial_runs_again(tmp_path, reference, capsys, edit,
                                                                              why):
    """A success that is not one (out of tolerance, outside the limits, pose_ok=0, with an error text), a flag
    that is not 0/1, a negative or infinite time, a negative or fractional count, a status of another suite:
    the row as a whole is checked, dropped with the reason, and its trial runs again, so trials.csv and
    summary.csv are the uninterrupted run's."""
    out = _as_journal(reference, tmp_path / "j")
    p = out / journal.JOURNAL / "c00000.trials.csv"
    rows = [next(csv.reader([x])) for x in p.read_text().splitlines()]
    assert rows[1][rundir.TRIAL_COLUMNS.index("success")] == "1"
    edit(rows[1])
    p.write_text("".join(journal.csv_line(r) for r in rows))
    res = loop.run(CFG, out, resume=True, progress=False)
    assert res.trials == 1
    _assert_like(out, reference)
    assert _rows(out / "summary.csv", rundir.SUMMARY_TIME_COLUMNS) == _rows(reference / "summary.csv",
                                                                           rundir.SUMMARY_TIME_COLUMNS)
    err = capsys.readouterr().err
    assert f"note: dropped 1 journal line(s) of planar2 dls reachable (trial 1: {why}" in err, err


@pytest.fixture(scope="module")
def varied_run(tmp_path_factory):
    """A run whose rows are of every kind the harness writes: successes, failures, errors, timeouts, lies,
    limits, garbage, unreachable targets, a trajectory and sim episodes."""
    import faulty_solvers

    faulty_solvers.install()
    try:
        cfg = config.RunConfig(robots=(ROBOT, "planar3"), solvers=("dls", "fault-raise", "fault-nan", "fault-overrun",
                                                                   "fault-lie", "fault-limits", "fault-garbage"),
                               suites=("reachable", "near-singular", "unreachable", "trajectory", "sim-reach",
                                       "sim-path"), n=6, sim_n=2, sim="kinematic", seed=1, timeout=0.2, workers=2)
        out = tmp_path_factory.mktemp("varied") / "run"
        loop.run(cfg, out, progress=False)
    finally:
        faulty_solvers.uninstall()
    return cfg, out


@pytest.mark.slow
def test_every_row_the_harness_writes_passes_the_journal_check(varied_run):
    """The check drops only what the harness never writes: every row of a varied run passes it, so a resume
    reruns nothing that was right."""
    from harness.rundir import cells

    cfg, out = varied_run
    rows = list(csv.reader(open(out / "trials.csv")))[1:]
    kinds = {(r[2], r[7], r[5]) for r in rows}
    assert {"error", "timeout", "converged", "tracked"} <= {k[1] for k in kinds}, kinds
    for r in rows:
        assert journal.trial_row_problem(r, (r[0], r[1], r[2]), cfg.seed, cfg.n_for(r[2]), cfg.tol_pos,
                                         cfg.tol_rot) == "", r
    for name, cols, decl in (("histories.csv", rundir.HISTORY_COLUMNS, cells.HISTORY_CELLS),
                             ("frames.csv", rundir.FRAME_COLUMNS, cells.FRAME_CELLS)):
        for r in list(csv.reader(open(out / name)))[1:]:
            cells.parse_row(decl, cols, r)
    for r in list(csv.reader(open(out / "summary.csv")))[1:]:
        assert cells.summary_row_problem(r) == "", r


def test_every_column_has_a_declaration():
    """A column named in the schema is checked from the moment it is declared: none is left out."""
    from harness.rundir import cells

    for columns, declared in ((rundir.TRIAL_COLUMNS, cells.TRIAL_CELLS), (rundir.SUMMARY_COLUMNS, cells.SUMMARY_CELLS),
                              (rundir.FRAME_COLUMNS, cells.FRAME_CELLS), (rundir.HISTORY_COLUMNS, cells.HISTORY_CELLS)):
        assert set(columns) <= set(declared), set(columns) - set(declared)
    with pytest.raises(RuntimeError, match="columns without a declaration: \\['new_col'\\]"):
        cells._check_declared(rundir.TRIAL_COLUMNS + ("new_col",), cells.TRIAL_CELLS, "trials.csv")


def test_a_vector_cell_is_checked_number_by_number():
    """A cell of space-separated floats (a configuration, a pose): its count, each number, its range."""
    from harness.rundir.cells import Cell, CellError

    q = Cell("floats", lo=-10, hi=10, size=3)
    assert q.parse("q", "0.5 -1.0 2.25") == (0.5, -1.0, 2.25)
    with pytest.raises(CellError, match="has 13 numbers, not a multiple of 12"):
        Cell("floats", per=12).parse("target", " ".join(["0.5"] * 13))
    assert len(Cell("floats", per=12).parse("target", " ".join(["0.5"] * 24))) == 24
    for text, why in (("0.5 1.0", "has 2 numbers, expected 3"), ("0.5 x 1", "'x' is not a number"),
                      ("0.5 nan 1", "'nan' is not a finite number"), ("0.5 11 1", "'11' is above 10"),
                      ("0.5  1", "'' is not a number")):
        with pytest.raises(CellError, match=why):
            q.parse("q", text)


def test_units_hold_no_per_trial_state(tmp_path):
    """n = 10^9: making and handing out units allocates a few kilobytes, not bytes per trial; so does an
    empty journal's done set, and a resumed one's is a bit per trial."""
    cfg = config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=("reachable",), n=10**9)
    j = journal.Journal(tmp_path)
    combos = [plan.Combo(0, ROBOT, "dls", "reachable")]
    tracemalloc.start()
    units = plan.Units(combos, cfg, lambda i: j.done(i, cfg.n), workers=2)
    for _ in range(3):
        units.popleft()
    size, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert units.remaining == 10**9
    assert peak < 100_000, peak
    d = journal.Done(10**6)
    d.add(5)
    assert 5 in d and 6 not in d and len(d) == 1 and len(d.bits) == 125_000


def _random_trial_rows(n: int, seed: int = 0) -> list[dict]:
    """trials.csv rows (strings) with NaNs, infinities, empty cells, ties and failures."""
    import numpy as np

    rng = np.random.default_rng(seed)
    special = {"max_dq_raw": ["nan", "inf", ""], "pos_err": ["inf", "", "0.0"], "rot_err": ["", "1e-300", "0.0"]}
    rows = []
    for i in range(n):
        v = {c: "" for c in rundir.TRIAL_COLUMNS}
        v.update(robot=ROBOT, solver="dls", suite="reachable", trial=str(i), seed=str(i), status="converged",
                 success=str(int(rng.random() < 0.7)), pose_ok=str(int(rng.random() < 0.8)),
                 iterations=str(int(rng.integers(1, 50))), searches=str(int(rng.integers(1, 4))))
        for c in ("pos_err", "rot_err", "time_s", "time_per_iter_s", "time_norm", "max_dq_norm", "max_dq_raw",
                  "pos_err_excess", "limit_violation"):
            odd = special.get(c, ["", "0.0", "5e-324"])
            v[c] = odd[int(rng.integers(len(odd)))] if rng.random() < 0.01 else repr(float(np.exp(rng.normal(-8, 3))))
        rows.append(v)
    if n > 4:
        rows[3]["time_s"] = rows[4]["time_s"]  # a tie
    return rows


def _same(a: dict, b: dict) -> bool:
    import math

    return a.keys() == b.keys() and all(
        x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
        for x, y in zip(a.values(), b.values()))


@pytest.mark.parametrize("n", [1, 2, 7, 400, 3001])
def test_the_summary_in_bounded_memory_is_numpys(n):
    """Columns held 7 values at a time (the rest in temporary files): every median and percentile is what
    numpy gives over all the values, NaNs and infinities included."""
    import numpy as np

    from harness.rundir import stats

    rows = _random_trial_rows(n, seed=n)
    held = rundir.summarize(rows, hold=10**9)
    spilled = rundir.summarize(rows, hold=7)
    assert _same(held, spilled), (held, spilled)
    times = np.array([float(r["time_s"]) for r in rows if r["time_s"] != "" and r["success"] == "1"])
    assert held["time_p95_s"] == (np.percentile(times, 95) if times.size else None) or np.isnan(times).any()
    rng = np.random.default_rng(n)
    for a in (rng.normal(size=n), rng.integers(-2, 3, size=n).astype(float),
              rng.choice([0.0, np.inf, -np.inf, 5e-324, 1.0], size=n)):
        col = stats.Column(hold=3)
        for x in a.tolist():
            col.add(x)
        with np.errstate(invalid="ignore"):  # inf - inf in numpy's interpolation
            want = (np.median(a), np.percentile(a, 95), np.percentile(a, 99))
        for got, want in zip((col.median(), col.percentile(95), col.percentile(99)), want):
            assert got == want or (np.isnan(got) and np.isnan(want)), (got, want)
        col.close()


def _journal_of(out: Path, rows: list[dict], seed: int = 0) -> None:
    """A journal of ``rows`` for combination 0, in shuffled order with some rows given twice."""
    import random

    d = out / journal.JOURNAL
    d.mkdir(parents=True)
    order = list(range(len(rows))) + list(range(0, len(rows), 97))
    random.Random(seed).shuffle(order)
    with open(d / "c00000.trials.csv", "w", newline="") as f:
        for i in order:
            f.write(journal.csv_line([rows[i][c] for c in rundir.TRIAL_COLUMNS] + [0, 0]))


def _finalize_peak(tmp_path: Path, n: int) -> tuple[int, Path, list[dict]]:
    rows = _random_trial_rows(n, seed=1)
    out = tmp_path / f"n{n}"
    _journal_of(out, rows)
    cfg = config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=("reachable",), n=n)
    j = journal.Journal(out)
    tracemalloc.start()
    loop.finalize(out, cfg, [plan.Combo(0, ROBOT, "dls", "reachable")], j, hold=500)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak, out, rows


@pytest.mark.slow
def test_finalize_memory_does_not_grow_with_n(tmp_path):
    """The journal of 2,000 and of 20,000 trials (shuffled, some given twice), sorted 500 rows at a time:
    the same peak memory; trials.csv is sorted with the first of each trial, summary.csv exact."""
    small, _, _ = _finalize_peak(tmp_path, 2_000)
    large, out, rows = _finalize_peak(tmp_path, 20_000)
    assert large < 1.5 * small, (small, large)
    got = list(csv.DictReader(open(out / "trials.csv")))
    assert [r["trial"] for r in got] == [str(i) for i in range(20_000)]
    assert got == [{c: r[c] for c in rundir.TRIAL_COLUMNS} for r in rows]
    summary = next(csv.DictReader(open(out / "summary.csv")))
    want = rundir.summarize(rows, hold=10**9, family="differential")
    assert summary == {k: rundir.fmt(want[k]) for k in rundir.SUMMARY_COLUMNS}
    assert not [p for p in (out / journal.JOURNAL).iterdir() if p.name.startswith(".")]


def test_a_run_of_a_billion_trials_stays_small_and_stops_with_the_resume_command(tmp_path):
    """--n 10^9 under a 3 GB address-space limit: nothing per trial is allocated up front, the parent stays
    below 400 MB resident while trials run, and Ctrl-C leaves a resumable run."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "harness.cli", *RUN[:-5], "--n", str(10**9), "--workers", "1",
                          "--no-progress", "--out", str(out)], env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=limit)
    try:
        _wait_for(lambda: _journal_lines(out) >= 50, p, timeout=240)
        rss = next(int(x.split()[1]) for x in open(f"/proc/{p.pid}/status") if x.startswith("VmHWM"))
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=PROCESS_TIMEOUT)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert err.strip() == f"ikbench: interrupted; continue with: ikbench run --resume {out}"
    assert rss < 400_000, rss  # [kB]
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


# --- refused at the command line ----------------------------------------------------------------

RUN = ["run", "--robots", ROBOT, "--solvers", "dls", "--suites", "reachable", "--n", "2", "--workers", "1",
       "--no-progress"]


@pytest.mark.parametrize("args,text", [
    (["--timeout", "1e300"], "argument --timeout: must be a positive number at most 1e+06 s, got '1e300'"),
    (["--max-iters", "1" + "0" * 21], "argument --max-iters: must be a positive integer at most 1000000000"),
    (["--max-iters", "1e21"], "argument --max-iters: must be a positive integer, got '1e21'"),
    (["--out", ""], "--out: empty value ''; give a directory"),
    (["--n", "9" * 26], "argument --n: must be a positive integer at most 1000000000, got '" + "9" * 26 + "'"),
    (["--sim-n", "1" + "0" * 12], "argument --sim-n: must be a positive integer at most 1000000000"),
    (["--searches", "10000000"], "argument --searches: must be a positive integer at most 1000000"),
    (["--workers", "100000"], "argument --workers: must be a positive integer at most 256"),
    (["--seed", str(2**64)], "argument --seed: must be a non-negative integer at most 9223372036854775807"),
    (["--tol-pos", "5"], "argument --tol-pos: must be a positive number at most 1 m, got '5'"),
    (["--tol-rot", "4"], "argument --tol-rot: must be a positive number at most 3.14159 rad, got '4'"),
    (["--protocol", "time", "--budget-ms", "1e10"], "argument --budget-ms: must be a positive number at most 1e+09 ms"),
    (["--protocol", "time", "--budget-ms", "300000", "--timeout", "2"],
     "budget_ms 300000 ms is more than the timeout of 2 s: a target's budget must fit in one solve's timeout"),
    (["--executor", "dask", "--scheduler", ""], "--scheduler: empty value ''; give an address"),
    pytest.param(["--executor", "dask", "--scheduler", "inproc://x"],
                 "bad Dask scheduler address 'inproc://x' (from --scheduler): inproc:// names a scheduler inside one "
                 "process", marks=pytest.mark.skipif(not HAVE_DASK, reason="dask.distributed is not installed "
                                                                           "(pip install '.[distributed]')")),
])
def test_values_that_cannot_run_are_refused(tmp_path, args, text):
    r = ikbench(*RUN, "--out", tmp_path / "x", *args) if "--out" not in args else ikbench(*RUN, *args)
    assert text in _one_line_error(r)
    assert not (tmp_path / "x").exists()


def test_run_config_refuses_values_beyond_what_can_run():
    with pytest.raises(config.InputError, match="timeout must be at most 1e"):
        config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=("reachable",), timeout=1e300)
    with pytest.raises(config.InputError, match="max_iters must be at most 1000000000"):
        config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=("reachable",), max_iters=10**21)
    with pytest.raises(config.InputError, match="--scheduler: empty address"):
        config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=("reachable",), executor="dask", scheduler="")


@pytest.fixture(scope="module")
def plugin_run(tmp_path_factory):
    """A finished run of a plugin's solver (fault-slow, from faulty_solvers)."""
    out = tmp_path_factory.mktemp("plugin") / "run"
    r = ikbench("run", "--robots", ROBOT, "--solvers", "fault-slow", "--suites", "reachable", "--n", "2",
                "--workers", "1", "--no-progress", "--out", out)
    assert r.returncode == 0, r.stderr
    return out


def _copy_as(src: Path, dst: Path, **changes) -> Path:
    shutil.copytree(src, dst)
    meta = json.loads((dst / "run.json").read_text())
    for k, v in changes.items():
        if v is None:
            meta.pop(k, None)
        else:
            meta[k] = v
    (dst / "run.json").write_text(json.dumps(meta))
    return dst


def _numeric_actions(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                for a in _numeric_actions(sub):
                    yield (name,) + a
        elif action.type is not None and action.option_strings:
            try:
                action.type("1")
            except Exception:  # noqa: BLE001 (not a number type)
                continue
            if isinstance(action.type("1"), (int, float)):
                yield (action.option_strings[0], action)


def test_every_number_a_user_can_give_has_a_documented_upper_bound():
    """Each numeric option of every command refuses a value beyond its bound, and docs/exit-codes.md names it."""
    import argparse

    from harness.cli.main import build_parser

    doc = (TESTS.parent / "docs" / "exit-codes.md").read_text()
    seen = []
    for command, option, action in _numeric_actions(build_parser()):
        if command == "compare" and option in ("--max-slowdown", "--max-success-drop"):
            continue  # compare checks its thresholds itself
        with pytest.raises(argparse.ArgumentTypeError, match="at most"):
            action.type("1" + "0" * 30)
        assert f"`{option}`" in doc, (command, option)
        seen.append((command, option))
    assert ("run", "--n") in seen and ("bench", "--batch-n") in seen and ("gate", "--confirm") in seen


def test_a_resume_of_a_run_json_with_an_n_beyond_the_bound_is_one_line(tmp_path, plugin_run):
    """A run.json edited to n = 10^26: one line, exit 2, never an OverflowError."""
    meta = json.loads((plugin_run / "run.json").read_text())
    meta["args"]["n"] = 10**26
    out = _copy_as(plugin_run, tmp_path / "r", status="interrupted", args=meta["args"])
    line = _one_line_error(ikbench("run", "--resume", out))
    assert "n must be at most 1000000000" in line, line


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "link-to-dev-zero", "huge"])
def test_a_config_that_is_no_benchmark_file_is_one_line_at_once(tmp_path, kind):
    """--config naming a FIFO (which would block for ever), /dev/zero or a link to it (which never ends), or a
    regular file beyond the bound: one line, exit 2, within seconds, nothing written."""
    p = tmp_path / "bench.toml"
    if kind == "fifo":
        os.mkfifo(p)
        why = "is a FIFO, not a regular file"
    elif kind == "dev-zero":
        p = Path("/dev/zero")
        why = "is a character device, not a regular file"
    elif kind == "link-to-dev-zero":
        p.symlink_to("/dev/zero")
        why = "is a character device (through a symbolic link), not a regular file"
    else:
        p.write_text("# " + "x" * (2 << 20) + "\n")
        why = "is larger than 1 MiB, the most ikbench reads of it"
    t0 = time.monotonic()
    line = _one_line_error(ikbench("run", "--config", p, "--out", tmp_path / "o"))  # a FIFO: would never end
    assert line == f"ikbench: error: --config {p}: {why}"
    assert not (tmp_path / "o").exists()


EVIL = "d\u001b[2J\u001b]0;pwned\u0007\u202e"  # clear the screen, set the window title, reverse the line


def _toml_escaped(text: str) -> str:
    return "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in text)


@pytest.mark.slow
def test_labels_from_a_benchmark_file_reach_the_terminal_escaped(tmp_path):
    """A label with escape codes, a bell, a bidi override and a newline (forging a table line): run, report,
    gate and plot print it escaped; trials.csv keeps it as given."""
    f = tmp_path / "bench.toml"
    f.write_text('n = 2\nsuites = ["reachable"]\nworkers = 1\n'
                 '[[robot]]\nname = "planar2"\nlabel = "p\\nplanar2  dls  reachable  99  100.0  forged"\n'
                 f'[[solver]]\nlabel = "{_toml_escaped(EVIL)}"\nuse = "dls"\n')
    out = tmp_path / "run"
    runs = [ikbench("run", "--config", f, "--no-progress", "--out", out)]
    assert runs[0].returncode == 0, runs[0].stderr
    rules = tmp_path / "rules.toml"
    rules.write_text('[[rule]]\nrobot = "*"\nsolver = "*"\nsuite = "*"\ncheck = "success_rate >= 0.99"\n')
    runs += [ikbench("report", out), ikbench("gate", out, "--rules", rules, "--confirm", "0")]
    if HAVE_PLOTS:
        runs.append(ikbench("plot", out, "--no-animation"))
    for r in runs:
        for text in (r.stdout, r.stderr):
            assert not any(c in text for c in "\x1b\x07\u202e"), (r.args, text)
            assert not [x for x in text.splitlines() if "forged" in x and not x.startswith(("p\\n", "run "))], text
    assert "d\\x1b[2J\\x1b]0;pwned\\x07\\u202e" in runs[1].stdout
    labels = {(r["robot"], r["solver"]) for r in csv.DictReader(open(out / "trials.csv"))}
    assert labels == {("p\nplanar2  dls  reachable  99  100.0  forged", EVIL)}


def test_a_sim_only_run_reports_its_episodes_not_n(tmp_path):
    """--sim-n 3 on sim suites alone: the header names 3 episodes and no n of 200."""
    from harness.reports import table

    cfg = config.RunConfig(robots=(ROBOT,), solvers=("dls",), suites=("sim-reach",), n=200, sim_n=3,
                           sim="kinematic", workers=1)
    out = tmp_path / "run"
    loop.run(cfg, out, progress=False)
    head = table.report(out).splitlines()[0]
    assert "n 200" not in head and "sim suites: 3 episodes, kinematic mode" in head, head


def test_resume_with_seed_0_is_refused(plugin_run):
    assert "(got --seed)" in _one_line_error(ikbench("run", "--resume", plugin_run, "--seed", "0"))


def test_resume_without_the_plugin_names_the_module_from_run_json(tmp_path, plugin_run):
    out = _copy_as(plugin_run, tmp_path / "r", status="interrupted")
    r = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--resume", str(out)], capture_output=True,
                       text=True, env=_env(IKBENCH_PLUGINS=""), timeout=PROCESS_TIMEOUT)
    line = _one_line_error(r)
    assert "solver 'fault-slow' of this run is not registered here; run.json names the plugin module(s) " \
           "faulty_solvers: set IKBENCH_PLUGINS=faulty_solvers" in line


def test_resume_of_a_run_json_without_a_plan_says_so(tmp_path, plugin_run):
    out = _copy_as(plugin_run, tmp_path / "r", status="running", plan=None)
    line = _one_line_error(ikbench("run", "--resume", out))
    assert "run.json has no plan" in line and "available" not in line


def test_gate_rules_that_are_a_directory_say_so(tmp_path, plugin_run):
    line = _one_line_error(ikbench("gate", plugin_run, "--rules", tmp_path))
    assert f"rules {tmp_path}: is a directory; give the TOML rules file" in line
    os.mkfifo(tmp_path / "rules.toml")  # a FIFO would block the reader for ever
    line = _one_line_error(ikbench("gate", plugin_run, "--rules", tmp_path / "rules.toml"))
    assert line == f"ikbench: error: rules {tmp_path / 'rules.toml'}: is a FIFO, not a regular file"


@pytest.mark.parametrize("call,text", [("sys.exit(3)", "sys.exit(3)"), ("os._exit(0)", "os._exit(0)")])
def test_a_plugin_that_exits_at_import_is_one_line(tmp_path, call, text):
    """sys.exit, or os._exit (which would end ikbench at once with exit 0 and no line), at a plugin's import."""
    (tmp_path / "exits_at_import.py").write_text(f"import os, sys\n{call}\n")
    env = _env(IKBENCH_PLUGINS="exits_at_import")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    r = subprocess.run([sys.executable, "-m", "harness.cli", *RUN, "--out", str(tmp_path / "x")],
                       capture_output=True, text=True, env=env, timeout=PROCESS_TIMEOUT)
    line = _one_line_error(r)
    assert f"cannot import plugin module 'exits_at_import' (from $IKBENCH_PLUGINS): it called {text} at import" in line
    assert not (tmp_path / "x").exists()


# --- compare, report and plot on bad files; a full or closed output -------------------------------

def _edit_csv(path: Path, edit) -> None:
    rows = list(csv.reader(open(path, newline="")))
    rows = edit(rows[0], rows) or rows
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)


def _nan_times(h, rows):
    for r in rows[1:]:
        r[h.index("time_per_iter_s")] = "nan"


def _cut(path):
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])


@pytest.mark.parametrize("case,edit,text", [
    ("header-only", lambda p: _edit_csv(p / "trials.csv", lambda h, rows: rows[:1]), "0 rows of planar2/dls/reachable"),
    ("nan-times", lambda p: _edit_csv(p / "trials.csv", _nan_times), "time_per_iter_s='nan' is not a finite number"),
    ("truncated", lambda p: _cut(p / "trials.csv"), "(a cut or edited file)"),
    ("nan-success", lambda p: _edit_csv(p / "summary.csv", lambda h, rows: rows[1].__setitem__(
        h.index("success_rate"), "nan")), "cannot compare BASE and NEW: planar2/dls/reachable: no NEW success_rate"),
])
def test_compare_that_cannot_judge_is_bad_input(tmp_path, reference, case, edit, text):
    """A check that cannot be made is exit 2, never "no regression"."""
    new = tmp_path / case
    shutil.copytree(reference, new)
    edit(new)
    r = ikbench("compare", reference, new, "--confirm", "0")
    assert text in _one_line_error(r)
    assert "no regression" not in r.stdout


def _summary_edit(kind):
    def edit(h, rows):
        if kind == "zz":
            rows[1][h.index("success_rate")] = "zz"
        elif kind == "short":
            rows[1] = rows[1][:5]
        elif kind == "ci":
            rows[1][h.index("success_ci_low")] = ""
        elif kind == "inf":
            rows[1][h.index("success_rate")] = "inf"
        elif kind == "7.5":
            rows[1][h.index("success_rate")] = "7.5"
        elif kind == "n":
            rows[1][h.index("n")] = "-5"
        elif kind == "outside":
            rows[1][h.index("success_rate")] = "0.01"
    return edit


@pytest.mark.parametrize("kind,text", [("zz", "success_rate='zz' is not a number"), ("short", f"5 cells, expected {len(rundir.SUMMARY_COLUMNS)}"),
                                       ("ci", "has no success_ci_low"),
                                       ("inf", "line 2: success_rate='inf' is not a finite number"),
                                       ("7.5", "line 2: success_rate='7.5' is above 1"),
                                       ("n", "line 2: n='-5' is below 1"),
                                       ("outside", "line 2: success_rate=0.01 is outside its interval")])
def test_a_corrupt_summary_is_one_line_for_report_html_and_plot(tmp_path, reference, kind, text):
    d = tmp_path / kind
    shutil.copytree(reference, d)
    _edit_csv(d / "summary.csv", _summary_edit(kind))
    commands = [["report"]] + ([["report", "--html"], ["plot", "--no-animation"]] if HAVE_PLOTS else [])
    for cmd in commands:
        assert text in _one_line_error(ikbench(*cmd, d)), cmd
    assert not [p for p in d.iterdir() if p.suffix in (".png", ".html")]


def test_a_row_with_a_cell_too_many_is_counted_right(tmp_path, reference):
    """A trials.csv row of one cell more than the header: the message counts the cells there are."""
    d = tmp_path / "extra"
    shutil.copytree(reference, d)
    _edit_csv(d / "trials.csv", lambda h, rows: rows[1].append("x"))
    from robots.errors import RunError

    with pytest.raises(RunError, match=f"line 2: {len(rundir.TRIAL_COLUMNS) + 1} cells where {len(rundir.TRIAL_COLUMNS)} "
                             f"are expected"):
        rundir.RunDir.open(d).trial_times()


@pytest.mark.skipif(not HAVE_PLOTS, reason="the plots extra is not installed (pip install '.[plots]')")
@pytest.mark.slow
def test_plot_and_html_of_a_run_without_a_timed_solve(tmp_path, reference):
    """Every trial an error without a time (what a Dask run whose every trial killed its worker leaves): the
    figures that can be drawn are, the speed figure is skipped with the reason, no traceback."""
    d = tmp_path / "untimed"
    shutil.copytree(reference, d)

    def blank(columns):
        def edit(h, rows):
            for r in rows[1:]:
                for c in columns:
                    if c in h:
                        r[h.index(c)] = ""
        return edit

    _edit_csv(d / "trials.csv", blank(rundir.TIME_COLUMNS))
    _edit_csv(d / "summary.csv", blank(rundir.SUMMARY_TIME_COLUMNS))
    r = ikbench("plot", d, "--no-animation")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "skipped speed_success.png: no group has a timed solve" in r.stdout, r.stdout
    assert (d / "convergence.png").stat().st_size > 0
    r = ikbench("report", d, "--html")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert (d / "report.html").stat().st_size > 0


class _Tmpfs:
    """A small tmpfs at ``path`` (root only), unmounted by :meth:`close`."""

    def __init__(self, path: Path, size: str):
        path.mkdir(parents=True, exist_ok=True)
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
        if r.returncode:
            pytest.skip(f"cannot mount a tmpfs: {r.stderr.decode().strip()}")
        self.path = path

    def fill(self) -> None:
        try:
            with open(self.path / "filler", "wb", buffering=0) as f:
                while True:
                    f.write(b"x" * 4096)
        except OSError:
            pass

    def read_only(self) -> None:
        subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True)

    def close(self) -> None:
        subprocess.run(["umount", "-l", str(self.path)], check=False)


@pytest.fixture
def tmpfs(tmp_path):
    made = []

    def make(size="2m"):
        made.append(_Tmpfs(tmp_path / f"mnt{len(made)}", size))
        return made[-1]
    yield make
    for m in made:
        m.close()


@pytest.mark.parametrize("how", ["full", "read-only"])
@pytest.mark.skipif(not HAVE_PLOTS, reason="the plots extra is not installed (pip install '.[plots]')")
@pytest.mark.slow
def test_plot_and_html_on_a_full_or_read_only_disk(tmpfs, reference, how):
    """One line, exit 2, and no 0-byte or temporary PNG or HTML file left."""
    fs = tmpfs("2m")
    d = fs.path / "run"
    shutil.copytree(reference, d)
    fs.fill() if how == "full" else fs.read_only()
    for cmd in (["plot", "--no-animation"], ["report", "--html"]):
        line = _one_line_error(ikbench(*cmd, d))
        assert "cannot write" in line and str(d) in line, line
    assert not [p.name for p in d.iterdir() if p.suffix in (".png", ".html", ".tmp")]


@pytest.mark.slow
def test_standard_output_full_or_closed_is_exit_2(reference):
    """Never exit 1 (a regression to compare and gate users), never 0 for help that was not written, and no
    traceback."""
    with open("/dev/full", "w") as full:
        for cmd in (["list"], ["compare", reference, reference, "--confirm", "0"], ["report", reference], ["--help"],
                    ["run", "--help"]):
            r = subprocess.run([sys.executable, "-m", "harness.cli", *map(str, cmd)], stdout=full,
                               stderr=subprocess.PIPE, text=True, env=_env(), timeout=PROCESS_TIMEOUT)
            assert _one_line_error(r) == "ikbench: error: cannot write standard output: No space left on device"
    r = subprocess.run([sys.executable, "-m", "harness.cli", "report", str(reference)], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True, env=_env(), timeout=PROCESS_TIMEOUT,
                       preexec_fn=lambda: os.close(1))
    assert "standard output is closed" in _one_line_error(r)
    r = subprocess.run([sys.executable, "-m", "harness.cli", "--help"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True, env=_env(), timeout=PROCESS_TIMEOUT, preexec_fn=lambda: os.close(1))
    assert "standard output is closed" in _one_line_error(r)


# --- the lock, signals during the final write, a full disk --------------------------------------

SLOW = ["run", "--robots", ROBOT, "--solvers", "fault-slow", "--suites", "reachable", "--seed", "3", "--workers", "1",
        "--no-progress"]


def _popen(*args, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *map(str, args)], env=env or _env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(cond, p, timeout=240.0):
    t0 = time.monotonic()
    while not cond():
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < timeout, "timed out"
        time.sleep(0.05)


def _journal_lines(out: Path) -> int:
    d = out / journal.JOURNAL
    return sum(q.read_text().count("\n") for q in d.glob("*.trials.csv")) if d.is_dir() else 0


@pytest.mark.slow
def test_a_second_run_into_a_directory_in_use_is_refused_and_a_stale_lock_taken_over(tmp_path):
    """A run and a resume into a directory another run holds are refused at once: while that run is still going
    (it has a minute of trials left), whatever the machine's load; its lock, left by SIGKILL, is taken over."""
    out = tmp_path / "run"
    p = _popen(*SLOW, "--n", "3000", "--out", out)  # a minute of 20 ms solves
    try:
        _wait_for(lambda: _journal_lines(out) >= 2, p)
        for args in (["run", *SLOW[1:], "--n", "200", "--out", out], ["run", "--resume", out]):
            line = _one_line_error(ikbench(*args))
            assert f"{out}: in use by another ikbench run (pid {p.pid})" in line, line
            assert p.poll() is None  # refused, not waited for: the first run is still going
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=PROCESS_TIMEOUT)
    assert (out / ".lock").exists()  # a SIGKILL leaves it: stale
    r = ikbench("run", "--resume", out, "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    assert not (out / ".lock").exists()


def test_a_run_started_while_another_connects_into_the_same_directory_is_refused(tmp_path, monkeypatch, capsys):
    """A second run into the same --out, started and finished while the first is still connecting its executor
    (a Dask run connects for seconds): the first holds the directory's lock from before it checks that the
    directory is empty, so the second is refused in one line, and what is left is the first run's alone."""
    from harness import cli
    from harness.run import executors

    out = tmp_path / "run"
    other = {}
    real = executors.make

    def make(cfg):
        other["run"] = ikbench(*SLOW[:-1], "--n", "2", "--out", out)  # a whole run, in a process of its own
        return real(cfg)

    monkeypatch.setattr(executors, "make", make)
    assert cli.main([*RUN, "--seed", "7", "--out", str(out)]) == 0, capsys.readouterr().err
    line = _one_line_error(other["run"])
    assert line == (f"ikbench: error: --out {out}: in use by another ikbench run (pid {os.getpid()}); wait for it "
                    f"to end or stop it (a lock whose process is gone is taken over)")
    meta = json.loads((out / "run.json").read_text())
    assert meta["args"]["seed"] == 7 and len(meta["sessions"]) == 1 and meta["status"] == "complete"
    assert {r["solver"] for r in csv.DictReader(open(out / "trials.csv"))} == {"dls"}
    assert not (out / ".lock").exists()


def test_a_lock_is_taken_before_resume_reads_run_json(tmp_path, monkeypatch):
    """--resume reads run.json only once the directory's lock is held."""
    from harness.cli import run as cli_run
    from harness.rundir import lock

    out = tmp_path / "r"
    out.mkdir()
    (out / "run.json").write_text("{}")
    held = []
    real = cli_run.RunMeta.read

    def read(path):
        held.append(lock.holder(out))
        return real(path)

    monkeypatch.setattr(cli_run.RunMeta, "read", staticmethod(read))
    from harness import cli

    assert cli.main(["run", "--resume", str(out)]) == 2
    assert held and held[0] == f"pid {os.getpid()}"
    assert sorted(p.name for p in out.iterdir()) == ["run.json"]


def test_sigterm_during_the_final_write_is_an_interruption_and_tmp_files_are_cleaned(tmp_path):
    """SIGTERM while trials.csv is being written: exit 130 with the resume command, run.json "interrupted",
    no temporary file; temporary files a SIGKILL left are removed by the next resume."""
    (tmp_path / "term_in_finalize.py").write_text(
        "import os, signal, time\n"
        "from harness.run import loop\n"
        "def finalize(out, *a, **k):\n"
        "    with loop.AtomicWriter(out / 'trials.csv') as f:\n"
        "        f.write('robot,solver')\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "        time.sleep(30)\n"
        "loop.finalize = finalize\n")
    env = _env(IKBENCH_PLUGINS="faulty_solvers,term_in_finalize")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    out = tmp_path / "run"
    p = _popen(*RUN, "--out", out, env=env)
    _, err = p.communicate(timeout=PROCESS_TIMEOUT)
    assert p.returncode == 130, err
    assert err.strip() == f"ikbench: interrupted; continue with: ikbench run --resume {out}"
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    assert not [q for q in out.rglob("*.tmp")]
    (out / ".trials.csv.killed.tmp").write_text("half")
    (out / journal.JOURNAL / ".c00000.trials.csv.killed.tmp").write_text("half")
    r = ikbench("run", "--resume", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    assert not [q for q in out.rglob("*.tmp")]
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


# Python's own start-up (site and the .pth files of installed packages, before any ikbench code runs) ends
# with this fatal error when Ctrl-C lands in it: the interpreter's, which no program can handle.
INTERPRETER_STARTUP = "Fatal Python error: init_import_site"
# The line of harness/__init__.py that gives Ctrl-C to ikbench; before it (runpy finding the package, the first
# lines of the module), a Ctrl-C is a KeyboardInterrupt of Python's own machinery, as in any Python program.
_HANDLER_LINE = next(i for i, line in enumerate((TESTS.parent / "harness" / "__init__.py").read_text().splitlines(), 1)
                     if "_signal.signal(_signal.SIGINT, _interrupted_at_start)" in line)


def _before_ikbench_code(p: subprocess.Popen, err: str) -> bool:
    """Did the Ctrl-C land before ikbench's first handler: killed by it before Python installed its own, inside
    the interpreter's start-up, or in a traceback of runpy and harness/__init__.py above its handler's line?"""
    if p.returncode == -signal.SIGINT or err.startswith(INTERPRETER_STARTUP):
        return True
    if "Traceback" not in err or not err.rstrip().endswith("KeyboardInterrupt"):
        return False
    ours = [(f, int(n)) for f, n in re.findall(r'File "([^"]+)", line (\d+)', err) if str(TESTS.parent) in f]
    init = str(TESTS.parent / "harness" / "__init__.py")
    return all(f == init and n <= _HANDLER_LINE for f, n in ours)


@pytest.mark.parametrize("delay", [0.05, 0.2, 0.5, 1.0, 2.0])
def test_ctrl_c_in_the_first_seconds_is_one_line_and_130(tmp_path, delay):
    """Ctrl-C (to the process group, as a terminal sends it) while ikbench imports, starts its workers or runs:
    one line, exit 130, no traceback from ikbench or its worker processes. On a loaded machine the earliest
    delay can land before ikbench's first line (the interpreter's start-up, runpy's import of the package);
    that attempt is made again a little later (at most 10 times, 0.1 s apart), since it tests Python rather
    than ikbench."""
    for attempt in range(10):
        out = tmp_path / f"run{attempt}"
        p = _popen(*SLOW, "--n", "200", "--out", out)
        time.sleep(delay + 0.1 * attempt)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=PROCESS_TIMEOUT)
        if not _before_ikbench_code(p, err):
            break
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("ikbench: interrupted"), err


def test_a_full_disk_mid_run_marks_run_json_failed_with_the_reason(tmpfs):
    fs = tmpfs("200k")
    out = fs.path / "run"
    r = ikbench(*RUN[:-3], "--n", "3000", "--workers", "1", "--no-progress", "--out", out, timeout=300)
    line = _one_line_error(r)
    assert "No space left on device" in line and f"continue with ikbench run --resume {out}" in line
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and "No space left on device" in meta["reason"], meta.get("reason")
    assert meta["reason"].count("OSError") <= 1, meta["reason"]  # the type once, not "OSError: OSError: ..."
    assert not (out / ".lock").exists()


def test_a_disk_full_before_run_json_advises_no_resume(tmpfs):
    fs = tmpfs("200k")
    fs.fill()
    out = fs.path / "run"
    line = _one_line_error(ikbench(*RUN, "--out", out))
    assert "No space left on device" in line and "--resume" not in line, line
    assert not (out / "run.json").exists() and not (out / ".lock").exists()


# --- the warm-up is not timed ---------------------------------------------------------------------

@pytest.mark.parametrize("timeout", ["0.2", "0.05"])
def test_a_sub_second_timeout_does_not_count_the_warm_up(tmp_path, timeout):
    """lm-fast's first solve in a fresh worker loads its compiled kernels (~0.3 s): the watchdog does not
    count it, so no trial is a "worker killed" timeout; a warm-up longer than --timeout is noted."""
    out = tmp_path / "run"
    r = ikbench("run", "--robots", "panda", "--solvers", "lm-fast", "--suites", "reachable", "--n", "4",
                "--workers", "1", "--timeout", timeout, "--no-progress", "--out", out, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert not [x for x in rows if "worker killed" in x["error"]], [x["error"] for x in rows]
    assert sum(x["success"] == "1" for x in rows) >= 3
    warm = [x for x in r.stderr.splitlines() if x.startswith("note: the warm-up solve of lm-fast on panda")]
    assert len(warm) <= 1 and "Traceback" not in r.stderr


# --- Dask addresses where no scheduler answers --------------------------------------------------

class _Listener:
    """A TCP server on 127.0.0.1 that accepts and never answers, or answers like an HTTP server."""

    def __init__(self, http: bool):
        import socket
        import threading

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.conns = []
        self.http = http
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.http:
                try:
                    c.recv(65536)
                    c.sendall(b"HTTP/1.0 200 OK\r\nContent-Type: text/html\r\n\r\n<html>" + b"x" * 4096)
                except OSError:
                    pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


def _closed_port_seconds(tmp_path) -> float:
    """[s] of the same command against a port where nothing listens (refused at once): the interpreter's start and
    the imports on this machine now, against which the commands below are timed."""
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    t0 = time.monotonic()
    _one_line_error(ikbench(*RUN, "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}", "--out",
                            tmp_path / "closed"))
    return time.monotonic() - t0


@pytest.mark.parametrize("http", [False, True])
@pytest.mark.slow
def test_a_scheduler_address_where_something_else_listens_fails_within_seconds(tmp_path, http):
    """A listener that never answers, or an HTTP server: one line within the 3 s connect timeout, timed against
    the same command refused at once (a loaded machine starts the interpreter slowly, both alike)."""
    pytest.importorskip("distributed")
    from harness.run.executors.dask import CONNECT_TIMEOUT

    srv = _Listener(http)
    try:
        t0 = time.monotonic()
        r = ikbench(*RUN, "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{srv.port}", "--out",
                    tmp_path / "x")
        took = time.monotonic() - t0
    finally:
        srv.close()
    line = _one_line_error(r)
    assert f"127.0.0.1:{srv.port}" in line and "within 3 s" in line, line
    assert "MemoryError" not in line and "allocate" not in line, line  # an HTTP reply read as a frame length
    base = _closed_port_seconds(tmp_path)
    assert took < 2 * base + CONNECT_TIMEOUT + 5, (took, base)
    assert not (tmp_path / "x").exists()


def test_a_ucx_address_is_one_line(tmp_path):
    """ucx:// (a protocol distributed has removed, which raises its FutureWarning): one line, no traceback."""
    pytest.importorskip("distributed")
    r = ikbench(*RUN, "--executor", "dask", "--scheduler", "ucx://127.0.0.1:8786", "--out", tmp_path / "x")
    line = _one_line_error(r)
    assert "bad Dask scheduler address 'ucx://127.0.0.1:8786' (from --scheduler): its protocol ucx:// cannot be " \
           "used here" in line, line
    assert not (tmp_path / "x").exists()


def test_a_tls_address_without_tls_settings_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    line = _one_line_error(ikbench(*RUN, "--executor", "dask", "--scheduler", "tls://127.0.0.1:1", "--out",
                                   tmp_path / "x"))
    assert "tls:// needs the TLS settings of dask's config" in line


def test_ctrl_c_during_a_hung_connect_advises_no_resume(tmp_path):
    pytest.importorskip("distributed")
    srv = _Listener(False)
    try:
        p = _popen(*RUN, "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{srv.port}", "--out", tmp_path / "x")
        _wait_for(lambda: srv.conns, p)
        os.kill(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=PROCESS_TIMEOUT)
    finally:
        srv.close()
    assert p.returncode in (2, 130), err
    assert "--resume" not in err and "Traceback" not in err, err


def _worker_children(pid: int) -> list[int]:
    """The processes of the tree under ``pid`` that multiprocessing spawned (Dask's worker processes)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = [int(x) for t in os.listdir(f"/proc/{p}/task")
                    for x in open(f"/proc/{p}/task/{t}/children").read().split()]
        except OSError:
            continue
        for k in kids:
            try:
                if b"multiprocessing" in open(f"/proc/{k}/cmdline", "rb").read():
                    out.append(k)
            except OSError:
                pass
        todo += kids
    return out


@pytest.mark.parametrize("offset", [0.0, 0.3, 1.0])
@pytest.mark.slow
def test_ctrl_c_while_the_own_local_cluster_starts_is_one_line_and_130(tmp_path, offset):
    """Ctrl-C to the process group while ikbench's own LocalCluster is starting its worker processes (they are
    importing): one line, exit 130, no traceback from ikbench, distributed or a worker. A signal that lands
    inside a worker interpreter's own start-up (before any code of ikbench or distributed) is Python's, as in
    the test above: that attempt is made again 50 ms later."""
    pytest.importorskip("distributed")
    for attempt in range(5):
        out = tmp_path / f"run{attempt}"
        p = _popen(*SLOW[:-3], "--workers", "2", "--executor", "dask", "--no-progress", "--n", "2000", "--out", out)
        try:
            _wait_for(lambda: _worker_children(p.pid), p)
            time.sleep(offset + 0.05 * attempt)
            os.killpg(p.pid, signal.SIGINT)
            _, err = p.communicate(timeout=PROCESS_TIMEOUT)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        if INTERPRETER_STARTUP not in err:
            break
    assert p.returncode == 130, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("ikbench: interrupted"), err


def test_ctrl_c_of_a_run_on_the_own_local_cluster_prints_no_worker_traceback(tmp_path):
    """The terminal's SIGINT reaches the Dask worker processes too: they leave it to ikbench, which says how to
    continue in one line."""
    pytest.importorskip("distributed")
    out = tmp_path / "run"
    p = _popen(*SLOW[:-3], "--workers", "2", "--executor", "dask", "--no-progress", "--n", "2000", "--out", out)
    try:
        _wait_for(lambda: _journal_lines(out) >= 2, p)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=PROCESS_TIMEOUT)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert lines == [f"ikbench: interrupted; continue with: ikbench run --resume {out}"], err


# --- a solver's own output --------------------------------------------------------------------

CHATTY = '''import sys
from solvers.base import REGISTRY
from solvers.jacobian import DLS


class Chatty(DLS):
    name = "chatty"
    description = "test: damped least squares that prints on every solve"
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver

    def solve(self, *args, **kwargs):
        print("CHATTY-OUT")
        print("CHATTY-ERR", file=sys.stderr)
        return super().solve(*args, **kwargs)


REGISTRY.setdefault("chatty", Chatty)
'''


@pytest.mark.parametrize("executor", ["local", "dask"])
@pytest.mark.parametrize("closed_pipe", [False, True])
def test_a_solvers_prints_go_to_a_log_in_the_run_directory(tmp_path, closed_pipe, executor):
    """Not to ikbench's standard output or error, on either executor; a closed stdout costs no trial."""
    if executor == "dask":
        pytest.importorskip("distributed")
    (tmp_path / "chatty_plugin.py").write_text(CHATTY)
    env = _env(IKBENCH_PLUGINS="chatty_plugin")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    out = tmp_path / "run"
    args = [sys.executable, "-m", "harness.cli", "run", "--robots", ROBOT, "--solvers", "chatty", "--suites",
            "reachable", "--n", "3", "--workers", "1", "--no-progress", "--out", str(out), "--executor", executor]
    if closed_pipe:
        rfd, wfd = os.pipe()
        os.close(rfd)
        p = subprocess.run(args, stdout=wfd, stderr=subprocess.PIPE, text=True, env=env, timeout=PROCESS_TIMEOUT)
        os.close(wfd)
        stdout = ""
    else:
        p = subprocess.run(args, capture_output=True, text=True, env=env, timeout=PROCESS_TIMEOUT)
        stdout = p.stdout
    assert p.returncode == 0, p.stderr
    assert "CHATTY" not in stdout and "CHATTY" not in p.stderr
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert [x["success"] for x in rows] == ["1"] * 3, [x["error"] for x in rows]
    log = (out / "solver-output.log").read_text()
    assert "CHATTY-OUT" in log and "CHATTY-ERR" in log


EXITS = '''import os
import signal

from solvers.base import REGISTRY
from solvers.jacobian import DLS


class ExitsSolver(DLS):
    name = "exits"
    description = "test: os._exit(1) on seeds 0 mod 8, a segfault on seeds 1 mod 8"
    family = "numerical"
    test_fault = True  # a stand-in for a broken solver, left out of the sweeps over every solver

    def solve(self, kin, target, q0, *args, seed=None, **kwargs):
        if seed is not None and seed % 8 == 0:
            os._exit(1)
        if seed is not None and seed % 8 == 1:
            os.kill(os.getpid(), signal.SIGSEGV)
        return super().solve(kin, target, q0, *args, seed=seed, **kwargs)


REGISTRY.setdefault("exits", ExitsSolver)
'''


RAISES = '''import sys

from solvers.base import REGISTRY
from solvers.jacobian import DLS


class InterruptsSolver(DLS):
    name = "interrupts"
    description = "test: raises KeyboardInterrupt on seeds 0 mod 4, calls sys.exit(3) on seeds 1 mod 4"
    family = "test-fault"

    def solve(self, kin, target, q0, *args, seed=None, **kwargs):
        if seed is not None and seed % 4 == 0:
            raise KeyboardInterrupt
        if seed is not None and seed % 4 == 1:
            sys.exit(3)
        return super().solve(kin, target, q0, *args, seed=seed, **kwargs)


REGISTRY.setdefault("interrupts", InterruptsSolver)
'''


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_a_solver_that_raises_keyboard_interrupt_or_calls_sys_exit_costs_only_its_trials(tmp_path, executor):
    """KeyboardInterrupt or SystemExit raised inside a solve (never Ctrl-C: workers leave that to ikbench) is
    that trial's error row on either executor; the run and its good trials go on."""
    if executor == "dask":
        pytest.importorskip("distributed")
    (tmp_path / "interrupts_plugin.py").write_text(RAISES)
    env = _env(IKBENCH_PLUGINS="interrupts_plugin")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--executor", executor, "--workers", "1",
                        "--robots", ROBOT, "--solvers", "interrupts,dls", "--suites", "reachable", "--n", "8", "--seed", "1",
                        "--protocol", "single", "--out", str(out), "--no-progress"], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert len(rows) == 16
    for x in rows:
        k = int(x["seed"]) % 4 if x["solver"] == "interrupts" else None
        if k == 0:
            assert (x["status"], x["error"]) == ("error", "solver raised KeyboardInterrupt"), x
        elif k == 1:
            assert (x["status"], x["error"]) == ("error", "solver raised SystemExit(3) (it called sys.exit)"), x
        else:
            assert x["status"] != "error", x
    assert {int(x["seed"]) % 4 for x in rows if x["solver"] == "interrupts"} >= {0, 1}


@pytest.mark.slow
def test_a_solver_that_kills_its_worker_on_the_own_local_cluster_does_not_stall(tmp_path):
    """os._exit and a segfault in solves on ikbench's own LocalCluster (two worker processes, 24 trials of two
    robots x two solvers): the run finishes, the hit trials are error rows, every other trial ran."""
    pytest.importorskip("distributed")
    (tmp_path / "exits_plugin.py").write_text(EXITS)
    env = _env(IKBENCH_PLUGINS="exits_plugin")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    out = tmp_path / "run"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--executor", "dask", "--workers", "2", "--robots",
                        "planar2,planar3", "--solvers", "exits,dls", "--suites", "reachable", "--n", "6", "--seed", "2",
                        "--protocol", "single", "--out", str(out), "--no-progress"], capture_output=True, text=True,
                       env=env, timeout=600)
    took = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert len(rows) == 24
    exits = [x for x in rows if x["solver"] == "exits"]
    hit = [x for x in exits if int(x["seed"]) % 8 in (0, 1)]
    assert len(hit) >= 2, [x["seed"] for x in exits]
    for x in rows:
        if x in hit:
            assert x["status"] == "error" and "worker process died" in x["error"], x
            assert float(x["time_s"]) > 0, x  # the wall time of its last attempt, not an empty cell
        else:
            assert x["status"] != "error", x
    # Not a stall: each hit trial costs a few worker restarts (a restart is seconds of imports, many more on a
    # loaded machine), never a wait for ever.
    assert took < 60 + 30 * len(hit), took


def test_a_local_cluster_without_workers_stops_the_run_with_the_resume_command(tmp_path, monkeypatch):
    """Should our LocalCluster lose every worker for good, the run stops with one line, not a wait for ever."""
    import threading
    from types import SimpleNamespace

    from harness.run.executors import dask as dask_exec
    from robots.errors import RunError

    monkeypatch.setattr(dask_exec, "WORKERLESS_LIMIT", 0.3)
    ex = dask_exec.DaskExecutor.__new__(dask_exec.DaskExecutor)
    ex.cluster = SimpleNamespace(scheduler_info={"workers": {}})
    waiting = SimpleNamespace(is_empty=lambda: False, has_ready=lambda: False, thread_condition=threading.Condition())
    session = SimpleNamespace(meta_path=tmp_path / "run" / "run.json")
    t0 = time.monotonic()
    resume = f"continue with: ikbench run --resume {tmp_path / 'run'}$"
    with pytest.raises(RunError, match=f"no worker for 0.3 s .*{resume}"):
        next(ex._completed(waiting, session))
    assert time.monotonic() - t0 < 30  # 0.3 s of waits of 0.5 s: seconds at most, even on a loaded machine


@pytest.mark.slow
def test_a_scheduler_without_workers_is_one_line_within_seconds(tmp_path):
    """A live Dask scheduler that no worker has joined: one line and exit 2 within seconds (its tasks would
    wait for ever without a word), nothing written."""
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                              str(port), "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    try:
        t0 = time.monotonic()
        while True:  # until the scheduler listens
            with socket.socket() as c:
                if c.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert sched.poll() is None and time.monotonic() - t0 < PROCESS_TIMEOUT, "the scheduler did not start"
            time.sleep(0.2)
        t0 = time.monotonic()
        r = ikbench(*RUN, "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}", "--out", tmp_path / "x")
        took = time.monotonic() - t0
    finally:
        os.killpg(sched.pid, signal.SIGKILL)
        sched.wait(timeout=PROCESS_TIMEOUT)
    line = _one_line_error(r)
    assert line == (f"ikbench: error: the Dask scheduler at tcp://127.0.0.1:{port} (from --scheduler) has no workers "
                    f"(none joined within 10 s); start some with: dask worker tcp://127.0.0.1:{port}")
    from harness.run.executors.dask import WORKER_WAIT

    base = _closed_port_seconds(tmp_path)
    assert took < 2 * base + WORKER_WAIT + 10, (took, base)  # the wait, not a wait for ever
    assert not (tmp_path / "x").exists()


def test_a_scheduler_that_loses_every_worker_mid_run_stops_with_a_note_and_the_resume_command(tmp_path,
                                                                                               monkeypatch):
    """A scheduler given by address whose workers are all gone while trials wait: a note at once, then one line
    with the resume command, not a wait for ever."""
    import threading
    from types import SimpleNamespace

    from harness.run.executors import dask as dask_exec
    from robots.errors import RunError

    monkeypatch.setattr(dask_exec, "EXTERNAL_WORKERLESS_LIMIT", 0.3)
    ex = dask_exec.DaskExecutor.__new__(dask_exec.DaskExecutor)
    ex.cluster, ex.address = None, "tcp://10.0.0.1:8786"
    ex.client = SimpleNamespace(nthreads=lambda: {})
    waiting = SimpleNamespace(is_empty=lambda: False, has_ready=lambda: False, thread_condition=threading.Condition())
    notes = []
    session = SimpleNamespace(meta_path=tmp_path / "run" / "run.json", note=lambda key, text: notes.append(text))
    with pytest.raises(RunError, match=f"^the Dask scheduler at tcp://10.0.0.1:8786 has had no worker for 0.3 s; "
                                       f"continue with: ikbench run --resume {tmp_path / 'run'}$"):
        next(ex._completed(waiting, session))
    assert notes == ["note: the Dask scheduler at tcp://10.0.0.1:8786 has no workers; the run waits up to 0.3 s "
                     "for one (dask worker tcp://10.0.0.1:8786)"]
