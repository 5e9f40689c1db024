"""The columns of a run directory's CSV files, defined once.

Every writer (the run loop, the journal) and every reader (report, compare, gate, plot, the
HTML page) takes the columns from here. ``docs/columns.md`` explains each column.
"""

from __future__ import annotations

KEY_COLUMNS = ("robot", "solver", "suite")
TRIAL_COLUMNS = ("robot", "solver", "suite", "trial", "seed", "success", "pose_ok", "status", "iterations",
                 "searches", "pos_err", "rot_err", "pos_err_excess", "time_s", "time_per_iter_s", "time_norm",
                 "max_dq_norm", "max_dq_raw", "min_manipulability", "limit_violation", "branch", "seed_gap",
                 "solutions", "wrong", "missing", "error")
# The sim suites' episode columns, after the others (empty for the point suites).
SIM_COLUMNS = ("sim_time_s", "steps", "track_err_max", "track_err_rms", "qd_demand_peak", "qd_peak",
               "vel_limit_hits", "jerk_rms", "flips", "step_time_p50_s", "step_time_p99_s",
               "deadline_misses", "track_err_cmd_max", "track_err_cmd_rms")
# What a trial was given and what it answered, so that every verdict can be re-checked from the files
# (``ikbench verify``): cells of space-separated floats (``io.vector_cell``). target: the pose, p (3) [m]
# then R (9) row-major, one per frame for a path; q_start: the trial's start; q_answer: the answer kept
# (a path's: every frame's, frame after frame; a sim episode's: the final measured q), empty where the
# solver gave none.
ANSWER_COLUMNS = ("target", "q_start", "q_answer")
# The collision check of the answer kept (harness/task/check.py), empty for a robot without collision geometry:
# collision_ok 1 when it penetrates neither itself nor the scene; self_collision, env_collision; min_distance [m]
# the signed distance of the closest pair checked. The sim suites: over the episode's periods, and the periods
# in collision and the deepest penetration [m] (empty for the point suites).
COLLISION_COLUMNS = ("collision_ok", "self_collision", "env_collision", "min_distance", "collision_periods",
                     "penetration_max")
TRIAL_COLUMNS = TRIAL_COLUMNS + SIM_COLUMNS + COLLISION_COLUMNS + ANSWER_COLUMNS
SIM_SUMMARY_COLUMNS = tuple(f"{c}_{stat}" for c in SIM_COLUMNS for stat in ("median", "p95"))
SUMMARY_COLUMNS = ("robot", "solver", "family", "suite", "n", "success_rate", "success_ci_low", "success_ci_high",
                   "pose_ok_rate", "iters_median", "searches_median", "time_median_s", "time_p95_s",
                   "time_fail_median_s", "time_norm_median", "pos_err_median", "pos_err_p95", "pos_err_p99",
                   "pos_err_excess_median", "rot_err_median", "rot_err_p95", "rot_err_p99", "max_dq_norm_p95",
                   "max_dq_raw_p95", "limit_violations", "collision_rate", "branches", "solutions_median",
                   "wrong_rate", "missing_rate") + SIM_SUMMARY_COLUMNS + ("unstable",)
HISTORY_COLUMNS = ("robot", "solver", "suite", "trial", "iter", "pos_err", "rot_err", "dq_norm")
FRAME_COLUMNS = ("robot", "solver", "suite", "trial", "frame", "pos_err", "rot_err", "dq_norm", "manipulability",
                 "branch", "t_s", "qd_demand", "qd", "clipped", "step_time_s",
                 "cmd_pos_err", "deadline_miss")  # from t_s on: sim suites only
TIME_COLUMNS = ("time_s", "time_per_iter_s", "time_norm", "step_time_p50_s", "step_time_p99_s")  # vary between reruns
SUMMARY_TIME_COLUMNS = ("time_median_s", "time_p95_s", "time_fail_median_s", "time_norm_median",
                        "step_time_p50_s_median", "step_time_p50_s_p95", "step_time_p99_s_median",
                        "step_time_p99_s_p95")
FRAME_TIME_COLUMNS = ("step_time_s",)
TEXT_SUMMARY_COLUMNS = KEY_COLUMNS + ("family",)
NUMERIC_SUMMARY_COLUMNS = tuple(c for c in SUMMARY_COLUMNS if c not in TEXT_SUMMARY_COLUMNS)
LIMIT_TOL = 1e-9  # [rad] or [m]: a joint further than this outside its limits counts as a violation

RUN_JSON = "run.json"
TRIALS = "trials.csv"
SUMMARY = "summary.csv"
HISTORIES = "histories.csv"
FRAMES = "frames.csv"
RUN_FILES = (RUN_JSON, TRIALS, SUMMARY)  # what every finished run has
