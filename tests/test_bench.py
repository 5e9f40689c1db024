"""``ikbench bench``: its lines (own, kernel, analytic, peer, direct), the columns, the batch figure, the goal
check, the CSV, the direct calls against the adapters, and bad input. Nothing here asserts a speed: the
figures are the benchmark's, on the machine it runs on."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

import robots
import solvers
from harness import cli
from harness.run import bench
from harness.run.direct import DIRECT, direct_for
from harness.rundir.stats import wilson
from harness.task import suites
from harness.task.check import Checker
from robots.errors import InputError

TOL_POS, TOL_ROT = 1e-5, 1e-4


def needs(*peers):
    """Skip unless every named peer's library is installed (the [test]-only venv has none of the extras)."""
    missing = [p for p in peers if not solvers.available(p)[0]]
    return pytest.mark.skipif(bool(missing), reason=f"{', '.join(missing)} not installed")


def rows_of(out: str, robot: str) -> dict[str, list[str]]:
    """The table rows of ``robot``, by line label (the solver column may hold spaces: 'lm-fast kernel'), the
    family column left out (families_of has it)."""
    return {label: cells[1:] for label, cells in _cells(out, robot).items()}


def families_of(out: str, robot: str) -> dict[str, str]:
    """Each line's family, by line label."""
    return {label: cells[0] for label, cells in _cells(out, robot).items()}


def _cells(out: str, robot: str) -> dict[str, list[str]]:
    rows = {}
    for line in out.split("\nend: ")[0].splitlines():
        if not line.startswith(robot + " ") or "batch" in line or "threads" in line:
            continue
        label = line[9:29].strip()
        rows[label] = line[29:].split()
    return rows


def run_bench(robot_names, solver_names, **kw):
    buf = io.StringIO()
    res = bench.run(robot_names, solver_names, out=buf, **kw)
    return res, buf.getvalue()


@pytest.fixture(scope="module")
def ur5e_run():
    """One small bench of the own lines on ur5e (no peers: runs in the [test]-only venv)."""
    return run_bench(["ur5e"], ["lm-fast", "analytic"], n=40, batch_n=30, max_iters=1000)


def test_bench_prints_own_kernel_and_analytic_lines_with_wilson_and_p99(ur5e_run):
    """Each line: n, success with its 95% Wilson interval, median <= p95 <= p99; lm-fast, its kernel, analytic
    (all solutions, success when one passes the re-check) and its kernel on all n targets."""
    res, out = ur5e_run
    header = next(line for line in out.splitlines() if line.startswith("robot "))
    for col in ("95% CI", "median us", "p95 us", "p99 us", "vs rtb-lm direct", "vs pybullet direct"):
        assert col in header
    rows = rows_of(out, "ur5e")
    assert list(rows) == ["lm-fast", "lm-fast kernel", "analytic", "analytic solutions", "analytic kernel"]
    lines = res["robots"]["ur5e"]["lines"]
    for label, row in rows.items():
        line = lines[label]
        assert line.n == 40 and row[0] == "40"
        lo, hi = wilson(line.successes, line.n)
        assert row[1] == f"{100 * line.success:.2f}%"
        assert " ".join(row[2:4]) == f"[{100 * lo:.2f}, {100 * hi:.2f}]"
        assert row[5:8] == [f"{x * 1e6:.1f}" for x in (line.median, line.p95, line.p99)]
        assert line.median <= line.p95 <= line.p99
    assert lines["analytic"].solutions is not None and lines["analytic"].solutions.mean() > 1
    assert np.array_equal(lines["analytic"].ok, lines["analytic kernel"].ok)
    assert np.array_equal(lines["analytic"].solutions, lines["analytic kernel"].solutions)
    assert np.array_equal(lines["analytic"].ok, lines["analytic solutions"].ok)
    assert np.array_equal(lines["analytic"].solutions, lines["analytic solutions"].solutions)
    assert "solutions a target" in " ".join(rows["analytic"])


def test_bench_goal_check_prints_a_verdict_per_goal_and_arm(ur5e_run):
    """The goal check ends the output: lm-fast's success, the median of analytic's all-solutions call (its
    solve's and kernel's beside) and the batch's 2-thread scaling, each met or not met with its figures and
    the n it rests on; the rtb ratio not checked when rtb-lm direct was not measured."""
    res, out = ur5e_run
    tail = out.split("goals (benchmark figures of this run on this machine):\n")[1].splitlines()
    threads = 2 in (res["robots"]["ur5e"].get("batch") or {}).get("threads", {})
    assert len(tail) == 3 + threads and all(t.startswith("ur5e ") for t in tail)
    verdicts = [t[9:21].strip() for t in tail]
    assert verdicts[0] == "not checked" and "rtb-lm direct not measured" in tail[0]
    f = res["robots"]["ur5e"]["lines"]["lm-fast"]
    assert verdicts[1] == ("met" if f.success >= 0.999 else "not met")
    assert f"{100 * f.success:.2f}%" in tail[1] and "(n=40; the goal asks for 10000)" in tail[1]
    lines = res["robots"]["ur5e"]["lines"]
    a = lines["analytic solutions"]
    assert verdicts[2] == ("met" if a.median <= 2e-6 else "not met") and f"{a.median * 1e6:.1f} us (" in tail[2]
    if threads:
        two = res["robots"]["ur5e"]["batch"]["threads"][2]["vs_1"]
        assert verdicts[3] == ("met" if two >= 1.8 else "not met") and f"{two:.2f}x" in tail[3]
    assert f"solve {lines['analytic'].median * 1e6:.1f} us, kernel {lines['analytic kernel'].median * 1e6:.1f} us" in tail[2]


def _line(robot, name, kind, times, ok, family=None):
    family = family or ("peer" if kind in ("peer", "direct") else "analytic" if name.startswith("analytic") else
                        "numerical")
    return bench.Line(robot, name, kind, np.array(times, float), np.array(ok, bool), np.ones(len(times)),
                      family=family)


def test_goals_rules_on_constructed_lines():
    """The goal rules on made-up lines: a 5x ratio is met and 4.9x not; 999 of 1000 met, 998 not; a loose
    tolerance leaves success unchecked; 5 us for analytic's all-solutions call met, 5.1 us not, and no
    such goal on the iiwa7."""
    def results(fast_s, ref_s, ok, an_s, robot="panda"):
        lines = {"lm-fast": _line(robot, "lm-fast", "own", [fast_s] * 1000, ok),
                 "rtb-lm direct": _line(robot, "rtb-lm direct", "direct", [ref_s] * 1000, [True] * 1000),
                 "analytic solutions": _line(robot, "analytic solutions", "own", [an_s] * 1000, [True] * 1000)}
        return {"robots": {robot: {"lines": lines, "batch": None}}}

    strict = dict(tol_pos=1e-5, tol_rot=1e-4)
    good = bench.goals(results(20e-6, 100e-6, [True] * 999 + [False], 5e-6), strict)
    assert [g[2] for g in good] == ["met", "met", "met"]
    bad = bench.goals(results(20e-6, 98e-6, [True] * 998 + [False] * 2, 5.1e-6), strict)
    assert [g[2] for g in bad] == ["not met", "not met", "not met"]
    assert "4.9x on 998 targets (n=1000; the goal asks for 10000)" in bad[0][1]  # the targets both solved
    assert "lm-fast (numerical) median" in bad[0][1] and "rtb-lm direct's (peer, numerical)" in bad[0][1]
    loose = bench.goals(results(20e-6, 100e-6, [True] * 1000, 5e-6), dict(tol_pos=1e-4, tol_rot=1e-3))
    assert loose[1][2] == "not checked" and "looser than the goal's" in loose[1][1]
    assert len(bench.goals(results(20e-6, 100e-6, [True] * 1000, 9e-6, "iiwa7"), strict)) == 2


def test_speedup_is_on_the_targets_both_lines_solved():
    """vs X direct = X's median / the line's median over the trials both ran and both solved; none for peer
    lines."""
    ref = _line("ur5e", "rtb-lm direct", "direct", [1.0, 2.0, 3.0, 100.0, 100.0], [True] * 5)
    own = _line("ur5e", "lm-fast", "own", [0.5, 0.5, 0.5], [True] * 3)
    assert bench.speedup(ref, own) == pytest.approx(2.0 / 0.5)
    failed = _line("ur5e", "lm-fast", "own", [0.5, 9.0, 0.5], [True, False, True])  # trial 1 out: both medians
    assert bench.speedup(ref, failed) == pytest.approx(2.0 / 0.5)
    ref_fails = _line("ur5e", "rtb-lm direct", "direct", [1.0, 2.0, 3.0], [False, True, True])
    assert bench.speedup(ref_fails, own) == pytest.approx(2.5 / 0.5)
    assert math.isnan(bench.speedup(ref, _line("ur5e", "pybullet", "peer", [1.0], [True])))
    assert math.isnan(bench.speedup(None, own))


def test_batch_figure_is_the_median_of_nine_calls_per_thread_count(monkeypatch):
    """time_batch: one warm-up call, then 9 timed solve_batch calls at each thread count 1..cores, the rate the
    median of n / seconds over them, the ratio to 1 thread; every call's q identical; success re-checked."""
    from solvers.fast import FastLM

    calls = []
    real = FastLM.solve_batch

    def counting(self, *a, **k):
        calls.append(1)
        return real(self, *a, **k)

    monkeypatch.setattr(FastLM, "solve_batch", counting)
    robot = robots.load("iiwa7")
    trials = suites.make("reachable", robot, 24, seed=0)
    opts = dict(bench.DEFAULTS, max_iters=1000)
    b = bench.time_batch(solvers.make("lm-fast"), robot.kinematics(), Checker(robot), trials, opts)
    counts = bench.thread_counts()
    assert len(calls) == 1 + 9 * len(counts)
    assert list(b["threads"]) == counts and b["calls"] == 9
    for t, v in b["threads"].items():
        assert len(v["seconds"]) == 9
        assert v["rate"] == pytest.approx(float(np.median(24 / np.array(v["seconds"]))))
        assert v["vs_1"] == pytest.approx(v["rate"] / b["threads"][1]["rate"])
    assert b["n"] == 24 and 0 <= b["successes"] <= 24


def test_bench_prints_a_line_per_thread_count(ur5e_run):
    """The batch block: the success line, then one line per thread count with 'median of 9 calls'."""
    _res, out = ur5e_run
    threads = [line for line in out.splitlines() if line.startswith("ur5e       threads ")]
    assert [int(t.split()[2]) for t in threads] == bench.thread_counts()
    assert all("median of 9 calls" in t and "x of 1 thread" in t for t in threads)
    assert threads[0].rstrip().endswith("1.00x of 1 thread")


def test_bench_csv_has_every_line_and_thread_count(tmp_path, capsys):
    """--csv FILE: the header, one row per line and one per batch thread count, the values of the table."""
    path = tmp_path / "bench.csv"
    rc = cli.main(["bench", "--robots", "planar3", "--solvers", "lm-fast", "--n", "12", "--batch-n", "10",
                   "--max-iters", "500", "--csv", str(path)])
    out = capsys.readouterr().out
    assert rc == 0 and f"wrote {path}" in out
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
        f.seek(0)
        assert next(csv.reader(f)) == list(bench.CSV_COLUMNS)
    assert [r["line"] for r in rows] == ["lm-fast", "lm-fast kernel"] + ["lm-fast batch"] * len(bench.thread_counts())
    table = rows_of(out, "planar3")
    for r in rows[:2]:
        assert r["n"] == "12" and table[r["line"]][1] == f"{100 * float(r['success_rate']):.2f}%"
        assert float(r["time_median_s"]) <= float(r["time_p95_s"]) <= float(r["time_p99_s"])
        lo, hi = wilson(int(r["successes"]), 12)
        assert (float(r["success_ci_low"]), float(r["success_ci_high"])) == (lo, hi)
    assert rows[1]["iters_median"] == ""  # the kernel line does not report iterations
    assert [r["threads"] for r in rows[2:]] == [str(t) for t in bench.thread_counts()]
    assert all(r["calls"] == "9" for r in rows[2:])
    assert not [p.name for p in tmp_path.iterdir() if p.name != "bench.csv"]  # no temporary file left


@needs("rtb-lm", "pybullet")
def test_bench_peer_lines_and_their_direct_calls(capsys):
    """With the reference peers: their adapter lines on --peer-n targets, their direct lines on all n, and the
    own lines' ratios against the direct lines, in the table and the goal check."""
    res, out = run_bench(["panda"], ["lm-fast", "rtb-lm", "pybullet"], n=12, peer_n=4, batch_n=0, max_iters=1000)
    rows = rows_of(out, "panda")
    assert list(rows) == ["lm-fast", "lm-fast kernel", "rtb-lm", "rtb-lm direct", "pybullet", "pybullet direct"]
    assert [rows[k][0] for k in rows] == ["12", "12", "4", "12", "4", "12"]
    lines = res["robots"]["panda"]["lines"]
    f = lines["lm-fast"]
    both = [lines[d].ok & f.ok for d in ("rtb-lm direct", "pybullet direct")]
    x, y = (np.median(lines[d].times[b]) / np.median(f.times[b]) for d, b in zip(("rtb-lm direct", "pybullet direct"),
                                                                                  both))
    assert rows["lm-fast"][9:11] == [f"{x:.1f}x", f"{y:.1f}x"]  # on the targets both solved
    assert f"{x:.1f}x on {int(both[0].sum())} targets" in out.split("goals (")[1]
    assert families_of(out, "panda") == {"lm-fast": "numerical", "lm-fast kernel": "numerical", "rtb-lm": "peer",
                                         "rtb-lm direct": "peer", "pybullet": "peer", "pybullet direct": "peer"}
    assert np.array_equal(lines["rtb-lm"].ok, lines["rtb-lm direct"].ok[:4])
    assert np.array_equal(lines["pybullet"].ok, lines["pybullet direct"].ok[:4])


def _same_answers(name, robot_name, n=12, **params):
    """Per trial: the adapter's answer (prepare, call, finish) and the direct call's answer, compared to the bit."""
    robot = robots.load(robot_name)
    kin = robot.kinematics()
    solver = solvers.make(name, **params)
    fn, why = direct_for(solver, kin)
    assert fn is not None, why
    trials = suites.make("reachable", robot, n, seed=0)
    same = []
    for t in trials:
        res = solver.solve(kin, t.target, np.array(t.q0), TOL_POS, TOL_ROT, 1000, seed=t.seed, record=False)
        call, answer = fn(solver, kin, t.target, np.array(t.q0), t.seed, 1000, TOL_POS, TOL_ROT)
        got = answer(call(None))
        want = res.solutions if name == "analytic" else res.q
        same.append(want is not None and np.array_equal(got, want) or (want is None and len(got) == 0))
    return same


@needs("rtb-lm")
@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
def test_rtb_direct_call_answers_as_the_adapter(robot_name):
    """ets.ik_LM called as its users write it returns the adapter's q to the bit on every target."""
    assert all(_same_answers("rtb-lm", robot_name))


@needs("pybullet")
@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
def test_pybullet_direct_call_answers_as_the_adapter(robot_name):
    """calculateInverseKinematics with the adapter's settings returns the adapter's q to the bit."""
    assert all(_same_answers("pybullet", robot_name))


@needs("pybullet")
def test_pybullet_direct_call_follows_the_adapters_settings():
    """A variant's settings (damping, the null-space limits) reach the direct call: the answers still agree, and
    the adapter with several calls has no direct line."""
    assert all(_same_answers("pybullet", "panda", n=6, joint_damping=0.01))
    assert all(_same_answers("pybullet", "ur5e", n=6, limits="nullspace", joint_damping=None))
    fn, why = direct_for(solvers.make("pybullet", calls=3), robots.load("panda").kinematics())
    assert fn is None and why == "the direct call is one calculateInverseKinematics; the adapter makes up to calls=3"


@pytest.mark.parametrize("name,robot_name", [("lm-fast", "panda"), ("analytic", "ur5e"), ("analytic", "panda"),
                                             ("analytic", "iiwa7")])
def test_own_kernels_answer_as_their_solve(name, robot_name):
    """The compiled kernel on preallocated arrays gives solve's q (lm-fast) or every solution (analytic)."""
    assert all(_same_answers(name, robot_name))


def test_every_direct_call_has_a_registered_solver():
    """Each direct call is named after a registered solver, so a line is never orphaned by a rename."""
    assert set(DIRECT) <= set(solvers.names())


def test_recheck_rejects_limit_violations_and_misses():
    """The bench's own verdict: a q outside the limits or off the target by more than tol fails; of several
    solutions, one that passes is enough, and none is a failure."""
    robot = robots.load("panda")
    kin = robot.kinematics()
    checker = Checker(robot)
    q = kin.home.copy()
    target = robots.Pose(*kin.fk(q))
    assert bench.recheck(checker, target, q, TOL_POS, TOL_ROT)
    off = q.copy()
    off[0] += 1e-3
    assert not bench.recheck(checker, target, off, TOL_POS, TOL_ROT)
    out = q.copy()
    out[3] = kin.joint_limits[3, 1] + 0.01
    assert not bench.recheck(checker, robots.Pose(*kin.fk(out)), out, TOL_POS, TOL_ROT)
    assert bench.recheck_any(checker, target, np.array([off, q]), TOL_POS, TOL_ROT)
    assert not bench.recheck_any(checker, target, np.array([off]), TOL_POS, TOL_ROT)
    assert not bench.recheck_any(checker, target, np.zeros((0, 7)), TOL_POS, TOL_ROT)


@pytest.mark.parametrize("argv,message", [
    (["--robots", "pandda"], "unknown robot 'pandda'; known: gen3, iiwa14, iiwa7, panda, planar2, planar3, scara, ur5e, "
                             "ur5e-rail; did you mean 'panda'?"),
    (["--n", "0"], "argument --n: must be a positive integer, got '0'"),
    (["--peer-n", "-3"], "argument --peer-n: must be a positive integer, got '-3'"),
    (["--batch-calls", "5"], "--batch-calls must be at least 9 (the batch figure is a median of at least 9 "
                             "calls), got 5"),
    (["--csv", "/nonexistent-dir/b.csv"], "--csv /nonexistent-dir/b.csv: the directory /nonexistent-dir does "
                                          "not exist"),
])
def test_bench_bad_input_exits_2_with_one_line(capsys, argv, message):
    """Bad input: exit 2, exactly one line naming the bad value (and the choices), nothing on stdout."""
    try:
        rc = cli.main(["bench", *argv])
    except SystemExit as e:  # argparse's own errors leave through sys.exit
        rc = e.code
    assert rc == 2
    cap = capsys.readouterr()
    assert cap.err == f"ikbench: error: {message}\n"
    assert cap.out == ""


def test_bench_unknown_solver_exits_2_naming_the_choices(capsys):
    """An unknown solver: exit 2, one line with the known solvers and the nearest name."""
    assert cli.main(["bench", "--solvers", "lm-fats"]) == 2
    cap = capsys.readouterr()
    assert cap.err.startswith("ikbench: error: unknown solver 'lm-fats'; known: ")
    assert cap.err.endswith("did you mean 'lm-fast'?\n") and cap.err.count("\n") == 1
    assert cap.out == ""


def test_bench_run_refuses_bad_options():
    """bench.run, called from Python, validates as the CLI does: n < 1 and unknown options name the value."""
    with pytest.raises(InputError, match=r"^bench option n must be a positive integer, got 0$"):
        bench.run(["ur5e"], ["lm-fast"], out=io.StringIO(), n=0)
    with pytest.raises(InputError, match=r"^unknown bench option 'samples'; known: batch_calls, "):
        bench.run(["ur5e"], ["lm-fast"], out=io.StringIO(), samples=3)


def _same_solution_sets(name, robot_name, n=12):
    """Per trial: the adapter's solutions and the direct call's, mapped into the limits and ordered as the
    adapter maps them, compared to the bit."""
    from solvers.peers._solutions import admit

    robot = robots.load(robot_name)
    kin = robot.kinematics()
    solver = solvers.make(name)
    fn, why = direct_for(solver, kin)
    assert fn is not None, why
    lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
    same, count = [], 0
    for t in suites.make("reachable", robot, n, seed=0):
        q0 = np.array(t.q0)
        res = solver.solve(kin, t.target, q0, TOL_POS, TOL_ROT, 1000, seed=t.seed, record=False)
        call, answer = fn(solver, kin, t.target, q0, t.seed, 1000, TOL_POS, TOL_ROT)
        got = admit(answer(call(None)), q0, lo, hi)
        same.append(got.shape == res.solutions.shape and np.array_equal(got, res.solutions))
        count += len(got)
    assert count >= n // 2, count  # the sets compared are not all empty
    return same


@needs("eaik", "ik-geo", "frankik")
@pytest.mark.parametrize("name,robot_name", [("eaik", "ur5e"), ("eaik", "panda"), ("eaik", "iiwa7"),
                                             ("ik-geo", "ur5e"), ("ik-geo", "panda"), ("ik-geo", "iiwa7"),
                                             ("frankik", "panda")])
def test_closed_form_peers_direct_calls_answer_as_their_adapters(name, robot_name):
    """EAIK's calculate_IK, IK-Geo's get_ik and frankik's ik_full called as their users write them give the
    adapter's solution set to the bit (the held joint at the start's value)."""
    assert all(_same_solution_sets(name, robot_name))


@needs("pyroki")
@pytest.mark.slow
def test_pyroki_direct_call_answers_as_the_adapter():
    """PyRoki's jitted solve called directly returns the adapter's q to the bit."""
    assert all(_same_answers("pyroki", "ur5e", n=6))


@needs("trac-ik", "eaik", "ik-geo", "frankik", "pyroki")
@pytest.mark.slow
def test_bench_reference_peer_lines_compile_line_batch_and_goals():
    """With the reference peers: TRAC-IK's, EAIK's, IK-Geo's and frankik's adapter and direct lines on all n
    targets, PyRoki's on --peer-n after a compile line of its own, the batch comparison of lm-fast and PyRoki
    at one batch size, and the reference goals (TRAC-IK, the closed forms, the batch) in the goal check."""
    res, out = run_bench(["panda"], ["lm-fast", "analytic", "trac-ik", "eaik", "ik-geo", "frankik", "pyroki"],
                         n=10, peer_n=4, batch_n=12, max_iters=100)
    rows = rows_of(out, "panda")
    for label in ("trac-ik", "trac-ik direct", "eaik", "eaik direct", "ik-geo", "ik-geo direct", "frankik",
                  "frankik direct"):
        assert rows[label][0] == "10", label
    assert rows["pyroki"][0] == "4" and rows["pyroki direct"][0] == "4"
    assert "panda    pyroki: compiled in " in out and "(JAX, once per robot and iteration cap; not in any time below)" in out
    lines = res["robots"]["panda"]["lines"]
    for label in ("eaik", "eaik direct", "frankik", "frankik direct"):
        assert lines[label].solutions is not None
    cmp_ = res["robots"]["panda"]["batch_compare"]
    assert cmp_["n"] == 12 and set(cmp_["lines"]) == {"lm-fast", "pyroki"}
    assert "pyroki: batched solve compiled in" in out
    goals = out.split("goals (")[1]
    assert "lm-fast (numerical) success >= trac-ik's (peer, numerical) at <= 1/10 of its median" in goals
    for peer in ("eaik", "ik-geo", "frankik"):
        assert f"analytic.solutions (analytic) faster than {peer} direct (peer, analytic)" in goals
    assert "batch of 12 (3 calls each): lm-fast " in goals and "; pyroki " in goals
