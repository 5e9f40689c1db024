"""What the cells of a run's CSV files may hold: one declaration per column, and the check of a whole row.

The columns are named once, in :mod:`harness.rundir.schema`; here each gets a :class:`Cell` saying
what its cells may hold (an integer, a number, 1/0, text, a vector of numbers; the range; whether it
may be empty, or be NaN or infinite). A column of the schema without a declaration here is an
error at import, so a new column is checked from the moment it is declared, and never unchecked.

:func:`trial_row_problem` checks a trials.csv row as a whole: every cell by its declaration, then
what the cells say together (:data:`TRIAL_RULES`): a success is a pose within tolerance (inside the
tracking band on a timed path), q inside the limits and no error text; a sim episode's status is one
of its suite's, and so on. The journal drops a row that fails (its trial runs again on resume), so
nothing self-contradictory reaches trials.csv or summary.csv. :func:`summary_row_problem` does the
same for a summary.csv row (what ``report``, ``plot`` and the HTML page read).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import solvers

from ..task import suites
from ..task.paths import TRACK_BAND
from .schema import FRAME_COLUMNS, HISTORY_COLUMNS, LIMIT_TOL, SIM_COLUMNS, SUMMARY_COLUMNS, TRIAL_COLUMNS

KINDS = ("int", "float", "bool", "text", "floats", "choice")
_INT = re.compile(r"-?[0-9]+")
ROT_MAX = math.pi + 1e-9  # [rad] the largest rotation error (an angle of R_target R^T)


class CellError(ValueError):
    """A cell that does not hold what its column's declaration says (the message names it)."""


@dataclass(frozen=True)
class Cell:
    """What the cells of one column may hold.

    Attributes:
        kind: "int", "float", "bool" (1/0), "text", "floats" (numbers separated by spaces: a vector
            such as a configuration) or "choice" (one of ``choices``).
        lo, hi: the closed range of a number (of every number of a vector).
        empty: the cell may be empty (a value that does not exist).
        nonfinite: a number may be NaN or infinite (a diagnostic of a diverging solve).
        choices: the values of a "choice" cell.
        size: the numbers of a "floats" cell (None: any number of them, at least one).
        per: the numbers of a "floats" cell are a multiple of it (a pose per frame of a path).
        sim: the sim suites' column: empty on the other suites.
    """

    kind: str
    lo: float = -math.inf
    hi: float = math.inf
    empty: bool = True
    nonfinite: bool = False
    choices: tuple[str, ...] = ()
    size: int | None = None
    per: int | None = None
    sim: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} is not one of {', '.join(KINDS)}")

    def parse(self, column: str, text: str):
        """The value of ``text`` (None for an empty cell).

        Raises:
            CellError: the cell is not what the declaration says, naming the column and the value.
        """
        if text == "":
            if not self.empty:
                raise CellError(f"{column} is empty")
            return None
        k = self.kind
        if k == "text":
            return text
        if k == "bool":
            if text not in ("0", "1"):
                raise CellError(f"{column}={text!r} is not 0 or 1")
            return text == "1"
        if k == "choice":
            if text not in self.choices:
                raise CellError(f"{column}={text!r} is not one of {', '.join(self.choices)}")
            return text
        if k == "int":
            if not _INT.fullmatch(text):
                raise CellError(f"{column}={text!r} is not an integer")
            return self._ranged(column, text, int(text))
        if k == "float":
            return self._number(column, text)
        values = text.split(" ")
        if self.size is not None and len(values) != self.size:
            raise CellError(f"{column}={text[:60]!r} has {len(values)} numbers, expected {self.size}")
        if self.per is not None and len(values) % self.per:
            raise CellError(f"{column}={text[:60]!r} has {len(values)} numbers, not a multiple of {self.per}")
        return tuple(self._number(column, v) for v in values)

    def _number(self, column: str, text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise CellError(f"{column}={text!r} is not a number") from None
        if not math.isfinite(v):
            if not self.nonfinite:
                raise CellError(f"{column}={text!r} is not a finite number")
            if math.isnan(v):
                return v
        return self._ranged(column, text, v)

    def _ranged(self, column: str, text: str, v):
        if v < self.lo:
            raise CellError(f"{column}={text!r} is {'negative' if self.lo == 0 else f'below {self.lo:g}'}")
        if v > self.hi:
            raise CellError(f"{column}={text!r} is above {self.hi:g}")
        return v


NAME = Cell("text", empty=False)
INDEX = Cell("int", lo=0, empty=False)
FLAG = Cell("bool", empty=False)
COUNT = Cell("int", lo=0)
ERR = Cell("float", lo=0, nonfinite=True)  # an error that may be NaN (a sim episode that stopped at once)
TIME = Cell("float", lo=0)  # [s] finite and >= 0
DIAG = Cell("float", lo=0, nonfinite=True)  # a diagnostic of a step that can diverge
POINT_STATUSES = tuple(solvers.STATUSES) + ("over_budget",)  # over_budget: the time protocol's late answer
ROW_STATUSES = POINT_STATUSES + ("max_steps", "tracked", "off_band", "unstable")  # the last four: sim episodes

TRIAL_CELLS: dict[str, Cell] = {
    "robot": NAME, "solver": NAME, "suite": NAME, "trial": INDEX, "seed": INDEX,
    "success": FLAG, "pose_ok": FLAG, "status": Cell("choice", empty=False, choices=ROW_STATUSES),
    "iterations": COUNT, "searches": COUNT,
    "pos_err": ERR, "rot_err": Cell("float", lo=0, hi=ROT_MAX, nonfinite=True),
    "pos_err_excess": Cell("float"), "time_s": TIME, "time_per_iter_s": TIME, "time_norm": TIME,
    "max_dq_norm": DIAG, "max_dq_raw": DIAG, "min_manipulability": DIAG, "limit_violation": Cell("float", lo=0),
    "branch": Cell("int", lo=0, hi=7), "seed_gap": Cell("float", lo=0), "error": Cell("text"),
    # multi-solution solvers: solutions returned, and against the closed form's set
    "solutions": COUNT, "wrong": COUNT, "missing": COUNT,
    # the sim suites' episode columns
    "sim_time_s": Cell("float", lo=0, sim=True), "steps": Cell("int", lo=0, sim=True),
    "track_err_max": Cell("float", lo=0, sim=True), "track_err_rms": Cell("float", lo=0, sim=True),
    "qd_demand_peak": Cell("float", lo=0, nonfinite=True, sim=True),
    "qd_peak": Cell("float", lo=0, nonfinite=True, sim=True), "vel_limit_hits": Cell("int", lo=0, sim=True),
    "jerk_rms": Cell("float", lo=0, nonfinite=True, sim=True), "flips": Cell("int", lo=0, sim=True),
    "step_time_p50_s": Cell("float", lo=0, sim=True), "step_time_p99_s": Cell("float", lo=0, sim=True),
    "deadline_misses": Cell("int", lo=0, sim=True), "track_err_cmd_max": Cell("float", lo=0, nonfinite=True, sim=True),
    "track_err_cmd_rms": Cell("float", lo=0, nonfinite=True, sim=True),
    # the collision check of the answer: empty without a collision model; the last two on sim episodes only
    "collision_ok": Cell("bool"), "self_collision": Cell("bool"), "env_collision": Cell("bool"),
    "min_distance": Cell("float"), "collision_periods": Cell("int", lo=0, sim=True),
    "penetration_max": Cell("float", lo=0, sim=True),
    # what a trial was given and answered: the target pose p (3) then R (9) per frame, the start, the answer
    "target": Cell("floats", per=12), "q_start": Cell("floats"), "q_answer": Cell("floats"),
}

HISTORY_CELLS: dict[str, Cell] = {
    "robot": NAME, "solver": NAME, "suite": NAME, "trial": INDEX, "iter": INDEX,
    "pos_err": DIAG, "rot_err": DIAG, "dq_norm": DIAG,
}

FRAME_CELLS: dict[str, Cell] = {
    "robot": NAME, "solver": NAME, "suite": NAME, "trial": INDEX, "frame": INDEX,
    "pos_err": DIAG, "rot_err": DIAG, "dq_norm": DIAG, "manipulability": DIAG, "branch": Cell("int", lo=0, hi=7),
    "t_s": Cell("float", lo=0), "qd_demand": DIAG, "qd": DIAG, "clipped": Cell("bool"), "step_time_s": TIME,
    "cmd_pos_err": DIAG, "deadline_miss": Cell("bool"),
}

RATE = Cell("float", lo=0, hi=1, empty=True)
STAT = Cell("float", lo=0, nonfinite=True)  # a median or percentile of non-negative values (NaN among them)
SUMMARY_CELLS: dict[str, Cell] = {
    "robot": NAME, "solver": NAME, "family": Cell("text"), "suite": NAME, "n": Cell("int", lo=1, empty=False),
    "success_rate": RATE, "success_ci_low": RATE, "success_ci_high": RATE, "pose_ok_rate": RATE,
    "iters_median": STAT, "searches_median": STAT, "time_median_s": STAT, "time_p95_s": STAT,
    "time_fail_median_s": STAT, "time_norm_median": STAT, "pos_err_median": STAT, "pos_err_p95": STAT,
    "pos_err_p99": STAT, "pos_err_excess_median": Cell("float", nonfinite=True), "rot_err_median": STAT,
    "rot_err_p95": STAT, "rot_err_p99": STAT, "max_dq_norm_p95": STAT, "max_dq_raw_p95": STAT,
    "limit_violations": Cell("int", lo=0), "branches": Cell("int", lo=0, hi=8), "solutions_median": STAT,
    "wrong_rate": RATE, "missing_rate": RATE, "unstable": Cell("int", lo=0), "collision_rate": RATE,
    **{c: STAT for c in SUMMARY_COLUMNS if c.startswith(tuple(f"{x}_" for x in SIM_COLUMNS))},
}


def _check_declared(columns: tuple[str, ...], cells: dict[str, Cell], what: str) -> None:
    """RuntimeError for a column of the schema without a declaration (a declaration of a column the schema does
    not have is left unused)."""
    missing = [c for c in columns if c not in cells]
    if missing:
        raise RuntimeError(f"harness/rundir/cells.py: {what} columns without a declaration: {missing}")


_check_declared(TRIAL_COLUMNS, TRIAL_CELLS, "trials.csv")
_check_declared(HISTORY_COLUMNS, HISTORY_CELLS, "histories.csv")
_check_declared(FRAME_COLUMNS, FRAME_CELLS, "frames.csv")
_check_declared(SUMMARY_COLUMNS, SUMMARY_CELLS, "summary.csv")


def parse_row(cells: dict[str, Cell], columns: tuple[str, ...], row) -> dict:
    """A CSV row's values by column, each parsed by its declaration.

    Raises:
        CellError: a row of the wrong length, or the first cell that is not what its column holds.
    """
    if len(row) != len(columns):
        raise CellError(f"{len(row)} cells, expected {len(columns)}")
    return {c: cells[c].parse(c, s) for c, s in zip(columns, row)}


@dataclass(frozen=True)
class RowContext:
    """What a trial row is checked against: its suite and the run's tolerances [m], [rad]."""

    suite: str
    tol_pos: float
    tol_rot: float
    allow_collisions: bool = False  # the run's success rule leaves collisions out (--allow-collisions)

    @property
    def sim(self) -> bool:
        return suites.is_sim(self.suite)

    @property
    def bounds(self) -> tuple[float, float]:
        """The largest pos_err and rot_err of a pose that passes: the tracking band on a timed path."""
        return TRACK_BAND if suites.is_timed_path(self.suite) else (self.tol_pos, self.tol_rot)

    @property
    def statuses(self) -> tuple[str, ...]:
        if suites.is_timed_path(self.suite):
            return ("tracked", "off_band", "singular", "unstable", "error")
        if self.sim:
            return ("converged", "max_steps", "singular", "unstable", "error")
        return POINT_STATUSES


def _status_of_suite(v: dict, ctx: RowContext) -> str:
    if v["status"] not in ctx.statuses:
        return f"status={v['status']!r} is not a status of suite {ctx.suite} ({', '.join(ctx.statuses)})"
    return ""


def _success_is_pose_ok(v: dict, ctx: RowContext) -> str:
    if v["success"] and not v["pose_ok"]:
        return "success=1 with pose_ok=0"
    if ctx.sim and v["pose_ok"] != v["success"]:
        return f"pose_ok={int(v['pose_ok'])} and success={int(v['success'])} differ on a sim episode"
    return ""


def _success_has_an_answer(v: dict, ctx: RowContext) -> str:
    if v["success"] and v["q_answer"] is None:
        return "success=1 without an answer (q_answer empty)"
    if v["q_answer"] is None and v["pos_err"] is not None and not ctx.sim:
        return "errors given without an answer (q_answer empty)"
    return ""


def _over_budget_is_a_late_pose(v: dict, ctx: RowContext) -> str:
    if v["status"] == "over_budget" and (v["success"] or not v["pose_ok"]):
        return f"status over_budget with success={int(v['success'])}, pose_ok={int(v['pose_ok'])}"
    return ""


def _success_has_no_error(v: dict, ctx: RowContext) -> str:
    if v["success"] and v["error"]:
        return f"success=1 with an error ({v['error'][:60]!r})"
    return ""


def _pose_inside_tolerance(v: dict, ctx: RowContext) -> str:
    if not (v["success"] or v["pose_ok"]):
        return ""
    what = "success=1" if v["success"] else "pose_ok=1"
    pos_max, rot_max = ctx.bounds
    for c, bound in (("pos_err", pos_max), ("rot_err", rot_max)):
        x = v[c]
        if x is None or not x <= bound:
            return f"{what} with {c}={'' if x is None else x!r} above {bound:g}"
    return ""


def _success_inside_limits(v: dict, ctx: RowContext) -> str:
    if v["success"] and not ctx.sim:  # a sim arm presses past a limit by what its physics lets it
        x = v["limit_violation"]
        if x is None or not x <= LIMIT_TOL:
            return f"success=1 with limit_violation={'' if x is None else x!r} (q outside the joint limits)"
    return ""


def _collision_flags_agree(v: dict, ctx: RowContext) -> str:
    ok, flags = v["collision_ok"], (v["self_collision"], v["env_collision"])
    given = [c for c in ("collision_ok", "self_collision", "env_collision", "min_distance") if v[c] is not None]
    if given and len(given) < 4:
        return f"{given[0]} is given without the other collision columns"
    if ok is not None and ok == any(flags):
        return (f"collision_ok={int(ok)} with self_collision={int(flags[0])}, env_collision={int(flags[1])}")
    return ""


def _success_free_of_collisions(v: dict, ctx: RowContext) -> str:
    # a sim episode's verdict is its tracking; its collisions are counted over its periods, not in it
    if v["success"] and v["collision_ok"] is False and not ctx.allow_collisions and not ctx.sim:
        return "success=1 with collision_ok=0 (the answer is in collision)"
    return ""


def _sim_success_is_its_status(v: dict, ctx: RowContext) -> str:
    if not ctx.sim:
        return ""
    good = "tracked" if suites.is_timed_path(ctx.suite) else "converged"
    if v["success"] != (v["status"] == good):
        return f"success={int(v['success'])} with status={v['status']!r} on a sim episode"
    return ""


def _sim_columns_only_on_sim(v: dict, ctx: RowContext) -> str:
    if ctx.sim:
        return ""
    given = [c for c, cell in TRIAL_CELLS.items() if cell.sim and v[c] is not None]
    return f"{given[0]} is given on the point suite {ctx.suite}" if given else ""


def _excess_only_unreachable(v: dict, ctx: RowContext) -> str:
    if v["pos_err_excess"] is not None and ctx.suite != "unreachable":
        return f"pos_err_excess is given on suite {ctx.suite} (the unreachable suite's column)"
    return ""


def _time_per_iteration(v: dict, ctx: RowContext) -> str:
    t, per = v["time_s"], v["time_per_iter_s"]
    if t is not None and per is not None and per > t:
        return f"time_per_iter_s={per!r} above time_s={t!r}"
    return ""


# What the cells of a trial row say together; each returns why the row contradicts itself, or "".
TRIAL_RULES = (_collision_flags_agree, _success_free_of_collisions, _status_of_suite, _success_is_pose_ok, _success_has_an_answer, _over_budget_is_a_late_pose,
               _success_has_no_error, _pose_inside_tolerance,
               _success_inside_limits, _sim_success_is_its_status, _sim_columns_only_on_sim, _excess_only_unreachable,
               _time_per_iteration)


def trial_row_problem(row, ctx: RowContext) -> str:
    """Why a trials.csv row (strings) is not a row the harness writes for suite ``ctx.suite``; "" when it is."""
    try:
        v = parse_row(TRIAL_CELLS, TRIAL_COLUMNS, row)
    except CellError as e:
        return str(e)
    for rule in TRIAL_RULES:
        why = rule(v, ctx)
        if why:
            return why
    return ""


def summary_row_problem(row) -> str:
    """Why a summary.csv row (strings) is not one a run writes; "" when it is: every cell by its declaration,
    the rates' interval around the rate, at most n limit violations."""
    try:
        v = parse_row(SUMMARY_CELLS, SUMMARY_COLUMNS, row)
    except CellError as e:
        return str(e)
    rate, lo, hi = v["success_rate"], v["success_ci_low"], v["success_ci_high"]
    if None not in (rate, lo, hi) and not lo - 1e-12 <= rate <= hi + 1e-12:  # (older runs: 3e-17 above 0)
        return f"success_rate={rate!r} is outside its interval [{lo!r}, {hi!r}]"
    if v["limit_violations"] is not None and v["limit_violations"] > v["n"]:
        return f"limit_violations={v['limit_violations']} above n={v['n']}"
    return ""
