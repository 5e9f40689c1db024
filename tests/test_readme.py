"""The README runs as written: its Python examples, and every command of its ```sh blocks.

The Gymnasium example is checked in test_env.py. Commands run as subprocesses, the way a user
types them, each on a small run into a temporary directory (a few seconds each); the
``pip install`` lines are checked against what .ci/run installs and runs.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
CI = ROOT / ".ci" / "run"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PLUGIN_COMMAND = ("IKBENCH_PLUGINS=my_solver PYTHONPATH=docs/examples ikbench run --solvers my-solver,dls "
                  "--robots panda --quick")
STAMP = "results/runs/<stamp>"  # the README's placeholder for a run directory


def text() -> str:
    return README.read_text()


def section(heading: str, md: str | None = None) -> str:
    """The text of the section under ``heading`` (a '## ' line), up to the next one."""
    md = text() if md is None else md
    return md.split(heading + "\n", 1)[1].split("\n## ", 1)[0]


def python_blocks(md: str) -> list[str]:
    return [b.split("```", 1)[0] for b in md.split("```python\n")[1:]]


def sh_commands(md: str) -> list[str]:
    """The commands of the ```sh blocks: comments dropped, continuation lines joined, in order."""
    out = []
    for block in md.split("```sh\n")[1:]:
        body = block.split("```", 1)[0].replace("\\\n", " ")
        for line in body.splitlines():
            line = re.sub(r"(^|\s)#.*$", "", line).strip()
            if line:
                out.append(" ".join(line.split()))
    return out


def steps(command: str) -> list[str]:
    """``a && b`` as [a, b]."""
    return [s.strip() for s in command.split("&&")]


def ci_installs() -> set[str]:
    """The targets of the ``pip install`` lines of .ci/run (without options), e.g. ``.[test]``."""
    targets = set()
    for line in CI.read_text().splitlines():
        words = shlex.split(line, comments=True) if "pip install" in line else []
        if words:
            rest = words[words.index("install") + 1:]
            targets.update(w for w in rest if not w.startswith("-") and w != "pip")
    return targets


def ci_commands() -> set[str]:
    """The commands .ci/run runs: its lines split at ``&&``, subshell parentheses dropped, and its
    ``run_tests`` (pytest, failing on exit code 5 too) read as ``pytest``."""
    out = set()
    for line in CI.read_text().splitlines():
        for part in re.sub(r"(^|\s)#.*$", "", line).split("&&"):
            part = " ".join(part.strip().strip("()").split())
            out.add("pytest" if part == "run_tests" else part)
    return out


def ikbench_exe() -> str:
    exe = Path(sys.executable).with_name("ikbench")
    found = str(exe) if exe.exists() else shutil.which("ikbench")
    if not found:
        pytest.skip("the ikbench command is not installed (pip install .)")
    return found


def run(command: str, *extra: str, timeout: float = 300, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """Run one README command as a user would, from the repository root, with ``extra`` arguments
    appended. Leading VAR=value words set the environment; PYTHONPATH is put in front of the
    one this test runs with (a relative entry is taken from the repository root)."""
    words = shlex.split(command)
    env = dict(os.environ)
    while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
        key, value = words.pop(0).split("=", 1)
        if key == "PYTHONPATH":
            value = os.pathsep.join([str(ROOT / p) for p in value.split(os.pathsep)]
                                    + [p for p in env.get(key, "").split(os.pathsep) if p])
        env[key] = value
    env.setdefault("MUJOCO_GL", "egl")
    assert words[0] == "ikbench", command
    p = subprocess.run([ikbench_exe(), *words[1:], *extra], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    assert p.returncode == 0, f"{command} {' '.join(extra)}: exit {p.returncode}\n{p.stderr[-2000:]}"
    return p


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def needs_plots():
    pytest.importorskip("matplotlib", reason="the plots extra is not installed: pip install '.[plots]'")
    pytest.importorskip("imageio", reason="the plots extra is not installed: pip install '.[plots]'")


# --- the Python examples ---------------------------------------------------------------------


def test_readme_library_example_solves_its_target(capsys):
    """The 'library, in a few lines' example runs and reports a converged solve."""
    block = text().split("The library, in a few lines:", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out.split()
    assert out[0] == "converged"
    assert float(out[2]) <= 1e-5 and float(out[4]) <= 1e-4


def user_urdf(path: Path) -> Path:
    """A user's URDF: the UR5e's, its end-effector link renamed ``tool0``."""
    import robots

    urdf = (Path(robots.robot.MODELS) / "ur5e.urdf").read_text()
    assert urdf.count('link name="ee"') == 1
    path.write_text(urdf.replace('link name="ee"', 'link name="tool0"').replace('link="ee"', 'link="tool0"'))
    return path


def bench_toml() -> str:
    """The README's benchmark file (the ```toml block of 'Your own robot')."""
    return section("## Your own robot").split("```toml\n", 1)[1].split("```", 1)[0]


@pytest.fixture
def user_dir(tmp_path) -> Path:
    """A user's folder: arm.urdf and the README's bench.toml."""
    folder = tmp_path / "user"
    folder.mkdir()
    user_urdf(folder / "arm.urdf")
    (folder / "bench.toml").write_text(bench_toml())
    return folder


# --- the commands ----------------------------------------------------------------------------


def test_readme_quick_start_has_exactly_the_two_commands():
    """Quick start names one install-and-run and one install-and-test command, the ones CI runs."""
    commands = [b.split("```", 1)[0].strip() for b in section("## Quick start").split("```sh")[1:]]
    assert commands == ["pip install . && ikbench run --quick",
                        "pip install '.[test,plots,peers,distributed]' && pytest"]


def test_readme_pip_installs_are_what_ci_installs_and_runs():
    """Every `pip install X && CMD` of the README: .ci/run installs X in a fresh venv and runs CMD there."""
    installs, lines = ci_installs(), ci_commands()
    checked = 0
    for command in sh_commands(text()):
        first, *rest = steps(command)
        if not first.startswith("pip install"):
            continue
        target = shlex.split(first)[2:]
        assert len(target) == 1 and target[0] in installs, f"{command}: .ci/run installs {sorted(installs)}"
        for cmd in rest:
            assert cmd in lines, f"{command}: .ci/run does not run {cmd!r}"
        checked += 1
    assert checked >= 2
    assert {".", ".[test]", ".[test,plots,peers,distributed]"} <= installs


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    """A small run with frames (for the figures), standing in for the README's results/runs/<stamp>."""
    out = tmp_path_factory.mktemp("readme") / "run"
    run("ikbench run --robots panda --solvers dls,lm-fast,pybullet --suites reachable,trajectory --n 3 --no-progress",
        "--out", str(out))
    return out


def check_list(p, out):
    import robots

    assert all(f"  {name} " in p.stdout for name in robots.names()) and "suites:" in p.stdout


def check_quick(p, out):
    got = {(r["robot"], r["solver"], r["suite"], r["n"]) for r in rows(out / "summary.csv")}
    from harness.run import config

    assert got == {("planar2", "dls", s, str(config.QUICK_N)) for s in ("reachable", "near-singular", "unreachable")}


def check_report(p, out):
    assert p.stdout.splitlines()[1].split()[:6] == ["robot", "solver", "family", "suite", "n", "success"]


def check_paired(p, out):
    check_report(p, out)
    assert "paired: lm-fast against pybullet on the same targets and starts" in p.stdout
    assert "McNemar p" in p.stdout


def check_verify(p, out):
    assert "every verdict agrees with its answer" in p.stdout


def check_plot(p, out):
    assert {"speed_success.png", "convergence.png", "arm_panda.gif"} <= {f.name for f in out.iterdir()}


def check_html(p, out):
    assert (out / "report.html").stat().st_size > 1000


def summary(out) -> dict:
    return {(r["robot"], r["solver"], r["suite"]): float(r["success_rate"]) for r in rows(out / "summary.csv")}


def check_own_robot(p, out):
    got = summary(out)
    assert set(got) == {(r, s, x) for r in ("ur5e", "arm:tool0") for s in ("dls", "lm-fast")
                        for x in ("reachable", "near-singular")}
    assert got[("arm:tool0", "lm-fast", "reachable")] == got[("ur5e", "lm-fast", "reachable")] == 1.0
    rec = json.loads((out / "run.json").read_text())["robots"]["arm:tool0"]
    assert rec["ee"] == "tool0" and rec["dof"] == 6 and len(rec["sha256"]) == 64


def check_bench_file(p, out):
    assert set(summary(out)) == {(r, "dls-0.2", "reachable") for r in ("arm:tool0", "panda")}
    meta = json.loads((out / "run.json").read_text())
    assert meta["solvers"]["dls-0.2"]["params"]["damping"] == 0.2
    assert meta["robots"]["panda"]["dof"] == 6 and list(meta["robots"]["panda"]["locked"]) == ["joint7"]
    assert meta["robots"]["arm:tool0"]["home"] == [0, -1.57, 1.57, -1.57, -1.57, 0]


def check_params(p, out):
    assert any(line.split()[:2] == ["damping", "0.05"] for line in p.stdout.splitlines())


def check_variants(p, out):
    assert {r["solver"] for r in rows(out / "trials.csv")} == {"dls(damping=0.02)", "dls(damping=0.2)", "lm-fast"}


def check_bench(p, out):
    text = p.stdout.split("\nend: ")[0]
    for label in ("lm-fast", "lm-fast kernel", "analytic", "analytic kernel"):
        assert any(line.startswith("ur5e") and line[9:29].strip() == label for line in text.splitlines()), label
    assert "ur5e       threads 1" in text and "goals (" in p.stdout
    assert out.with_suffix(".csv").read_text().startswith("robot,line,family,kind,n,")


def check_sim(p, out):
    assert {(r["suite"], r["n"]) for r in rows(out / "summary.csv")} == {
        ("sim-reach", "1"), ("sim-path", "1"), ("sim-singular", "1")}
    assert "demand/vmax" in p.stdout


def check_sim_singular(p, out):
    demand = {r["solver"]: float(r["qd_demand_peak"]) for r in rows(out / "trials.csv")}
    assert demand["pinv"] > 1.0 > demand["dls"]  # episode 0 is the wrist crossing


def check_collisions(p, out):
    r = rows(out / "trials.csv")
    assert {x["suite"] for x in r} == {"reachable", "scene-table", "scene-shelf"}
    assert all(x["collision_ok"] in ("0", "1") for x in r)
    assert not [x for x in r if x["success"] == "1" and x["collision_ok"] == "0"]
    assert not [x for x in r if x["solver"] == "lm-fast(collision_free=true)" and x["collision_ok"] == "0"
                and x["pose_ok"] == "1" and x["status"] == "converged"]


# Each command the README's ```sh blocks show (the part after `pip install ... &&` too), how it is
# run here, and what is checked. "{out}" is a fresh directory; "<stamp>" a small finished run.
COVERED = {
    "ikbench list": ((), check_list, False),
    # The full quick run takes minutes on 2 cores (.ci/run runs it as written); here on one robot and solver.
    "ikbench run --quick": (("--robots", "planar2", "--solvers", "dls", "--no-progress", "--out", "{out}"),
                            check_quick, False),
    f"ikbench report {STAMP}": ((), check_report, False),
    f"ikbench report {STAMP} --paired lm-fast,pybullet": ((), check_paired, False),
    f"ikbench verify {STAMP}": ((), check_verify, False),
    f"ikbench plot {STAMP}": ((), check_plot, True),
    f"ikbench report {STAMP} --html": ((), check_html, True),
    "ikbench run --robots ur5e,arm.urdf:tool0 --solvers dls,lm-fast --suites reachable,near-singular --n 50":
        (("--n", "3", "--workers", "1", "--no-progress", "--out", "{out}"), check_own_robot, False),
    "ikbench run --config bench.toml": (("--n", "2", "--suites", "reachable", "--workers", "1", "--no-progress",
                                         "--out", "{out}"), check_bench_file, False),
    "ikbench list --params dls": ((), check_params, False),
    "ikbench run --robots panda,ur5e --solvers lm-fast,'lm-fast(collision_free=true)' --suites "
    "reachable,scene-table,scene-shelf --n 50":
        (("--n", "3", "--workers", "1", "--no-progress", "--out", "{out}"), check_collisions, False),
    # --protocol single: dls's failing trials would take a hundred searches each under the default
    "ikbench run --solvers 'dls(damping=0.02),dls(damping=0.2),lm-fast' --robots panda --quick":
        (("--suites", "reachable", "--protocol", "single", "--workers", "1", "--no-progress", "--out", "{out}"),
         check_variants, False),
    # The goal figures' bench on one arm and a few targets (the peers skipped where not installed)
    "ikbench bench --solvers lm-fast,analytic,rtb-lm,pybullet --csv bench.csv":
        (("--robots", "ur5e", "--n", "10", "--peer-n", "3", "--batch-n", "10", "--searches", "3",
          "--csv", "{out}.csv"), check_bench, False),
    # The sim suites: on one robot and solver, one episode each
    "ikbench run --suites sim-reach,sim-path,sim-singular":
        (("--robots", "ur5e", "--solvers", "dls", "--sim-n", "1", "--workers", "1", "--no-progress", "--out", "{out}"),
         check_sim, False),
    "ikbench run --robots ur5e --solvers pinv,dls,lm-fast --suites sim-singular --sim kinematic --sim-n 12":
        (("--sim-n", "1", "--workers", "1", "--no-progress", "--out", "{out}"), check_sim_singular, False),
    PLUGIN_COMMAND: None,  # test_readme_plugin_command_benchmarks_the_example_solver
    "pytest": None,  # test_readme_pip_installs_are_what_ci_installs_and_runs
}


def test_every_readme_command_is_covered():
    """Each command of the README's ```sh blocks is one this module runs or checks, and the other way round."""
    shown = {s for c in sh_commands(text()) for s in steps(c) if not s.startswith("pip install")}
    assert shown == set(COVERED)


@pytest.mark.parametrize("command", [c for c, how in COVERED.items() if how is not None])
@pytest.mark.slow
def test_readme_command_runs(command, small_run, user_dir, tmp_path):
    """Each command, as a user types it; those naming arm.urdf or bench.toml run in a folder holding
    them (a URDF of the user's, the README's benchmark file)."""
    extra, check, plots = COVERED[command]
    if plots:
        needs_plots()
    out = tmp_path / "out"
    if STAMP in command:
        command, out = command.replace(STAMP, str(small_run)), small_run
    cwd = user_dir if ("arm.urdf" in command or "bench.toml" in command) else ROOT
    p = run(command, *(a.replace("{out}", str(out)) for a in extra), cwd=cwd)
    check(p, out)


@pytest.mark.slow
def test_readme_plugin_command_benchmarks_the_example_solver(tmp_path):
    """The README's plugin command, as shown: my-solver from docs/examples runs beside dls, with sensible results."""
    assert PLUGIN_COMMAND in sh_commands(section("## Your own solver"))
    out = tmp_path / "plugin"
    run(PLUGIN_COMMAND, "--out", str(out), "--no-progress")
    trials = [r for r in rows(out / "trials.csv") if r["solver"] == "my-solver"]
    from harness.run import config

    n = config.QUICK_N
    assert len(trials) == 3 * n  # --quick: QUICK_N trials per suite
    assert all(r["status"] in ("converged", "max_iters", "singular") and not r["error"] for r in trials)
    rate = {s: sum(r["success"] == "1" for r in trials if r["suite"] == s) / n
            for s in ("reachable", "near-singular", "unreachable")}
    assert rate["reachable"] >= 0.25 and rate["near-singular"] >= 0.25, rate
    assert rate["unreachable"] == 0.0
    assert json.loads((out / "run.json").read_text())["plugins"] == ["my_solver"]


def test_example_plugin_documents_the_readme_command():
    """docs/examples/my_solver.py shows the same command as the README."""
    assert PLUGIN_COMMAND in " ".join((ROOT / "docs" / "examples" / "my_solver.py").read_text().split())


# --- the docs pages --------------------------------------------------------------------------


def help_options(sub: str) -> set[str]:
    p = subprocess.run([ikbench_exe(), sub, "--help"], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, COLUMNS="200"))
    assert p.returncode == 0, p.stderr
    return set(re.findall(r"--[a-z][a-z-]*", p.stdout))


def test_docs_ikbench_commands_use_options_that_exist():
    """Every `ikbench SUB --option` in the ```sh blocks of docs/*.md names a subcommand and options it has."""
    used: dict[str, set[str]] = {}
    for page in DOCS:
        for command in sh_commands(page.read_text()):
            for step in steps(command):
                words = shlex.split(step)
                if words[0] == "ikbench":
                    used.setdefault(words[1], set()).update(w.split("=")[0] for w in words if w.startswith("--"))
                elif words[0] == "python":
                    script = ROOT / words[1]
                    assert script.is_file(), step
                    assert all(w in script.read_text() for w in words if w.startswith("--")), step
    assert {"run", "compare", "gate"} <= set(used)
    for sub, options in used.items():
        missing = options - help_options(sub)
        assert not missing, f"ikbench {sub}: no option {sorted(missing)}"


def test_docs_and_readme_links_resolve():
    """Every relative link of the README and docs/*.md points at a file of the repository."""
    for page in [README, *DOCS]:
        for target in re.findall(r"\]\(([^)#\s]+)\)", page.read_text()):
            if "://" not in target:
                assert (page.parent / target).exists(), f"{page.name}: {target}"
