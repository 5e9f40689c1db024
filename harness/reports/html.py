"""``ikbench report DIR --html``: one self-contained HTML page of a run.

The page holds the run's settings (run.json), one summary table per suite (summary.csv) and
every figure of :mod:`harness.reports.plots`, embedded as base64 data URIs, so the single file can be
mailed, attached to a CI job or opened offline. It is written to ``DIR/report.html``.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

from ..task.suites import is_sim
from . import plots
from .fmt import time_text, to_float

PAGE = "report.html"
FIGURE_TEXT = {
    "convergence.png": ("Convergence", "Position and rotation error against iteration: the median (line) and "
                        "interquartile band (shade) per solver, from the runner's per-iteration histories."),
    "speed_success.png": ("Speed against success", "Median time per solve against success rate with its 95 % "
                          "Wilson interval, one point per solver. Top left is the Pareto front."),
    "singularity.png": ("Singularity behaviour", "The largest joint step against manipulability: every frame "
                        "of the trajectory suite and every near-singular trial. Undamped methods spike at "
                        "low manipulability; damped ones stay bounded."),
    "sim_singular.png": ("Through a singularity (simulation)", "The largest joint speed each solver asked for "
                         "(left) and the arm moved at (right), as fractions of the velocity limit, against time in "
                         "the first sim-singular episode of each arm, with the manipulability in grey. Undamped "
                         "methods ask for far more than the limit near the singularity and are rate-limited."),
    "sim_path.png": ("Path tracking (simulation)", "The position error along the first episode of each path "
                     "shape, per solver, in closed loop; dashed: the tracking band that decides success."),
}
CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.88em; margin: 0.6em 0 1.2em; }
th, td { padding: 0.25em 0.7em; border-bottom: 1px solid #eee; text-align: right; white-space: nowrap; }
th { background: #f4f4f4; position: sticky; top: 0; } td.l, th.l { text-align: left; }
tr:hover td { background: #fafafa; } .bad { color: #b00; } .good { color: #070; }
img { max-width: 100%; border: 1px solid #eee; } figure { margin: 1em 0 2em; }
figcaption { color: #555; font-size: 0.9em; margin-top: 0.3em; } .note { color: #777; font-size: 0.9em; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; font-size: 0.9em; }
dt { font-weight: 600; } dd { margin: 0; font-family: ui-monospace, monospace; word-break: break-all; }
"""


def fmt_time(s) -> str:
    """A time [s] with a readable unit: "850 ns", "12.3 µs", "4.56 ms", "1.23 s"; "" when missing."""
    return time_text(s, sep=" ", micro="µs", missing="")


def fmt_sci(x) -> str:
    v = to_float(x)
    return "" if not math.isfinite(v) else f"{v:.2e}"


def fmt_plain(x) -> str:
    v = to_float(x)
    if not math.isfinite(v):
        return ""
    return f"{int(v)}" if v == int(v) else f"{v:.3g}"


def fmt_success(rate, lo, hi) -> str:
    r, a, b = to_float(rate), to_float(lo), to_float(hi)
    if not math.isfinite(r):
        return ""
    return f"{100 * r:.1f} % [{100 * a:.1f}, {100 * b:.1f}]"


COLUMNS = (  # header, summary.csv column(s), formatter
    ("robot", ("robot",), str),
    ("solver", ("solver",), str),
    ("n", ("n",), fmt_plain),
    ("success (95 % CI)", ("success_rate", "success_ci_low", "success_ci_high"), fmt_success),
    ("pose only", ("pose_ok_rate",), lambda x: "" if not math.isfinite(to_float(x)) else f"{100 * to_float(x):.1f} %"),
    ("searches (median)", ("searches_median",), fmt_plain),
    ("iterations (median)", ("iters_median",), fmt_plain),
    ("time median", ("time_median_s",), fmt_time),
    ("time p95", ("time_p95_s",), fmt_time),
    ("time of failures (median)", ("time_fail_median_s",), fmt_time),
    ("time norm. (median)", ("time_norm_median",), fmt_plain),
    ("pos. error median [m]", ("pos_err_median",), fmt_sci),
    ("pos. error p99 [m]", ("pos_err_p99",), fmt_sci),
    ("excess over the reach [m]", ("pos_err_excess_median",), fmt_sci),
    ("rot. error median [rad]", ("rot_err_median",), fmt_sci),
    ("|Δq| p95 [rad]", ("max_dq_norm_p95",), fmt_sci),
    ("raw |Δq| p95 [rad]", ("max_dq_raw_p95",), fmt_sci),
    ("limit violations", ("limit_violations",), fmt_plain),
)
SIM_COLUMNS = (  # the sim suites' tables
    ("robot", ("robot",), str),
    ("solver", ("solver",), str),
    ("n", ("n",), fmt_plain),
    ("success (95 % CI)", ("success_rate", "success_ci_low", "success_ci_high"), fmt_success),
    ("periods (median)", ("steps_median",), fmt_plain),
    ("tracking error max [m] (median)", ("track_err_max_median",), fmt_sci),
    ("tracking error max [m] (p95)", ("track_err_max_p95",), fmt_sci),
    ("tracking error RMS [m] (median)", ("track_err_rms_median",), fmt_sci),
    ("commands' tracking error max [m] (median)", ("track_err_cmd_max_median",), fmt_sci),
    ("speed asked / limit (median)", ("qd_demand_peak_median",), fmt_sci),
    ("speed asked / limit (p95)", ("qd_demand_peak_p95",), fmt_sci),
    ("speed moved / limit (median)", ("qd_peak_median",), fmt_sci),
    ("velocity-limit hits (median)", ("vel_limit_hits_median",), fmt_plain),
    ("flips (median)", ("flips_median",), fmt_plain),
    ("flips (p95)", ("flips_p95",), fmt_plain),
    ("jerk RMS [rad/s³] (median)", ("jerk_rms_median",), fmt_sci),
    ("compute per period (median)", ("step_time_p50_s_median",), fmt_time),
    ("compute per period p99 (median)", ("step_time_p99_s_median",), fmt_time),
    ("deadline misses (median)", ("deadline_misses_median",), fmt_plain),
    ("unstable episodes", ("unstable",), fmt_plain),
)


def summary_tables(summary) -> str:
    """One HTML table per suite, rows robot x solver in the order of summary.csv."""
    out = []
    for suite in plots.ordered_suites(summary["suite"]):
        g = summary[summary["suite"] == suite]
        cols = [c for c in (SIM_COLUMNS if is_sim(str(suite)) else COLUMNS) if all(k in g.columns for k in c[1])]
        head = "".join(f'<th class="{"l" if i < 2 else ""}">{html.escape(h)}</th>' for i, (h, _, _) in enumerate(cols))
        rows = []
        for rec in g.to_dict("records"):
            cells = []
            for i, (_, keys, f) in enumerate(cols):
                text = f(*(rec[k] for k in keys))
                cls = ["l"] if i < 2 else []
                if keys[0] == "success_rate" and math.isfinite(to_float(rec[keys[0]])) and suite != "unreachable":
                    cls.append("good" if to_float(rec[keys[0]]) >= 0.95 else "bad" if to_float(rec[keys[0]]) < 0.5 else "")
                cells.append(f'<td class="{" ".join(c for c in cls if c)}">{html.escape(text)}</td>')
            rows.append("<tr>" + "".join(cells) + "</tr>")
        out.append(f"<h3>{html.escape(str(suite))}</h3>\n<table><thead><tr>{head}</tr></thead>\n<tbody>\n"
                   + "\n".join(rows) + "\n</tbody></table>")
    return "\n".join(out)


def _meta_list(meta: dict) -> str:
    if not meta:
        return '<p class="note">no run.json in this directory</p>'
    items = []
    for k, v in meta.items():
        text = v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)
        items.append(f"<dt>{html.escape(str(k))}</dt><dd>{html.escape(text)}</dd>")
    return "<dl>" + "".join(items) + "</dl>"


def data_uri(data: bytes, mime: str) -> str:
    """``data:<mime>;base64,...`` for embedding a file in the page."""
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def page(run: plots.RunData, figures: plots.PlotOutput) -> str:
    """The HTML page of a run, figures embedded."""
    title = f"ikbench report: {run.dir.name}"
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f'<p class="note">{len(run.trials)} trials; robots {html.escape(", ".join(run.robots))}; '
             f'solvers {html.escape(", ".join(run.solvers))}; suites '
             f'{html.escape(", ".join(dict.fromkeys(run.summary["suite"])))}</p>',
             "<h2>Summary</h2>", summary_tables(run.summary), "<h2>Figures</h2>"]
    for name, (head, caption) in FIGURE_TEXT.items():
        if name in figures.files:
            parts.append(f'<figure><h3>{html.escape(head)}</h3><img alt="{html.escape(head)}" '
                         f'src="{data_uri(figures.files[name], "image/png")}"><figcaption>{html.escape(caption)}'
                         "</figcaption></figure>")
        elif name in figures.skipped:
            parts.append(f'<h3>{html.escape(head)}</h3><p class="note">not drawn: {html.escape(figures.skipped[name])}</p>')
    gifs = sorted(n for n in figures.files if n.endswith(".gif") and n.startswith("arm_"))
    if "flip.gif" in figures.files:
        parts.append('<h3>The worst flip</h3><figure><img alt="the sim episode with the most flips" '
                     f'src="{data_uri(figures.files["flip.gif"], "image/gif")}"><figcaption>The sim episode with '
                     "the most flips in the run, replayed with its seed, mode and solver.</figcaption></figure>")
    if gifs:
        parts.append("<h3>The arm</h3>")
        for name in gifs:
            robot = name[len("arm_"):-len(".gif")]
            parts.append(f'<figure><img alt="{html.escape(robot)} tracking a trajectory" '
                         f'src="{data_uri(figures.files[name], "image/gif")}"><figcaption>{html.escape(robot)}: one '
                         "trajectory trial, recomputed from the run's seed; the target is the green sphere, the "
                         "end effector's trail red.</figcaption></figure>")
    for name, why in figures.skipped.items():
        if name.endswith(".gif"):
            parts.append(f'<p class="note">{html.escape(name)} not drawn: {html.escape(why)}</p>')
    parts += ["<h2>Run</h2>", _meta_list(run.meta.data), "</body></html>\n"]
    return "\n".join(parts)


def write_html(run_dir, *, animate: bool = True) -> Path:
    """Write ``DIR/report.html`` and return its path.

    The PNG figures are drawn afresh; the arm GIFs that ``ikbench plot`` already wrote into DIR
    are embedded as they are, and rendered only where missing.

    Raises:
        RunError: DIR is not a readable run directory, or matplotlib is missing (nothing written).
    """
    plots.require_matplotlib()
    run = plots.load_run(run_dir)
    text = page(run, plots.render_run(run, animate=animate, reuse_gifs=True))
    path = run.dir / PAGE
    plots.write_file(path, text.encode("utf-8"))
    return path
