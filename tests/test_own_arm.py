"""Benchmarking one's own arm and one's own solver settings: robots by path, solver variants with
parameters, benchmark files, ``list --params``, and plugins found through entry points."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import robots
import solvers
from harness.cli import main
from harness.run import RunConfig, config
from harness.run.specs import RobotRef, parse_robot, sha256, unique_labels
from harness.run.trials import Context

ROOT = Path(__file__).resolve().parent.parent


def pybullet_model(rel: str) -> Path:
    data = pytest.importorskip("pybullet_data", reason="pybullet_data is not installed (pip install '.[peers]')")
    path = Path(data.getDataPath()) / rel
    if not path.is_file():
        pytest.skip(f"pybullet_data has no {rel}")
    return path


def my_arm(folder: Path, name: str = "myarm.xml", site: str = "tip") -> Path:
    """A user's MJCF file: planar2's model with its end-effector site renamed."""
    xml = (robots.robot.MODELS / "planar2.xml").read_text()
    assert xml.count('site name="ee"') == 1
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(xml.replace('site name="ee"', f'site name="{site}"'))
    return path


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def ikbench(*argv, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def success(out: Path) -> dict[tuple[str, str, str], float]:
    return {(r["robot"], r["solver"], r["suite"]): float(r["success_rate"]) for r in rows(out / "summary.csv")}


# --- robots by path ------------------------------------------------------------------------


def test_path_robots_from_the_cli_run_and_lm_fast_reaches_every_target(tmp_path, capsys):
    """xarm6:link6 and the Franka panda:panda_hand of pybullet_data and an MJCF by path: labelled by
    file stem and ee, lm-fast at 100% on reachable, and run.json records where each came from."""
    xarm = pybullet_model("xarm/xarm6_robot.urdf")
    panda = pybullet_model("franka_panda/panda.urdf")
    arm = my_arm(tmp_path / "models")
    out = tmp_path / "run"
    code, stdout, err = ikbench("run", "--robots", f"ur5e,{xarm}:link6,{panda}:panda_hand,{arm}:tip",
                                "--solvers", "lm-fast", "--suites", "reachable", "--n", "6", "--workers", "1",
                                "--no-progress", "--out", out, capsys=capsys)
    assert code == 0, err
    labels = ["franka_panda/panda:panda_hand", "myarm:tip", "ur5e", "xarm6_robot:link6"]
    assert success(out) == {(r, "lm-fast", "reachable"): 1.0 for r in labels}
    assert all(f"\n{r} " in stdout for r in labels)  # the table names them
    meta = json.loads((out / "run.json").read_text())
    rec = meta["robots"]
    assert set(rec) == set(labels)
    assert rec["myarm:tip"]["path"] == str(arm.resolve()) and rec["myarm:tip"]["sha256"] == sha256(arm)
    assert rec["xarm6_robot:link6"]["ee"] == "link6" and rec["xarm6_robot:link6"]["dof"] == 6
    assert any("kinematics only" in n for n in rec["xarm6_robot:link6"]["notes"])
    assert rec["franka_panda/panda:panda_hand"]["dof"] == 7  # the fingers off the chain are locked
    assert set(rec["franka_panda/panda:panda_hand"]["locked"]) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert rec["ur5e"] == {**rec["ur5e"], "builtin": "ur5e", "notes": []}
    assert meta["args"]["robots"][0] == "ur5e"  # a built-in robot stays a name


def test_peers_get_a_urdf_of_a_robot_whose_label_has_a_folder_and_a_site(tmp_path, capsys):
    """A robot labelled franka_panda/panda:panda_hand is generated into a URDF the URDF-based peers load
    (its label is no file name): pybullet runs on it instead of being skipped."""
    panda = pybullet_model("franka_panda/panda.urdf")
    out = tmp_path / "run"
    code, _, err = ikbench("run", "--robots", f"{panda}:panda_hand", "--solvers", "pybullet",
                           "--suites", "reachable", "--n", "4", "--workers", "1", "--no-progress", "--out", out,
                           capsys=capsys)
    assert code == 0, err
    assert "skipped" not in err
    rows = list(csv.DictReader(open(out / "trials.csv")))
    assert {r["solver"] for r in rows} == {"pybullet"} and all(r["status"] != "error" for r in rows)


def test_robot_labels_are_unique_and_stable(tmp_path):
    a = my_arm(tmp_path / "a", "arm.xml")
    b = my_arm(tmp_path / "b", "arm.xml")
    p = my_arm(tmp_path / "x", "panda.xml", site="ee")
    refs = unique_labels([parse_robot(f"{a}:tip"), parse_robot(f"{b}:tip"), parse_robot(str(p)),
                          parse_robot(f"{a}:tip"), parse_robot("panda")])
    assert [r.label for r in refs] == ["a/arm:tip", "b/arm:tip", "x/panda", "panda"]
    assert [r.label for r in unique_labels([parse_robot(f"{a}:tip")])] == ["arm:tip"]


def test_a_robot_path_that_does_not_load_is_one_line_and_writes_nothing(tmp_path, capsys):
    arm = my_arm(tmp_path)
    for spec, msg in ((f"{arm}:nope", f"unknown ee_site 'nope' in {arm}; known: base, link1, link2, tip"),
                      (str(tmp_path / "gone.urdf:tool0"), f"robot model file not found: {tmp_path / 'gone.urdf'}")):
        code, _, err = ikbench("run", "--robots", spec, "--solvers", "dls", "--out", tmp_path / "o", capsys=capsys)
        assert (code, err) == (2, f"ikbench: error: {msg}\n")
        assert not (tmp_path / "o").exists()


def test_run_config_round_trips_specs_and_workers_build_the_variant(tmp_path):
    """What a local or Dask worker gets (RunConfig.to_dict() through JSON) builds the same robot file
    and the solver with its parameters."""
    arm = my_arm(tmp_path)
    cfg = RunConfig(robots=config.resolve_robots([f"{arm}:tip", "planar2"]),
                    solvers=config.resolve_solvers(["dls(damping=0.2, limits='wrap')", "lm"]), suites=("reachable",))
    again = RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg
    ctx = Context(again.robot("myarm:tip"), again.solver("dls(damping=0.2, limits='wrap')"))
    assert ctx.robot.name == "myarm:tip" and ctx.robot.path == arm.resolve()
    assert (ctx.solver.damping, ctx.solver.limits) == (0.2, "wrap")


def test_reach_env_takes_a_robot_by_path(tmp_path):
    import gymnasium

    import harness  # noqa: F401 (registers the env)

    arm = my_arm(tmp_path)
    for kw in ({"robot": f"{arm}:tip"}, {"robot": str(arm), "ee_site": "tip"}):
        env = gymnasium.make("ikbench/Reach-v0", **kw)
        obs, _ = env.reset(seed=0)
        assert env.unwrapped.robot.name == "myarm:tip" and env.unwrapped.robot.dof == 2
        env.close()


def test_robots_load_home_and_lock():
    r = robots.load("panda", lock=["joint7"], home={"joint2": 0.3})
    assert r.dof == 6 and r.home[1] == 0.3 and "joint7" in r.locked and len(r.velocity_limits) == 6
    r = robots.load("panda", lock={"joint7": 0.5})
    assert r.locked == {"joint7": 0.5}
    from harness.task import suites

    locked = RobotRef("panda", "panda", lock=["joint7"]).load()  # named panda, but not the built-in's 7 joints
    assert [len(t.q0) for t in suites.make("near-singular", locked, 2, seed=0)] == [6, 6]
    with pytest.raises(robots.UnknownNameError, match="unknown joint to lock 'jointx'"):
        robots.load("panda", lock=["jointx"])
    with pytest.raises(robots.InputError, match=r"home: joint 'joint4' = 0 is outside its limits"):
        robots.load("panda", home=[0.0] * 7)
    with pytest.raises(robots.InputError, match="home must have 7 values"):
        robots.load("panda", home=[0.0] * 6)


# --- solver variants -------------------------------------------------------------------------


def test_inline_solver_parameters_label_the_rows(tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = ikbench("run", "--robots", "planar2", "--solvers", "dls(damping=0.2, max_step=inf),dls",
                           "--suites", "reachable", "--n", "3", "--workers", "1", "--no-progress", "--out", out,
                           capsys=capsys)
    assert code == 0, err
    assert {r["solver"] for r in rows(out / "trials.csv")} == {"dls(damping=0.2, max_step=inf)", "dls"}
    rec = json.loads((out / "run.json").read_text())["solvers"]
    assert rec["dls(damping=0.2, max_step=inf)"] == {"use": "dls", "family": "differential",
                                                      "params": {"max_step": float("inf"), "limits": "clamp",
                                                                 "damping": 0.2}}
    assert rec["dls"]["params"]["damping"] == solvers.get_class("dls").param_spec()["damping"].default


@pytest.mark.parametrize("spec, msg", [
    ("dls(dampng=0.1)", "solver 'dls(dampng=0.1)': unknown parameter of solver 'dls': 'dampng'; known: damping, "
                        "limits, max_step; did you mean 'damping'?"),
    ("dls(damping=-1)", "solver 'dls(damping=-1)': damping=-1 is invalid; valid: > 0"),
    ("dls(damping)", "solver 'dls(damping)': parameters are key=value, got 'damping'"),
    ("dlx(damping=1)", "unknown solver 'dlx'; known: " + ", ".join(solvers.names()) + "; did you mean 'dls'?"),
])
def test_bad_inline_parameters_exit_2_with_one_line(spec, msg, tmp_path, capsys):
    code, _, err = ikbench("run", "--robots", "planar2", "--solvers", spec, "--out", tmp_path / "o", capsys=capsys)
    assert (code, err) == (2, f"ikbench: error: {msg}\n")
    assert not (tmp_path / "o").exists()


def test_list_params_shows_defaults_ranges_and_meanings(capsys):
    code, out, _ = ikbench("list", "--params", "dls", capsys=capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("dls: damped least squares")
    assert lines[1].split() == ["parameter", "default", "valid", "meaning"]
    damping = next(line for line in lines if line.split()[0] == "damping")
    assert damping.split()[:3] == ["damping", "0.05", ">"] and "lambda" in damping
    code, _, err = ikbench("list", "--params", "dlx", capsys=capsys)
    assert code == 2 and err.startswith("ikbench: error: unknown solver 'dlx'; known: ") and err.count("\n") == 1


# --- benchmark files -------------------------------------------------------------------------


BENCH = """\
n = 50
seed = 1
suites = ["reachable", "near-singular"]
protocol = "searches"
searches = 20
tol = "loose"
[[robot]]
path = "models/myarm.xml"
ee = "tip"
home = [0.4, 1.2]
[[robot]]
name = "panda"
lock = ["joint7"]
[[solver]]
label = "dls-0.01"
use = "dls"
damping = 0.01
[[solver]]
label = "dls-0.05"
use = "dls"
damping = 0.05
[[solver]]
label = "dls-0.2"
use = "dls"
damping = 0.2
max_step = 0.5
"""


def test_a_benchmark_file_runs_its_solver_variants_and_records_them(tmp_path, capsys):
    arm = my_arm(tmp_path / "models")
    (tmp_path / "bench.toml").write_text(BENCH)
    out = tmp_path / "run"
    code, _, err = ikbench("run", "--config", tmp_path / "bench.toml", "--n", "2", "--suites", "reachable",
                           "--workers", "1", "--no-progress", "--out", out, capsys=capsys)
    assert code == 0, err
    got = success(out)
    assert set(got) == {(r, s, "reachable") for r in ("myarm:tip", "panda") for s in ("dls-0.01", "dls-0.05", "dls-0.2")}
    assert {r["n"] for r in rows(out / "summary.csv")} == {"2"}  # --n overrides the file's n
    meta = json.loads((out / "run.json").read_text())
    assert meta["args"]["seed"] == 1 and meta["args"]["searches"] == 20
    assert (meta["args"]["tol_pos"], meta["args"]["tol_rot"]) == config.TOLERANCES["loose"]
    assert {k: v["params"]["damping"] for k, v in meta["solvers"].items()} == {"dls-0.01": 0.01, "dls-0.05": 0.05,
                                                                             "dls-0.2": 0.2}
    assert meta["solvers"]["dls-0.2"] == {"use": "dls", "family": "differential",
                                          "params": {"max_step": 0.5, "limits": "clamp", "damping": 0.2}}
    assert meta["robots"]["myarm:tip"]["home"] == [0.4, 1.2] and meta["robots"]["myarm:tip"]["path"] == str(arm)
    assert meta["robots"]["panda"]["dof"] == 6 and "joint7" in meta["robots"]["panda"]["locked"]
    assert meta["args"]["robots"][1] == {"label": "panda", "name": "panda", "lock": ["joint7"]}


@pytest.mark.parametrize("text, msg", [
    ("protocl = 'single'", "unknown key 'protocl'; known: allow_collisions, batch, budget_ms, control_hz, executor, "
                           "max_iters, n, out, package_path, protocol, quick, realtime, robot, robots, scheduler, "
                           "searches, seed, sim, sim_n, solver, solvers, srdf, start, strict, suites, timeout, tol, "
                           "tol_pos, tol_rot, workers; did you mean 'protocol'?"),
    ("protocol = 'fast'", "protocol: invalid choice: 'fast' (choose from 'single', 'searches', 'time')"),
    ("n = 0", "n: must be a positive integer, got '0'"),
    ("n = '5'", "n: must be a number, got '5'"),
    ("n = 100000000000000000000", "n: must be a positive integer at most 1000000000, got '100000000000000000000'"),
    ("max_iters = 10000000000", "max_iters: must be a positive integer at most 1000000000, got '10000000000'"),
    ("out = ''", "out: empty value ''; give a directory"),
    ('out = "\\t"', "out: empty value '\\t'; give a directory"),
    ("scheduler = ''", "scheduler: empty value ''; give an address such as tcp://host:8786"),
    ("tol = 'tight'", "tol: invalid choice: 'tight' (choose from 'default', 'strict', 'loose')"),
    ("[[robot]]\nname = 'panda'\neee = 'x'", "[[robot]] 1: unknown key 'eee'; known: ee, geometry, home, label, lock, "
                                            "name, package_path, path, srdf; did you mean 'ee'?"),
    ("[[robot]]\nname = 'pandda'", "[[robot]] 1: unknown robot 'pandda'; known: " + ", ".join(robots.names())
                                   + "; did you mean 'panda'?"),
    ("[[robot]]\nname = 'panda'\nlock = ['jointx']", "[[robot]] 1: unknown joint to lock 'jointx' in "
                                                     f"{robots.robot.MODELS / 'panda.xml'}; known: joint1, joint2, "
                                                     "joint3, joint4, joint5, joint6, joint7; did you mean 'joint7'?"),
    ("[[solver]]\nlabel = 'd'\nuse = 'dls'\ndampng = 0.1", "[[solver]] 1: solver 'd': unknown parameter of solver "
                                                          "'dls': 'dampng'; known: damping, limits, max_step; did you "
                                                          "mean 'damping'?"),
    ("[[solver]]\nuse = 'dls'\ndamping = -1", "[[solver]] 1: solver 'dls': damping=-1 is invalid; valid: > 0"),
    ("[[solver]]\ndamping = 1", "[[solver]] 1: use: the solver to use is missing (use = \"dls\")"),
    ("[[solver]]\nlabel = 'dls(damping=0.2)'\nuse = 'dls'\ndamping = 0.05",
     "[[solver]] 1: label 'dls(damping=0.2)' reads as dls with damping=0.2, but the table runs dls with "
     "damping=0.05; give the label the table's parameters, or one that reads as no solver"),
    ("[[solver]]\nlabel = 'lm'\nuse = 'dls'", "[[solver]] 1: label 'lm' is the name of another solver (this table "
                                             "uses 'dls'); give a label that is no solver's name"),
    ("n = [", None),
])
def test_bad_benchmark_file_keys_and_values_exit_2_with_one_line(text, msg, tmp_path, capsys):
    f = tmp_path / "bench.toml"
    f.write_text(text + "\n")
    code, _, err = ikbench("run", "--config", f, "--out", tmp_path / "o", capsys=capsys)
    assert code == 2 and err.count("\n") == 1
    if msg is None:
        assert err.startswith(f"ikbench: error: {f}: not valid TOML (")
    else:
        assert err == f"ikbench: error: {f}: {msg}\n"
    assert not (tmp_path / "o").exists()


# --- resume and plot of a run with a robot by path ------------------------------------------


def _interrupt(out: Path) -> None:
    """Make a finished run look interrupted before it wrote its files (the journal is empty)."""
    meta = json.loads((out / "run.json").read_text())
    meta["status"] = "interrupted"
    (out / "run.json").write_text(json.dumps(meta))
    for name in ("trials.csv", "summary.csv", "histories.csv", "frames.csv"):
        (out / name).unlink(missing_ok=True)


def _fixed(path: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if not k.startswith("time")} for r in rows(path)]


def test_resume_of_a_run_with_a_robot_by_path(tmp_path, capsys):
    arm = my_arm(tmp_path / "models")
    out = tmp_path / "run"
    argv = ["run", "--robots", f"{arm}:tip", "--solvers", "dls(damping=0.1),lm", "--suites", "reachable",
            "--n", "3", "--workers", "1", "--no-progress"]
    assert ikbench(*argv, "--out", out, capsys=capsys)[0] == 0
    before = _fixed(out / "trials.csv")
    _interrupt(out)
    code, _, err = ikbench("run", "--resume", out, "--no-progress", capsys=capsys)
    assert code == 0, err
    assert _fixed(out / "trials.csv") == before
    _interrupt(out)
    arm.write_text(arm.read_text().replace("<mujoco", "<!-- edited -->\n<mujoco", 1))
    code, _, err = ikbench("run", "--resume", out, "--no-progress", capsys=capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"ikbench: error: cannot resume {out}: robot 'myarm:tip': its model file {arm} changed "
                          "since the run (sha256 ")
    arm.unlink()
    code, _, err = ikbench("run", "--resume", out, "--no-progress", capsys=capsys)
    assert err == (f"ikbench: error: cannot resume {out}: robot 'myarm:tip': its model file {arm} is gone; "
                   "its trials would not be comparable\n")


def test_plot_of_a_run_with_a_robot_by_path_animates_it(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="the plots extra is not installed: pip install '.[plots]'")
    pytest.importorskip("imageio", reason="the plots extra is not installed: pip install '.[plots]'")
    arm = my_arm(tmp_path / "models")
    out = tmp_path / "run"
    code, _, err = ikbench("run", "--robots", f"{arm}:tip", "--solvers", "dls(damping=0.1)", "--suites",
                           "trajectory", "--n", "1", "--workers", "1", "--no-progress", "--out", out, capsys=capsys)
    assert code == 0, err
    code, stdout, err = ikbench("plot", out, capsys=capsys)
    assert code == 0, err
    gif = out / "arm_myarm-tip.gif"
    skipped = [line for line in stdout.splitlines() if line.startswith("skipped arm_myarm-tip.gif: ")]
    if skipped:  # no OpenGL here: the reason, in one line
        assert "MUJOCO_GL" in skipped[0]
    else:
        assert gif.stat().st_size > 1000
    arm.write_text(arm.read_text() + "\n")
    code, stdout, _ = ikbench("plot", out, capsys=capsys)
    assert code == 0
    assert (f"skipped arm_myarm-tip.gif: not animated: robot 'myarm:tip': its model file {arm} changed since the run "
            "(sha256 ") in stdout


# --- plugins ---------------------------------------------------------------------------------


PLUGIN = """\
from solvers import register
from solvers.jacobian import DLS


@register
class HalfDLS(DLS):
    name = "ep-half-dls"
    description = "dls with half the damping (an entry-point plugin of the tests)"
"""

NAMELESS = """\
from solvers import register
from solvers.jacobian import DLS


@register
class Nameless(DLS):
    description = "inherits dls's name"
"""


def dist(folder: Path, module: str, text: str, entry: str | None = None) -> Path:
    """A distribution as pip would leave it: the module and a dist-info with its entry point."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{module}.py").write_text(text)
    info = folder / f"{module}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[ikbench.solvers]\n{module} = {entry or module}\n")
    return folder


def _run(folder: Path, *argv) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(folder), str(ROOT)]), MUJOCO_GL="egl")
    env.pop("IKBENCH_PLUGINS", None)
    return subprocess.run([sys.executable, "-m", "harness.cli", *argv], env=env, capture_output=True, text=True,
                          timeout=300)


def test_an_entry_point_plugin_is_loaded(tmp_path, monkeypatch):
    folder = dist(tmp_path / "site", "ikbench_ep_plugin", PLUGIN)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delenv("IKBENCH_PLUGINS", raising=False)
    try:
        assert config.load_plugins() == ["ikbench_ep_plugin"]
        assert solvers.get_class("ep-half-dls").__module__ == "ikbench_ep_plugin"
    finally:
        solvers.REGISTRY.pop("ep-half-dls", None)
        sys.modules.pop("ikbench_ep_plugin", None)


@pytest.mark.slow
def test_every_command_loads_entry_point_plugins(tmp_path):
    folder = dist(tmp_path / "site", "ikbench_ep_plugin", PLUGIN)
    p = _run(folder, "list")
    assert p.returncode == 0, p.stderr
    assert "  ep-half-dls " in p.stdout
    p = _run(folder, "list", "--params", "ep-half-dls")
    assert p.returncode == 0 and "damping" in p.stdout
    out = tmp_path / "run"
    p = _run(folder, "run", "--robots", "planar2", "--solvers", "ep-half-dls(damping=0.02)", "--suites", "reachable",
             "--n", "2", "--workers", "1", "--no-progress", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert {r["solver"] for r in rows(out / "trials.csv")} == {"ep-half-dls(damping=0.02)"}
    assert json.loads((out / "run.json").read_text())["plugins"] == ["ikbench_ep_plugin"]
    p = _run(folder, "report", str(out))
    assert p.returncode == 0 and "ep-half-dls(damping=0.02)" in p.stdout


def test_a_plugin_class_without_its_own_name_is_a_clear_error(tmp_path):
    folder = dist(tmp_path / "site", "ikbench_nameless", NAMELESS)
    p = _run(folder, "list")
    assert p.returncode == 2
    assert p.stderr == ("ikbench: error: cannot import plugin module 'ikbench_nameless' (from entry point group "
                        "ikbench.solvers): TypeError: solver class ikbench_nameless.Nameless has no name of its own "
                        "(it inherits 'dls'); set name = \"...\" in the class\n")
