"""The command line: list, run, report; exit codes and one-line errors that write nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import faulty_solvers  # the test solvers: registered by the fixture below; subprocesses get IKBENCH_PLUGINS
from harness import cli
from harness.run import config

TESTS = Path(__file__).resolve().parent
IKBENCH = [sys.executable, "-m", "harness.cli"]


@pytest.fixture(scope="module", autouse=True)
def fault_solvers():
    """The test fault solvers, registered in this process for this module only."""
    faulty_solvers.install()
    yield
    faulty_solvers.uninstall()


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["IKBENCH_PLUGINS"] = "faulty_solvers"
    env.update(extra)
    return env


def _run_cli(argv, capsys):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """`ikbench run --quick` in a subprocess (two robots, dls and two test solvers, to keep CI fast)."""
    out = tmp_path_factory.mktemp("cli") / "quick"
    p = subprocess.run(IKBENCH + ["run", "--quick", "--robots", "planar2,panda", "--solvers",
                                  "dls,test-planar-only,test-unavailable", "--out", str(out), "--workers", "2"],
                       capture_output=True, text=True, env=_env(), timeout=300)
    return out, p


def test_run_quick_in_a_subprocess_exits_0_and_writes_the_three_files(quick_run):
    """ikbench run --quick: exit 0, trials.csv, summary.csv and run.json (n=10), the summary table on stdout."""
    out, p = quick_run
    assert p.returncode == 0, p.stderr
    for name in ("trials.csv", "summary.csv", "run.json"):
        assert (out / name).is_file()
    meta = json.loads((out / "run.json").read_text())
    assert meta["args"]["n"] == config.QUICK_N == 10 and meta["status"] == "complete"
    assert "robot" in p.stdout.splitlines()[1] and "success %" in p.stdout
    assert "Traceback" not in p.stderr


def test_skipped_combinations_get_a_note_on_stderr(quick_run):
    """An unsupported and an unavailable solver are skipped with the reason, never a crash."""
    out, p = quick_run
    assert "note: skipped test-planar-only on panda: supports at most 3 joints, panda has 7" in p.stderr
    assert "note: skipped test-unavailable on planar2: unavailable: pip install ikbench-test-nothing" in p.stderr


def test_report_prints_the_table_sorted_by_robot_then_success_rate(quick_run, capsys):
    """ikbench report DIR: one row per robot x solver x suite, robots in order, success rates falling within a robot."""
    out, _ = quick_run
    rc, text, err = _run_cli(["report", str(out)], capsys)
    assert rc == 0 and err == ""
    lines = text.splitlines()
    assert lines[0].startswith(f"run {out}: seed 0, n 10")
    header = lines[1].split()
    assert header[:6] == ["robot", "solver", "family", "suite", "n", "success"]
    rows = [line.split() for line in lines[3:] if line and not line.startswith("skipped")]
    assert len(rows) == 9  # panda: dls x 3 suites; planar2: dls, test-planar-only x 3
    assert {r[2] for r in rows if r[1] == "dls"} == {"differential"}
    keys = [(r[0], -float(r[5])) for r in rows]
    assert keys == sorted(keys)
    assert "skipped test-planar-only on panda: supports at most 3 joints, panda has 7" in text


def test_list_shows_robots_with_dof_solvers_with_availability_and_suites(capsys):
    """ikbench list: every robot with its dof, every solver with its description and availability, the suites."""
    rc, text, _ = _run_cli(["list"], capsys)
    assert rc == 0
    assert "  panda      7 dof" in text and "  planar2    2 dof" in text
    assert "dls" in text and "damped least squares" in text
    assert "test-unavailable" in text and "[unavailable: pip install ikbench-test-nothing]" in text
    assert "suites:" in text and "  trajectory  (not in the default run)" in text


BAD = [
    (["run", "--robots", "pandda"],
     "unknown robot 'pandda'; known: gen3, iiwa14, iiwa7, panda, planar2, planar3, scara, ur5e, ur5e-rail; "
     "did you mean 'panda'?"),
    (["run", "--suites", "reach"],
     "unknown suite 'reach'; known: near-singular, reachable, scene-shelf, scene-table, sim-path, sim-reach, sim-servo, sim-singular, trajectory, "
     "unreachable; did you mean 'sim-reach'?"),
    (["run", "--n", "0"], "argument --n: must be a positive integer, got '0'"),
    (["run", "--n", "-5"], "argument --n: must be a positive integer, got '-5'"),
    (["run", "--n", "ten"], "argument --n: must be a positive integer, got 'ten'"),
    (["run", "--tol-pos", "nan"], "argument --tol-pos: must be a positive finite number, got 'nan'"),
    (["run", "--tol-pos", "inf"], "argument --tol-pos: must be a positive finite number, got 'inf'"),
    (["run", "--tol-rot", "0"], "argument --tol-rot: must be a positive finite number, got '0'"),
    (["run", "--timeout", "-1"], "argument --timeout: must be a positive finite number, got '-1'"),
    (["run", "--workers", "0"], "argument --workers: must be a positive integer, got '0'"),
    (["run", "--seed", "-1"], "argument --seed: must be a non-negative integer, got '-1'"),
    (["run", "--strict", "--tol-pos", "1e-3"],
     "--strict sets the tolerances (1e-5 m, 1e-4 rad); do not combine it with --tol-pos/--tol-rot"),
    (["run", "--quick", "--n", "5"], "--quick sets n=10; do not combine it with --n"),
    (["run", "--scheduler", "tcp://localhost:8786"], "--scheduler needs --executor dask"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[" ".join(a[1:]) for a, _ in BAD])
def test_bad_run_input_exits_2_with_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    """Bad input: exit 2, exactly one line "ikbench: error: ..." on stderr, and no output directory."""
    out = tmp_path / "out"
    with pytest.raises(SystemExit) if "argument" in message else _nothing():
        rc, _, err = _run_cli(argv + ["--out", str(out)], capsys)
        assert rc == 2
        assert err == f"ikbench: error: {message}\n"
    if "argument" in message:
        err = capsys.readouterr().err
        assert err == f"ikbench: error: {message}\n"
    assert not out.exists()


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_unknown_solver_lists_the_valid_names_and_the_closest(tmp_path, capsys):
    """--solvers dsl: exit 2, the known solvers and groups, and 'did you mean dls'."""
    rc, _, err = _run_cli(["run", "--solvers", "dsl", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2
    assert err.startswith("ikbench: error: unknown solver 'dsl'; known: ") and err.endswith("did you mean 'dls'?\n")
    assert "known: all, " in err and ", peers, " in err and err.count("\n") == 1


@pytest.mark.parametrize("case", ["under-a-file", "read-only-fs", "existing-run", "not-empty", "a-file"])
def test_unusable_out_exits_2_and_writes_nothing(case, tmp_path, capsys):
    """--out that cannot become a run directory: exit 2 with why, nothing written."""
    f = tmp_path / "file.txt"
    f.write_text("x")
    if case == "under-a-file":
        out, msg = f / "run", f"--out {f / 'run'}: not writable ({f} is not a directory)"
    elif case == "read-only-fs":
        out, msg = Path("/proc/ikbench-test-run"), "--out /proc/ikbench-test-run: not writable (/proc: No such file or directory)"
    elif case == "existing-run":
        out = tmp_path / "run"
        out.mkdir()
        (out / "run.json").write_text("{}")
        msg = f"--out {out}: already holds a run; continue it with --resume {out} or choose another --out"
    elif case == "not-empty":
        out = tmp_path / "full"
        out.mkdir()
        (out / "x").write_text("x")
        msg = f"--out {out}: exists and is not empty"
    else:
        out, msg = f, f"--out {f}: exists and is not a directory"
    before = sorted(p.name for p in tmp_path.rglob("*"))
    rc, _, err = _run_cli(["run", "--robots", "planar2", "--solvers", "dls", "--n", "1", "--out", str(out)], capsys)
    assert rc == 2
    assert err == f"ikbench: error: {msg}\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_report_of_a_directory_that_is_not_a_run_exits_2(tmp_path, capsys):
    """report DIR: a missing directory, an empty one, a file, and an unfinished run each get one line."""
    cases = [(tmp_path / "missing", f"not a run directory: {tmp_path / 'missing'} does not exist"),
             (tmp_path, f"not a run directory: {tmp_path} has no run.json, trials.csv, summary.csv")]
    running = tmp_path / "running"
    running.mkdir()
    (running / "run.json").write_text(json.dumps({"status": "interrupted"}))
    cases.append((running, f"run {running} is not finished (interrupted); continue it with "
                           f"ikbench run --resume {running}"))
    for d, msg in cases:
        rc, out, err = _run_cli(["report", str(d)], capsys)
        assert (rc, out, err) == (2, "", f"ikbench: error: {msg}\n")


def test_resume_refuses_other_options_and_non_runs(tmp_path, capsys):
    """--resume takes the run's own arguments (only --workers, --executor, --scheduler besides) and needs a run
    directory."""
    rc, _, err = _run_cli(["run", "--resume", str(tmp_path)], capsys)
    assert (rc, err) == (2, f"ikbench: error: --resume: not a run directory: {tmp_path} has no run.json\n")
    rc, _, err = _run_cli(["run", "--resume", str(tmp_path), "--n", "5"], capsys)
    assert (rc, err) == (2, "ikbench: error: --resume continues a run with its own arguments; only --workers, "
                            "--executor and --scheduler may be given with it (got --n)\n")


def test_a_plugin_that_cannot_be_imported_is_bad_input(tmp_path, capsys, monkeypatch):
    """IKBENCH_PLUGINS naming a missing module: exit 2, one line, nothing written."""
    monkeypatch.setenv("IKBENCH_PLUGINS", "ikbench_no_such_plugin")
    rc, _, err = _run_cli(["run", "--out", str(tmp_path / "o")], capsys)
    assert rc == 2
    assert err == ("ikbench: error: cannot import plugin module 'ikbench_no_such_plugin' (from $IKBENCH_PLUGINS): "
                   "ModuleNotFoundError: No module named 'ikbench_no_such_plugin'\n")
    assert not (tmp_path / "o").exists()


def test_bad_input_in_a_subprocess_prints_no_traceback(tmp_path):
    """The installed entry point: exit 2 and a single stderr line, no traceback."""
    p = subprocess.run(IKBENCH + ["run", "--robots", "pandda", "--out", str(tmp_path / "o")], capture_output=True,
                       text=True, env=_env(), timeout=120)
    assert p.returncode == 2
    assert p.stderr.splitlines() == ["ikbench: error: unknown robot 'pandda'; known: gen3, iiwa14, iiwa7, panda, planar2, "
                                     "planar3, scara, ur5e, ur5e-rail; did you mean 'panda'?"]
    assert not (tmp_path / "o").exists()
