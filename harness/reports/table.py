"""``ikbench report DIR``: a run's summary as a text table."""

from __future__ import annotations

from ..rundir.reader import RunDir
from ..task import suites
from .fmt import safe, text_table

REPORT_COLUMNS = (  # (header, summary column, kind)
    ("robot", "robot", "str"), ("solver", "solver", "str"), ("family", "family", "str"), ("suite", "suite", "str"),
    ("n", "n", "int"), ("success %", "success_rate", "pct"), ("95% CI", None, "ci"), ("pose ok %", "pose_ok_rate", "pct"),
    ("searches", "searches_median", "g"), ("iters", "iters_median", "int"),
    ("time ms", "time_median_s", "time"), ("p95 ms", "time_p95_s", "time"), ("fail ms", "time_fail_median_s", "time"),
    ("norm", "time_norm_median", "g"), ("pos err m", "pos_err_median", "g"), ("rot err rad", "rot_err_median", "g"),
    ("raw|dq| p95", "max_dq_raw_p95", "g"), ("limit viol.", "limit_violations", "int"),
    ("collide %", "collision_rate", "pct"),
)

SIM_REPORT_COLUMNS = (  # the sim suites' table: what an episode measured
    ("robot", "robot", "str"), ("solver", "solver", "str"), ("family", "family", "str"), ("suite", "suite", "str"),
    ("n", "n", "int"), ("success %", "success_rate", "pct"), ("95% CI", None, "ci"), ("steps", "steps_median", "int"),
    ("track err m", "track_err_max_median", "g"), ("p95", "track_err_max_p95", "g"),
    ("cmd err m", "track_err_cmd_max_median", "g"),
    ("demand/vmax", "qd_demand_peak_median", "g"), ("p95", "qd_demand_peak_p95", "g"),
    ("moved/vmax", "qd_peak_median", "g"), ("vel hits", "vel_limit_hits_median", "g"),
    ("flips", "flips_median", "g"), ("p95", "flips_p95", "g"), ("jerk", "jerk_rms_median", "g"),
    ("step us", "step_time_p50_s_median", "us"), ("p99 us", "step_time_p99_s_median", "us"),
    ("misses", "deadline_misses_median", "g"), ("unstable", "unstable", "int"),
)
SIM_LEGEND = ("sim suites: track err = the largest tracking error of an episode, of the arm as it moved (median, "
              "p95 over episodes), cmd err = of the commands sent (a kinematic replay; in dynamic mode the "
              "difference is the actuators'); demand/vmax = the largest joint speed the solver asked for, "
              "moved/vmax = the largest the arm moved at, as fractions of the joint's velocity limit; vel hits = "
              "control periods whose command was scaled into the limits; flips = events of a joint moving faster "
              "than 0.9 of its limit or a branch change; jerk = RMS rad/s^3; step = compute per control period "
              "(median, p99 within an episode); misses = periods whose solve took the whole period (median); "
              "unstable = episodes whose simulation became unstable")


def _cell(v, kind):
    if v in ("", None):
        return "-"
    x = float(v)
    if kind == "pct":
        return f"{100 * x:.1f}"
    if kind == "int":
        return f"{x:.0f}"
    if kind == "time":
        return f"{x * 1e3:.3g}"
    if kind == "us":
        return f"{x * 1e6:.3g}"
    return f"{x:.2g}"


def _rate(v) -> float:
    return -1.0 if v in ("", None) else float(v)


def format_summary(rows: list[dict], columns=REPORT_COLUMNS) -> str:
    """The summary table as text, sorted by robot, then success rate (highest first), solver, suite."""
    rows = sorted(rows, key=lambda r: (r["robot"], -_rate(r["success_rate"]), r["solver"], r["suite"]))
    body = []
    for r in rows:
        line = []
        for _, col, kind in columns:
            if kind == "ci":
                lo, hi = r["success_ci_low"], r["success_ci_high"]
                line.append("-" if "" in (lo, hi) or None in (lo, hi) else f"{100 * float(lo):.0f}-{100 * float(hi):.0f}")
            elif kind == "str":
                line.append(str(r[col]))
            else:
                line.append(_cell(r[col], kind))
        body.append(line)
    right = {i for i, (_, _, kind) in enumerate(columns) if kind != "str"}
    return text_table([h for h, _, _ in columns], body, right=right, rule=True)


def report(run_dir) -> str:
    """The text ``ikbench report DIR`` prints: a header line and the summary table."""
    d = RunDir.open(run_dir)
    meta = d.meta
    protocol = meta.protocol
    if protocol == "searches":
        protocol += f" ({meta.arg('searches', '?')} per target)"
    elif protocol == "time":
        protocol += f" ({meta.arg('budget_ms', '?')} ms per target)"
    run_suites = meta.arg("suites", [])
    sim_only = bool(run_suites) and isinstance(run_suites, list) and all(suites.is_sim(str(x)) for x in run_suites)
    n = "" if sim_only and meta.arg("sim_n") is not None else f"n {meta.arg('n', '?')}, "  # a sim-only run has episodes
    cap = (meta.data.get("protocol") or {}).get("max_iters_per_search", meta.arg("max_iters", "?"))
    head = (f"run {d.path}: seed {meta.arg('seed', '?')}, {n}start {meta.arg('start', '?')}, "
            f"tol_pos {meta.arg('tol_pos', '?')} m, tol_rot {meta.arg('tol_rot', '?')} rad, protocol {protocol}, "
            f"at most {cap} iterations a search, every solver from the same starts; "
            f"success = pose within tolerance and q inside the limits"
            f"{'' if meta.arg('allow_collisions', True) else ', free of collisions where the robot has a model'}; "
            f"times of the successes (fail ms: of the failures)")
    notes = [safe(f"skipped {s.get('solver')} on {s.get('robot')}: {s.get('reason')}") for s in meta.skipped]
    if meta.arg("sim_n") is not None:
        head += (f"; sim suites: {meta.arg('sim_n')} episodes, {meta.arg('sim', '?')} mode, "
                 f"{meta.arg('control_hz', 20):g} Hz, {'real time' if meta.arg('realtime', False) else 'no latency'}")
    head = safe(head)
    d.check_summary()  # every value a number, every row whole: RunError in one line if not
    rows = d.summary_dicts()
    point = [r for r in rows if not suites.is_sim(r["suite"])]
    sim = [r for r in rows if suites.is_sim(r["suite"])]
    parts = [head]
    if point:
        parts.append(format_summary(point))
    if sim:
        parts += [format_summary(sim, SIM_REPORT_COLUMNS), SIM_LEGEND]
    text = "\n".join(parts)
    if notes:
        text += "\n" + "\n".join(notes)
    return text
