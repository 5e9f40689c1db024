"""`ikbench plot DIR` and `ikbench report DIR --html`: the figures, the GIF, the page, and bad input."""

from __future__ import annotations

import base64
import hashlib
import io
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

pytestmark = pytest.mark.slow  # real runs plotted, GIFs rendered

matplotlib = pytest.importorskip("matplotlib", reason="the plots extra is not installed: pip install '.[plots]'")
iio = pytest.importorskip("imageio.v3", reason="the plots extra is not installed: pip install '.[plots]'")
from PIL import Image  # noqa: E402  (a dependency of matplotlib and imageio)

import robots  # noqa: E402
from harness import cli, rundir  # noqa: E402
from harness.reports import plots  # noqa: E402
from harness.reports import animate, html  # noqa: E402
from harness.task import suites  # noqa: E402

ROBOTS = ("planar2", "panda")
SOLVERS = ("dls",)
SUITES = ("reachable", "near-singular", "trajectory", "sim-path", "sim-singular")
N = 3
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def real_run(d):
    """``ikbench run`` in a subprocess (the installed CLI, as a user runs it) into directory d."""
    cmd = [sys.executable, "-m", "harness.cli", "run", "--robots", ",".join(ROBOTS), "--solvers", ",".join(SOLVERS),
           "--suites", ",".join(SUITES), "--n", str(N), "--seed", "0", "--workers", "1", "--out", str(d),
           "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return d


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A small real run: planar2 and panda, dls, reachable + near-singular + trajectory + two sim suites, n=3."""
    return real_run(tmp_path_factory.mktemp("run") / "run")


def digests(d) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.glob("*.csv"))}


@pytest.fixture(scope="module")
def plotted(run_dir):
    """`ikbench plot DIR` run once on the small run: (exit code, stdout, CSV digests before, after)."""
    before = digests(run_dir)
    cap = io.StringIO()
    import contextlib

    with contextlib.redirect_stdout(cap):
        rc = cli.main(["plot", str(run_dir)])
    return rc, cap.getvalue(), before, digests(run_dir)


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC
    with Image.open(io.BytesIO(data)) as im:
        im.verify()
    with Image.open(io.BytesIO(data)) as im:
        return im.size


def test_plot_writes_each_figure_as_a_png_of_the_expected_size(run_dir, plotted):
    """convergence, speed_success and singularity are valid PNGs whose pixel size follows the panel grid."""
    rc, out, _, _ = plotted
    assert rc == 0
    n_solvers = len(SOLVERS)
    grids = {  # file -> (rows, columns, legend entries)
        "convergence.png": (2, len(ROBOTS), n_solvers + 1),
        "speed_success.png": (len([s for s in SUITES if s in ("reachable", "near-singular", "trajectory")]),
                              len(ROBOTS), n_solvers),  # neither unreachable nor the sim suites
        "singularity.png": (2, len(ROBOTS), n_solvers),
    }
    for name, grid in grids.items():
        path = run_dir / name
        assert str(path) in out.splitlines()
        w_in, h_in = plots.figure_inches(*grid)
        assert png_size(path.read_bytes()) == (round(w_in * plots.DPI), round(h_in * plots.DPI)), name
    assert png_size((run_dir / "convergence.png").read_bytes())[0] == len(ROBOTS) * plots.PANEL_W * plots.DPI


def test_plot_writes_one_arm_gif_per_robot_with_every_trajectory_frame(run_dir, plotted):
    """arm_<robot>.gif is a GIF of WIDTH x HEIGHT frames, one per frame of the trajectory suite."""
    for robot in ROBOTS:
        data = (run_dir / f"arm_{robot}.gif").read_bytes()
        assert data[:6] in (b"GIF87a", b"GIF89a")
        frames = iio.imread(data, index=None, extension=".gif")
        assert frames.shape[1:3] == (animate.HEIGHT, animate.WIDTH)
        assert len(frames) == min(suites.n_solves("trajectory"), animate.MAX_FRAMES)
        assert frames.std(axis=0).max() > 0, "the arm does not move"


def test_plotting_never_changes_the_csvs(plotted):
    """The CSVs hash the same before and after `ikbench plot`."""
    _, _, before, after = plotted
    assert before and before == after


def test_html_report_is_one_self_contained_page_with_tables_and_figures(run_dir, plotted):
    """report.html embeds every figure as a data URI, loads nothing from elsewhere, and tabulates every suite."""
    before = digests(run_dir)
    path = html.write_html(run_dir, animate=False)
    assert path == run_dir / "report.html"
    text = path.read_text(encoding="utf-8")
    assert digests(run_dir) == before
    srcs = re.findall(r'src="([^"]*)"', text)
    assert srcs and all(s.startswith("data:image/") for s in srcs)
    assert not re.search(r'(href|src)="(https?:|//|file:)', text)
    pngs = [base64.b64decode(s.split(",", 1)[1]) for s in srcs if s.startswith("data:image/png;base64,")]
    assert len(pngs) == len(html.FIGURE_TEXT)
    for data in pngs:
        png_size(data)
    for suite in SUITES:
        assert f"<h3>{suite}</h3>" in text
    summary = pd.read_csv(run_dir / "summary.csv")
    for rec in summary.to_dict("records"):
        cell = html.fmt_success(rec["success_rate"], rec["success_ci_low"], rec["success_ci_high"])
        assert f"<td class=\"l\">{rec['robot']}</td><td class=\"l\">{rec['solver']}</td>" in text
        assert cell in text


def test_report_html_flag_writes_the_page_with_the_plotted_gifs(run_dir, plotted, capsys):
    """`ikbench report DIR --html` writes DIR/report.html, says where, and embeds the GIFs `plot` wrote."""
    (run_dir / "report.html").unlink(missing_ok=True)
    assert cli.main(["report", str(run_dir), "--html"]) == 0
    out = capsys.readouterr().out
    assert str(run_dir / "report.html") in out.splitlines()
    text = (run_dir / "report.html").read_text(encoding="utf-8")
    gifs = re.findall(r'src="data:image/gif;base64,([^"]*)"', text)
    written = [run_dir / f"arm_{r}.gif" for r in ROBOTS] + [p for p in [run_dir / "flip.gif"] if p.exists()]
    assert sorted(base64.b64decode(g) for g in gifs) == sorted(p.read_bytes() for p in written)


@pytest.mark.parametrize("command", [["plot"], ["report", "--html"]])
def test_bad_directory_exits_2_with_one_line_and_writes_nothing(run_dir, tmp_path, capsys, command):
    """A missing directory, a file, a directory without a run, a trials.csv lacking columns: exit 2, one line."""
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    empty = tmp_path / "empty"
    empty.mkdir()
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("run.json", "summary.csv"):
        shutil.copy(run_dir / name, broken / name)
    (broken / "trials.csv").write_text("robot,solver\npanda,dls\n")
    cases = {
        tmp_path / "nope": f"ikbench: error: not a run directory: {tmp_path / 'nope'} does not exist",
        a_file: f"ikbench: error: not a run directory: {a_file} is not a directory",
        empty: f"ikbench: error: not a run directory: {empty} has no run.json, trials.csv, summary.csv",
        broken: (f"ikbench: error: not a run directory: {broken} (trials.csv lacks column(s) "
                 f"{', '.join(c for c in rundir.TRIAL_COLUMNS if c not in ('robot', 'solver'))})"),
    }
    for d, message in cases.items():
        argv = [command[0], str(d), *command[1:]]
        listing = sorted(p.name for p in tmp_path.rglob("*"))
        assert cli.main(argv) == 2
        out, err = capsys.readouterr()
        assert err == message + "\n"
        assert sorted(p.name for p in tmp_path.rglob("*")) == listing


def test_convergence_curves_hold_a_finished_trial_at_its_last_error():
    """Median and quartiles per iteration, a trial that stopped early counted at its final error."""
    h = pd.DataFrame({
        "suite": ["reachable"] * 6, "trial": [0, 0, 0, 1, 2, 2], "iter": [0, 1, 2, 0, 0, 1],
        "pos_err": [1.0, 0.1, 0.01, 2.0, 4.0, 0.5],
    })
    cur = plots.convergence_curves(h, "pos_err")
    assert list(cur.index) == [0, 1, 2]
    # iteration 2: trial 0 at 0.01, trial 1 held at 2.0, trial 2 held at 0.5
    assert cur.loc[2, "median"] == pytest.approx(0.5)
    assert cur.loc[2, "q25"] == pytest.approx(np.quantile([0.01, 2.0, 0.5], 0.25))
    assert cur.loc[0, "median"] == pytest.approx(2.0)
    assert cur.loc[1, "q75"] == pytest.approx(np.quantile([0.1, 2.0, 0.5], 0.75))
    assert (cur["n"] == 3).all()


def test_a_run_without_histories_or_trajectory_skips_those_figures_and_says_why(run_dir, tmp_path, capsys):
    """No histories.csv and no frames.csv: convergence is skipped with the reason, the rest is drawn."""
    d = tmp_path / "lean"
    d.mkdir()
    for name in ("trials.csv", "summary.csv", "run.json"):
        shutil.copy(run_dir / name, d / name)
    assert cli.main(["plot", str(d), "--no-animation"]) == 0
    out = capsys.readouterr().out
    assert (f"skipped convergence.png: no histories.csv in '{d}'; the convergence figure needs the runner's "
            "histories") in out.splitlines()
    assert png_size((d / "speed_success.png").read_bytes())
    assert png_size((d / "singularity.png").read_bytes())  # from near-singular trials alone
    assert not list(d.glob("*.gif"))


def test_rendered_frame_shows_the_target_and_the_arm():
    """planar2 has no green geom: a target sphere off the arm shows as green pixels, and moving the arm
    changes the frame."""
    robot = robots.load("planar2")
    q = np.array([[0.3, 0.5], [1.3, -0.5]])
    p, R = robot.kinematics().fk(q[0])
    target = robots.Pose(p + np.array([0.0, 0.4, 0.0]), R)

    def green(img):
        r, g, b = (img[..., i].astype(int) for i in range(3))
        return int(((g > 100) & (g > r + 40) & (g > b + 40)).sum())

    a, b = animate.render_frames(robot, q, [target, target])
    assert a.shape == b.shape == (animate.HEIGHT, animate.WIDTH, 3)
    assert green(a) > 30 and green(b) > 30
    assert np.abs(a.astype(int) - b.astype(int)).sum(axis=2).astype(bool).sum() > 500


def test_the_animation_retracks_the_run_frame_by_frame(run_dir):
    """The animated trial, recomputed from the run's seed, has the errors frames.csv recorded for it, and
    it is a trial the run solved whenever the run solved any."""
    import solvers

    run = plots.load_run(run_dir)
    for name in ROBOTS:
        solver = animate.animation_solver(run, name)
        index = animate.animation_trial(run, name, solver)
        t = run.trials[(run.trials.robot == name) & (run.trials.solver == solver) & (run.trials.suite == "trajectory")]
        assert bool(t.set_index("trial").loc[index, "success"]) == bool(t["success"].any())
        robot = robots.load(name)
        trial = suites.trial("trajectory", robot, index, 0, "random", robot.collision_model())  # as the run drew it
        _, pe, re_ = animate.track_trajectory(robot, trial, solvers.make(solver), 1e-4, 1e-3, 200)
        f = run.frames[(run.frames.robot == name) & (run.frames.solver == solver) & (run.frames.trial == index)
                       & (run.frames.suite == "trajectory")]
        assert len(f) == len(pe) == suites.n_solves("trajectory")
        np.testing.assert_allclose(pe, f["pos_err"], rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(re_, f["rot_err"], rtol=1e-6, atol=1e-9)


def test_solvers_with_one_step_histories_are_named_not_drawn_as_curves():
    """A solver whose every history is start and end only (a peer iterating inside one call) is opaque."""
    rows = []
    for solver, lengths in (("pybullet", (2, 2, 1)), ("dls", (2, 7, 3))):
        for trial, n in enumerate(lengths):
            rows += [dict(robot="panda", solver=solver, suite="reachable", trial=trial, iter=i) for i in range(n)]
    assert plots.opaque_histories(pd.DataFrame(rows)) == ["pybullet"]


def test_plot_without_opengl_still_writes_the_figures_and_names_the_skipped_gifs(run_dir, tmp_path):
    """MUJOCO_GL=disable: exit 0, the PNGs are written, each GIF is reported skipped with the fix."""
    d = tmp_path / "run"
    shutil.copytree(run_dir, d, ignore=shutil.ignore_patterns("*.png", "*.gif", "*.html"))
    env = dict(os.environ, MUJOCO_GL="disable")
    proc = subprocess.run([sys.executable, "-m", "harness.cli", "plot", str(d)], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for name in plots.FIGURES:
        assert str(d / name) in lines
        png_size((d / name).read_bytes())
    for robot in ROBOTS:
        skipped = [x for x in lines if x.startswith(f"skipped arm_{robot}.gif: cannot render with MUJOCO_GL='disable'")]
        assert len(skipped) == 1 and skipped[0].endswith("set MUJOCO_GL=egl or osmesa")
    assert not list(d.glob("*.gif"))


def test_the_flip_animation_replays_the_worst_episode(tmp_path):
    """pinv through the UR5e wrist singularity flips; flip.gif replays that episode (a GIF of several frames)."""
    d = tmp_path / "flip"
    cmd = [sys.executable, "-m", "harness.cli", "run", "--robots", "ur5e", "--solvers", "pinv,dls", "--suites",
           "sim-singular", "--sim-n", "1", "--sim", "kinematic", "--workers", "1", "--out", str(d), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    run = plots.load_run(d)
    assert animate.worst_flip(run) == ("ur5e", "pinv", "sim-singular", 0)
    data = animate.flip_gif(run)
    assert data[:6] in (b"GIF87a", b"GIF89a")
    import imageio.v3 as iio

    assert len(iio.imread(data, index=None)) > 5
