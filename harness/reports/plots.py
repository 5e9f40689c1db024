"""Figures of a run: convergence, speed against success, singularity behaviour, and the arm itself.

``ikbench plot DIR`` calls :func:`plot_run`, which reads the CSVs that ``ikbench run`` wrote
into DIR and writes the figures beside them:

- ``convergence.png``: position and rotation error against iteration, the median and the
  interquartile band per solver, log scale, one panel per robot (from ``histories.csv``).
- ``speed_success.png``: median time per solve (log x) against success rate with its 95 %
  Wilson interval, one point per solver, one panel per robot and suite (from ``summary.csv``).
- ``collision_success.png``: beside it, the collision-free success rate (pose, limits and no collision)
  against the median time of the collision-free successes, per solver, one panel per robot (the point
  suites pooled, the unreachable one left out), each point joined to the solver's success without the
  collision part, so the drop is what collisions cost (from ``trials.csv``).
- ``singularity.png``: the largest joint step against manipulability per solver, along the
  trajectory suite (``frames.csv``) and the near-singular suite (``trials.csv``).
- ``sim_singular.png``: through each arm's first singular crossing (sim-singular episode 0), the
  largest joint speed each solver asked for and the one the arm moved at, against time, as
  fractions of the velocity limit (log y), with the manipulability along the way (from ``frames.csv``).
- ``sim_path.png``: the tracking error along the first episode of each path shape (sim-path).
- ``arm_<robot>.gif``: a MuJoCo rendering of one trajectory trial per robot, the target drawn
  as a sphere (see :mod:`harness.reports.animate`).
- ``flip.gif``: the sim episode with the most flips in the run, replayed and rendered.

Plotting only reads the CSVs; it never writes to them. matplotlib runs on its Agg backend, so
no display is needed.
"""

from __future__ import annotations

import io
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

import robots
from robots.errors import RunError

from ..rundir.io import write_bytes
from ..rundir.meta import RunMeta
from ..rundir.reader import RunDir, not_a_run
from ..task.suites import SUITES, n_solves

if TYPE_CHECKING:
    from matplotlib.figure import Figure

plt = None  # matplotlib.pyplot, imported on first use (see _pyplot): `ikbench list` need not pay for it

PLOTS_HINT = "pip install 'ikbench[plots]'"
LOG_FLOOR = 1e-12  # [m] or [rad]: errors below this (an exact 0) are drawn at this floor on log axes
DPI = 100
PANEL_W, PANEL_H = 4.2, 3.4  # [in] one panel
BAND_ALPHA = 0.12  # opacity of an interquartile band
ITER_LINEAR = 10  # iterations drawn on a linear scale before the log part of the x axis
CONVERGENCE_SUITE = "reachable"  # histories of this suite, when it is in the run
# suites where success per solve is not the point of the comparison (the sim suites' compute is per
# control period, in their own table and figures)
NO_SPEED_SUITES = ("unreachable", "sim-reach", "sim-path", "sim-singular")


def _pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed); imported once."""
    global plt
    if plt is None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot

        # A label's character without a glyph is drawn as a box; the warning would print the raw character.
        warnings.filterwarnings("ignore", message="Glyph .* missing from font", category=UserWarning)
        plt = matplotlib.pyplot
    return plt


def require_matplotlib() -> None:
    """Raise :class:`RunError` with the install hint when matplotlib or imageio is missing."""
    missing = []
    try:
        _pyplot()
    except ModuleNotFoundError:
        missing.append("matplotlib")
    try:
        import imageio  # noqa: F401
    except ModuleNotFoundError:
        missing.append("imageio")
    if missing:
        raise RunError(f"plotting needs {' and '.join(missing)}: {PLOTS_HINT}")


@dataclass
class RunData:
    """The tables of one run directory (``histories`` and ``frames`` may be None)."""

    dir: Path
    trials: pd.DataFrame
    summary: pd.DataFrame
    histories: pd.DataFrame | None = None
    frames: pd.DataFrame | None = None
    meta: RunMeta = field(default_factory=RunMeta)

    @property
    def robots(self) -> list[str]:
        """The robots of the run, in order of first appearance in summary.csv."""
        return list(dict.fromkeys(self.summary["robot"]))

    @property
    def solvers(self) -> list[str]:
        """Every solver of the run, sorted (the order of colours in every figure)."""
        return sorted(set(self.summary["solver"]))


def load_run(run_dir) -> RunData:
    """Read a run directory written by ``ikbench run`` (through :class:`harness.rundir.RunDir`).

    Raises:
        RunError: DIR is not a finished run, or one of its CSVs is unreadable or lacks a column.
    """
    d = RunDir.open(run_dir)
    d.check_summary()  # every value a number, every row whole: RunError in one line if not
    summary = d.summary()
    if summary.empty:
        raise not_a_run(d.path, "(summary.csv has no rows)")
    return RunData(d.path, d.trials(), summary, d.histories(), d.frames(), d.meta)


def ordered_suites(names) -> list[str]:
    """The suites among ``names`` in DESIGN.md's order (reachable, near-singular, unreachable,
    trajectory), any others after them."""
    names = list(dict.fromkeys(names))
    return [s for s in SUITES if s in names] + [s for s in names if s not in SUITES]


def solves_per_trial(suite: str) -> int:
    """Solves in one trial of ``suite`` (the frames of a trajectory; else 1)."""
    return n_solves(suite) if suite in SUITES else 1


def solver_colours(solvers: list[str]) -> dict[str, tuple]:
    """A fixed colour per solver (tab10, then tab20 beyond ten solvers), the same in every figure."""
    _pyplot()
    cmap = plt.get_cmap("tab10" if len(solvers) <= 10 else "tab20")
    return {s: cmap(i % cmap.N) for i, s in enumerate(solvers)}


def _position_only(robot: str, frame: pd.DataFrame | None = None) -> bool:
    """True for a position-only robot: a built-in planar arm, or rotation errors that are all 0."""
    if robot in robots.names():
        return bool(robots.load(robot).position_only)
    if frame is not None and "rot_err" in frame:
        r = frame["rot_err"].to_numpy(float)
        return bool(np.all(~np.isfinite(r) | (r == 0)))
    return False


def _tolerances(meta: RunMeta) -> tuple[float | None, float | None]:
    """tol_pos [m], tol_rot [rad] of the run (run.json's arguments), None when not recorded."""
    tp, tr = meta.arg("tol_pos"), meta.arg("tol_rot")
    return (None if tp is None else float(tp)), (None if tr is None else float(tr))


LEGEND_COLUMNS = 6
LEGEND_ROW_H = 0.28  # [in] one row of the legend under the panels


def _legend_height(n_legend: int) -> float:
    return 0.35 + LEGEND_ROW_H * math.ceil(max(n_legend, 1) / LEGEND_COLUMNS)


def figure_inches(nrows: int, ncols: int, n_legend: int) -> tuple[float, float]:
    """(width, height) [in] of a figure of nrows x ncols panels and a legend of n_legend entries.

    At ``DPI`` dots per inch this is the size of the PNG (figures are saved without cropping).
    """
    return max(PANEL_W * ncols, 6.4), PANEL_H * nrows + 0.6 + _legend_height(n_legend)


def _grid(nrows: int, ncols: int, n_legend: int, *, sharey="row"):
    """A figure of nrows x ncols panels with room under them for a legend of n_legend entries."""
    fig, axes = plt.subplots(nrows, ncols, figsize=figure_inches(nrows, ncols, n_legend),
                             squeeze=False, sharey=sharey, dpi=DPI)
    fig._ikbench_legend_h = _legend_height(n_legend)
    return fig, axes


def _legend(fig, colours: dict[str, tuple], used: list[str], extra=()):
    """One legend for the whole figure, under the panels; then lay the panels out above it."""
    handles = [plt.Line2D([], [], color=colours[s], marker="o", linestyle="-", label=s) for s in used]
    handles += list(extra)
    if handles:  # a figure whose panels are all empty has no legend
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), LEGEND_COLUMNS), frameon=False,
                   fontsize=9, bbox_to_anchor=(0.5, 0.0))
    fig.tight_layout(rect=(0, fig._ikbench_legend_h / fig.get_figheight(), 1, 1))


def _decade_ticks(axis) -> None:
    """Label a log axis at its decades only (minor labels crowd a short range)."""
    from matplotlib.ticker import LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10))
    axis.set_minor_formatter(NullFormatter())


def _log_limits(lo: float, hi: float) -> tuple[float, float]:
    """Log-axis limits around data in [lo, hi] (> 0) that reach the powers of ten on either side,
    so at least two decades are labelled however short the range."""
    return min(lo / 1.5, 10.0 ** math.floor(math.log10(lo))), max(hi * 1.5, 10.0 ** math.ceil(math.log10(hi)))


def _log_axis(ax, which: str, values) -> None:
    """Log scale on ``which`` ("x" or "y") spanning the positive finite ``values``, decades labelled."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    getattr(ax, f"set_{which}scale")("log")
    if v.size:
        getattr(ax, f"set_{which}lim")(*_log_limits(float(v.min()), float(v.max())))
    _decade_ticks(getattr(ax, f"{which}axis"))


def _suite_title(suites) -> str:
    return ", ".join(sorted(set(suites)))


def _empty(ax, text: str):
    """A panel with nothing to draw: the reason in its middle, no ticks."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.tick_params(axis="x", which="both", bottom=False, labelbottom=False)


# ------------------------------------------------------------------------------------------------
# convergence


def convergence_curves(h: pd.DataFrame, column: str) -> pd.DataFrame:
    """Median and interquartile range of ``column`` at each iteration, over the trials of ``h``.

    A trial that stopped before the longest one holds its last value (a converged solve stays at
    its final error), so every iteration is summarised over the same trials.

    Args:
        h: rows of histories.csv of one robot and solver (several trials and suites).
        column: ``pos_err`` [m] or ``rot_err`` [rad].

    Returns:
        DataFrame indexed by iteration with columns ``q25, median, q75`` and ``n`` (trials).
    """
    wide = h.pivot_table(index="iter", columns=["suite", "trial"], values=column, aggfunc="first")
    wide = wide.sort_index()
    wide = wide.reindex(range(int(wide.index.min()), int(wide.index.max()) + 1)).ffill()
    v = wide.to_numpy(float)
    q = np.nanquantile(v, [0.25, 0.5, 0.75], axis=1)
    return pd.DataFrame({"q25": q[0], "median": q[1], "q75": q[2], "n": v.shape[1]}, index=wide.index)


def _iteration_axis(ax, last: int) -> None:
    """x from iteration 0 to ``last``: linear up to ITER_LINEAR, logarithmic beyond (symlog), so
    both the first steps and a 200-iteration tail are visible; plain integer tick labels."""
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter

    last = max(last, 1)
    ax.set_xscale("symlog", linthresh=ITER_LINEAR, linscale=1.0)
    ax.set_xlim(0, last)
    ticks = [t for t in (0, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000) if t <= last]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_major_formatter(ScalarFormatter())


def opaque_histories(h: pd.DataFrame) -> list[str]:
    """Solvers whose every history is a single step (start and end only), sorted.

    A peer library that iterates inside one call (pybullet) reports its start and its result;
    drawn as a curve it would look like a one-iteration solve, so it is left out of the
    convergence figure and named instead.
    """
    rows = h.groupby(["solver", "robot", "suite", "trial"]).size().groupby(level="solver").max()
    return sorted(rows[rows <= 2].index)


def convergence_figure(run: RunData) -> Figure:
    """Position and rotation error against iteration: median line, IQR band, per solver, per robot."""
    h = run.histories
    if h is None or h.empty:
        raise RunError(f"no histories.csv in {str(run.dir)!r}; the convergence figure needs the runner's histories")
    suites = set(h["suite"])
    if CONVERGENCE_SUITE in suites:
        h = h[h["suite"] == CONVERGENCE_SUITE]
    flat = opaque_histories(h)
    h = h[~h["solver"].isin(flat)]
    if h.empty:
        raise RunError(f"no per-iteration histories in {str(run.dir)!r}: every solver's history is one step "
                       f"({', '.join(flat)})")
    robots_ = [r for r in run.robots if r in set(h["robot"])]
    colours = solver_colours(run.solvers)
    tol_pos, tol_rot = _tolerances(run.meta)
    fig, axes = _grid(2, len(robots_), len(set(h["solver"])) + 1)

    used = []
    for c, robot in enumerate(robots_):
        hr = h[h["robot"] == robot]
        pos_only = _position_only(robot, hr)
        for r, (column, unit, tol) in enumerate((("pos_err", "m", tol_pos), ("rot_err", "rad", tol_rot))):
            ax = axes[r, c]
            ax.set_yscale("log")
            ax.grid(True, which="major", alpha=0.3)
            if r == 0:
                ax.set_title(f"{robot}  ({_suite_title(hr['suite'])}, {hr.groupby(['suite', 'trial']).ngroups} trials)")
            ax.set_xlabel(f"iteration (linear to {ITER_LINEAR}, then log)")
            if c == 0:
                ax.set_ylabel(f"{'position' if r == 0 else 'rotation'} error [{unit}]")
            if r == 1 and pos_only:
                _empty(ax, "position-only robot:\nrotation not part of the task")
                continue
            for solver, g in hr.groupby("solver", sort=True):
                cur = convergence_curves(g, column).clip(lower=LOG_FLOOR)
                x = cur.index.to_numpy()
                # light bands: with many solvers they overlap, and the medians must stay readable
                ax.fill_between(x, cur["q25"], cur["q75"], color=colours[solver], alpha=BAND_ALPHA, linewidth=0)
                ax.plot(x, cur["median"], color=colours[solver], linewidth=1.8)
                if solver not in used:
                    used.append(solver)
            if tol is not None:
                ax.axhline(tol, color="0.2", linestyle="--", linewidth=0.9)
            _iteration_axis(ax, int(hr["iter"].max()))
    title = "Convergence: median and interquartile band of the error per iteration"
    if flat:
        title += f"\nnot shown, one opaque step without per-iteration history: {', '.join(flat)}"
    fig.suptitle(title, fontsize=12)
    extra = [plt.Line2D([], [], color="0.2", linestyle="--", label="tolerance")] if tol_pos is not None else []
    _legend(fig, colours, sorted(used), extra)
    return fig


# ------------------------------------------------------------------------------------------------
# speed against success


def speed_success_figure(run: RunData) -> Figure:
    """Median time per solve (log x) against success rate with its Wilson interval, per solver.

    One panel per robot (columns) and point suite (rows; the unreachable suite is left out, since
    success there is not expected, and the sim suites, timed per control period). A trajectory trial's time is divided by its number of frames,
    so every panel shows the time of one solve. The solvers towards the top left are the Pareto
    front.
    """
    s = run.summary
    suites = ([x for x in ordered_suites(s["suite"]) if x not in NO_SPEED_SUITES]
              or [x for x in ordered_suites(s["suite"]) if x == "unreachable"])
    if not suites:
        raise RunError(f"no point suites in {str(run.dir)!r}; the speed figure is of solves (the sim suites' compute "
                       "per control period is in their table)")
    robots_ = run.robots
    colours = solver_colours(run.solvers)
    fig, axes = _grid(len(suites), len(robots_), len(run.solvers), sharey=True)
    used = []
    for r, suite in enumerate(suites):
        for c, robot in enumerate(robots_):
            ax = axes[r, c]
            g = s[(s["suite"] == suite) & (s["robot"] == robot)].copy()
            per = solves_per_trial(suite)
            g["time_median_s"] = g["time_median_s"].astype(float) / per  # a trajectory trial is `per` solves
            ax.set_xscale("log")
            ax.set_ylim(-0.04, 1.04)
            ax.grid(True, which="both", alpha=0.3)
            ax.set_title(f"{robot} — {suite}")
            ax.set_xlabel("median time per solve [s]" if per == 1 else f"median time per frame [s] (trial / {per})")
            if c == 0:
                ax.set_ylabel("success rate (95 % Wilson interval)")
            g = g[np.isfinite(g["time_median_s"].to_numpy(float)) & (g["time_median_s"] > 0)]
            if g.empty:
                _empty(ax, "no timed solves")
                continue
            for row in g.itertuples(index=False):
                rate = float(row.success_rate)
                lo, hi = float(row.success_ci_low), float(row.success_ci_high)
                ax.errorbar([row.time_median_s], [rate], yerr=[[max(rate - lo, 0)], [max(hi - rate, 0)]],
                            fmt="o", color=colours[row.solver], markersize=6, capsize=3, elinewidth=1.2)
                ax.annotate(row.solver, (row.time_median_s, rate), textcoords="offset points", xytext=(5, 4),
                            fontsize=7, color=colours[row.solver])
                if row.solver not in used:
                    used.append(row.solver)
            _log_axis(ax, "x", g["time_median_s"])
    if not used:
        plt.close(fig)
        raise RunError("no group has a timed solve (every trial was an error without a time)")
    n = int(s["n"].max())
    fig.suptitle(f"Speed against success (up to {n} trials per point; top left is best)", fontsize=12)
    _legend(fig, colours, sorted(used))
    return fig


def collision_success_figure(run: RunData) -> Figure:
    """Collision-free success against time per solver, one panel per robot (see the module docstring).

    Collision-free: the trial succeeded with ``collision_ok`` not 0 (its answer free of collisions; a robot
    without a collision model counts its successes); with the run's ``--allow-collisions`` a success in
    collision is not one here. The hollow marker is the success without the collision part (pose and
    limits: ``pose_ok`` and no limit violation), the solid one the collision-free success with its Wilson
    interval, at the median time of those successes.
    """
    from ..rundir.stats import wilson

    t = run.trials
    t = t[~t["suite"].isin(NO_SPEED_SUITES) & (t["suite"] != "trajectory")]
    if t.empty or "collision_ok" not in t:
        raise RunError(f"no point suites in {str(run.dir)!r}; the collision figure is of solves")
    t = t.copy()
    for c in ("success", "pose_ok", "collision_ok", "limit_violation", "time_s"):
        t[c] = pd.to_numeric(t[c], errors="coerce")
    if t["collision_ok"].notna().sum() == 0:
        raise RunError(f"no robot of {str(run.dir)!r} has a collision model")
    within = t["limit_violation"].fillna(np.inf) <= 1e-9
    t["plain"] = (t["pose_ok"] == 1) & within  # the success rule without its collision part
    t["free"] = t["plain"] & (t["collision_ok"] != 0)
    robots_ = [r for r in run.robots if r in set(t["robot"])]
    colours = solver_colours(run.solvers)
    fig, axes = _grid(1, len(robots_), len(run.solvers), sharey=True)
    used = []
    for c, robot in enumerate(robots_):
        ax = axes[0, c]
        ax.set_xscale("log")
        ax.set_ylim(-0.04, 1.04)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(f"{robot} — {', '.join(x for x in ordered_suites(t[t['robot'] == robot]['suite']))}", fontsize=9)
        ax.set_xlabel("median time of a collision-free success [s]")
        if c == 0:
            ax.set_ylabel("collision-free success rate (95 % Wilson interval)")
        times = []
        for solver, g in t[t["robot"] == robot].groupby("solver", sort=True):
            n, k, k0 = len(g), int(g["free"].sum()), int(g["plain"].sum())
            tm = g.loc[g["free"], "time_s"].median() if k else math.nan
            if not (math.isfinite(tm) and tm > 0):
                continue
            lo, hi = wilson(k, n)
            col = colours[solver]
            ax.plot([tm, tm], [k0 / n, k / n], color=col, alpha=0.5, linewidth=1)
            ax.plot([tm], [k0 / n], marker="o", markerfacecolor="none", color=col, markersize=6)
            ax.errorbar([tm], [k / n], yerr=[[max(k / n - lo, 0.0)], [max(hi - k / n, 0.0)]], fmt="o", color=col,
                        markersize=6,
                        capsize=3, elinewidth=1.2)
            ax.annotate(solver, (tm, k / n), textcoords="offset points", xytext=(5, -9), fontsize=7, color=col)
            times.append(tm)
            if solver not in used:
                used.append(solver)
        if not times:
            _empty(ax, "no collision-free success")
            continue
        _log_axis(ax, "x", pd.Series(times))
    fig.suptitle("Collision-free success against time (hollow: success ignoring collisions; top left is best)",
                 fontsize=12)
    _legend(fig, colours, sorted(used))
    return fig


# ------------------------------------------------------------------------------------------------
# singularity behaviour


def singularity_figure(run: RunData) -> Figure:
    """The largest joint step against manipulability per solver, log-log, one panel per robot.

    Top row: every frame of the trajectory suite after the first (frames.csv: the joint step
    |q_k - q_(k-1)| from the previous frame's solution against the manipulability at the frame's
    solution). Bottom row: every near-singular trial
    (trials.csv: max_dq_raw, the largest step the method asked for before any step cap, against
    min_manipulability along its iterates; max_dq_norm, the capped step, where a method does not
    expose its raw steps). Undamped methods show as points far up on the left; damped ones stay low.
    """
    rows = []
    if run.frames is not None and not run.frames.empty and (run.frames["suite"] == "trajectory").any():
        f = run.frames[(run.frames["suite"] == "trajectory") & (run.frames["frame"] > 0)]  # frame 0: the start's jump
        rows.append(("trajectory (every frame)", f, "manipulability", "dq_norm"))
    t = run.trials
    t = t[t["suite"] == "near-singular"].copy()
    if not t.empty:
        raw = pd.to_numeric(t["max_dq_raw"], errors="coerce") if "max_dq_raw" in t else np.nan
        t["dq_asked"] = np.where(np.isfinite(raw), raw, pd.to_numeric(t["max_dq_norm"], errors="coerce"))
        rows.append(("near-singular (every trial)", t, "min_manipulability", "dq_asked"))
    if not rows:
        raise RunError(f"neither frames.csv nor near-singular trials in {str(run.dir)!r}; "
                       "the singularity figure needs the trajectory or near-singular suite")
    robots_ = [r for r in run.robots if any(r in set(df["robot"]) for _, df, _, _ in rows)]
    colours = solver_colours(run.solvers)
    fig, axes = _grid(len(rows), len(robots_), len(run.solvers), sharey=False)
    used = []
    for r, (label, df, xcol, ycol) in enumerate(rows):
        for c, robot in enumerate(robots_):
            ax = axes[r, c]
            ax.set_title(f"{robot} — {label}", fontsize=10)
            ax.set_xlabel(f"{'min. ' if xcol.startswith('min') else ''}manipulability √det(J Jᵀ)")
            if c == 0:
                ax.set_ylabel("largest joint step asked for |Δq| [rad]" if ycol == "dq_asked"
                              else "joint step |Δq| [rad]")
            ax.grid(True, which="major", alpha=0.3)
            g = df[df["robot"] == robot]
            x = g[xcol].to_numpy(float)
            y = g[ycol].to_numpy(float)
            ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
            if not ok.any():
                _empty(ax, "no data")
                continue
            _log_axis(ax, "x", x[ok])
            _log_axis(ax, "y", y[ok])
            for solver, gs in g[ok].groupby("solver", sort=True):
                ax.scatter(gs[xcol].to_numpy(float), gs[ycol].to_numpy(float),
                           s=10 if label.startswith("trajectory") else 18, alpha=0.6,
                           color=colours[solver], edgecolors="none")
                if solver not in used:
                    used.append(solver)
            zero = int((np.isfinite(y) & (y == 0)).sum())
            if zero:  # a log axis has no 0: say how many points it cannot show
                ax.text(0.98, 0.02, f"{zero} with |Δq| = 0 not shown", ha="right", va="bottom",
                        transform=ax.transAxes, fontsize=8, color="0.35")
    fig.suptitle("Singularity behaviour: joint step against manipulability", fontsize=12)
    _legend(fig, colours, sorted(used))
    return fig


# ------------------------------------------------------------------------------------------------
# simulation suites


def _sim_frames(run: RunData, suite: str) -> pd.DataFrame:
    f = run.frames
    if f is None or f.empty or not (f["suite"] == suite).any():
        raise RunError(f"no {suite} episodes in frames.csv of {str(run.dir)!r}; the figure needs the {suite} suite")
    f = f[f["suite"] == suite].copy()
    for c in ("t_s", "qd_demand", "qd", "manipulability", "pos_err"):
        f[c] = pd.to_numeric(f[c], errors="coerce")
    return f


SIM_SPEED_FLOOR = 1e-3  # joint speeds below this fraction of the limit are drawn at it


def _time_panel(ax, title: str, ylabel: str | None):
    """A panel of a quantity against simulated time: its title, axis labels and grid."""
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("time [s]")
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)
    return ax


def sim_singular_figure(run: RunData) -> Figure:
    """Joint speed asked for (left) and moved at (right) against time through the first singular
    crossing of each robot, per solver, log y, with the velocity limit at 1 and the manipulability
    (grey, right axis) along the episode."""
    f = _sim_frames(run, "sim-singular")
    f = f[f["trial"] == 0]
    robots_ = [r for r in run.robots if r in set(f["robot"])]
    colours = solver_colours(run.solvers)
    fig, axes = _grid(len(robots_), 2, len(run.solvers), sharey="row")
    used = []
    kinds = _trial_kinds(run, "sim-singular")
    for r, robot in enumerate(robots_):
        g = f[f["robot"] == robot]
        vals = np.concatenate([g["qd_demand"].to_numpy(float), g["qd"].to_numpy(float)])
        for c, (col, what) in enumerate((("qd_demand", "asked for"), ("qd", "moved at"))):
            ax = _time_panel(axes[r, c], f"{robot}, {kinds.get(robot, 'crossing')} crossing: speed {what}",
                             "largest |q̇ⱼ| / q̇ⱼ,max" if c == 0 else None)
            shown = vals[np.isfinite(vals) & (vals >= SIM_SPEED_FLOOR)]
            _log_axis(ax, "y", np.append(shown, [1.0, SIM_SPEED_FLOOR]))
            ax.axhline(1.0, color="k", lw=0.8, ls="--")
            for solver, gs in g.groupby("solver", sort=True):
                y = np.maximum(gs[col].to_numpy(float), SIM_SPEED_FLOOR)
                ax.plot(gs["t_s"].to_numpy(float), y, color=colours[solver], lw=1.2, alpha=0.85)
                if solver not in used:
                    used.append(solver)
            tw = ax.twinx()
            m = g.groupby("t_s")["manipulability"].median()
            tw.plot(m.index.to_numpy(float), m.to_numpy(float), color="0.55", lw=2.0, alpha=0.5)  # median over solvers
            tw.set_yscale("log")
            if c == 1:
                tw.set_ylabel("manipulability (grey)", color="0.4")
            else:
                tw.tick_params(axis="y", labelright=False)
    fig.suptitle("Through a singularity: joint speed asked for and moved at (dashed: the velocity limit)", fontsize=12)
    extra = [plt.Line2D([], [], color="0.55", lw=2.0, alpha=0.5, label="manipulability (median over solvers)")]
    _legend(fig, colours, sorted(used), extra)
    return fig


def _trial_kinds(run: RunData, suite: str) -> dict[str, str]:
    """robot -> what episode 0 of ``suite`` is (the crossing's or shape's name), from the run's own trials."""
    out = {}
    for robot in run.robots:
        try:
            from ..task import suites as _suites
            from .animate import run_robot

            r = run_robot(run, robot)
            out[robot] = _suites.trial(suite, r, 0, int(run.meta.arg("seed", 0))).kind
        except Exception:  # noqa: BLE001 (a title without the name)
            pass
    return out


def sim_path_figure(run: RunData) -> Figure:
    """Tracking error against time along the first episode of each path shape, per solver, log y."""
    f = _sim_frames(run, "sim-path")
    trials = sorted(set(f["trial"]))[:4]
    robots_ = [r for r in run.robots if r in set(f["robot"])]
    colours = solver_colours(run.solvers)
    fig, axes = _grid(len(robots_), len(trials), len(run.solvers), sharey="row")
    used = []
    from ..task.paths import PATH_SHAPES, TRACK_BAND

    for r, robot in enumerate(robots_):
        g = f[f["robot"] == robot]
        for c, t in enumerate(trials):
            ax = _time_panel(axes[r, c], f"{robot}, {PATH_SHAPES[int(t) % len(PATH_SHAPES)]} (episode {t})",
                             "tracking error [m]" if c == 0 else None)
            gt = g[g["trial"] == t]
            _log_axis(ax, "y", np.append(gt["pos_err"].to_numpy(float), TRACK_BAND[0]))
            ax.axhline(TRACK_BAND[0], color="k", lw=0.8, ls="--")
            for solver, gs in gt.groupby("solver", sort=True):
                ax.plot(gs["t_s"].to_numpy(float), np.maximum(gs["pos_err"].to_numpy(float), LOG_FLOOR),
                        color=colours[solver], lw=1.2, alpha=0.85)
                if solver not in used:
                    used.append(solver)
    fig.suptitle("Path tracking in closed loop: position error along each path (dashed: the tracking band)",
                 fontsize=12)
    _legend(fig, colours, sorted(used))
    return fig


# ------------------------------------------------------------------------------------------------
# writing


FIGURES = {
    "convergence.png": convergence_figure,
    "speed_success.png": speed_success_figure,
    "collision_success.png": collision_success_figure,
    "singularity.png": singularity_figure,
    "sim_singular.png": sim_singular_figure,
    "sim_path.png": sim_path_figure,
}


def figure_png(fig: "Figure") -> bytes:
    """The figure as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=DPI)
    finally:
        plt.close(fig)
    return buf.getvalue()


@dataclass
class PlotOutput:
    """What :func:`render_run` made: file name -> bytes, and file name -> why it was skipped."""

    files: dict[str, bytes] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)


def gif_name(robot: str) -> str:
    """``arm_<robot>.gif``, the robot's label made a file name (``franka_panda/panda:hand`` ->
    ``arm_franka_panda-panda-hand.gif``)."""
    return "arm_" + re.sub(r"[^A-Za-z0-9_.+-]", "-", robot) + ".gif"


def render_run(run: RunData, *, animate: bool = True, reuse_gifs: bool = False) -> PlotOutput:
    """Render every figure of a run in memory.

    A figure whose input the run lacks (no histories, no trajectory suite) is skipped with the
    reason; the rest are still made. With ``reuse_gifs``, an ``arm_<robot>.gif`` or ``flip.gif``
    already in the run directory and not older than its trials.csv is taken as it is (rendering
    is the slow part).
    """
    out = PlotOutput()
    for name, make in FIGURES.items():
        try:
            out.files[name] = figure_png(make(run))
        except RunError as e:
            out.skipped[name] = str(e)
    if animate:
        from . import animate as anim  # MuJoCo's renderer and imageio: only when animating

        for robot in run.robots:
            name = gif_name(robot)
            old = run.dir / name
            if reuse_gifs and old.is_file() and old.stat().st_mtime >= (run.dir / "trials.csv").stat().st_mtime:
                out.files[name] = old.read_bytes()
                continue
            try:
                out.files[name] = anim.arm_gif(run, robot)
            except RunError as e:
                out.skipped[name] = str(e)
        old = run.dir / "flip.gif"
        if reuse_gifs and old.is_file() and old.stat().st_mtime >= (run.dir / "trials.csv").stat().st_mtime:
            out.files["flip.gif"] = old.read_bytes()
        else:
            try:
                out.files["flip.gif"] = anim.flip_gif(run)
            except RunError as e:
                out.skipped["flip.gif"] = str(e)
    return out


def plot_run(run_dir, *, animate: bool = True) -> PlotOutput:
    """Write the figures of a run beside its CSVs. Returns what was written and what was skipped.

    Raises:
        RunError: the directory is not a readable run directory, or matplotlib is missing.
    """
    require_matplotlib()
    run = load_run(run_dir)
    out = render_run(run, animate=animate)
    for name, data in out.files.items():
        write_file(run.dir / name, data)
    return out


def write_file(path: Path, data: bytes) -> None:
    """Write a figure or page atomically (never a 0-byte or half file); RunError in one line on failure."""
    try:
        write_bytes(path, data)
    except OSError as e:
        raise RunError(f"cannot write {path}: {e.strerror or e}") from None
