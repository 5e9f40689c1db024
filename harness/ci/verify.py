"""``ikbench verify DIR``: every verdict of a run re-checked from its files.

A run keeps, per trial, the target pose, the start and the answer (trials.csv's ``target``,
``q_start``, ``q_answer``). This module reads them back, with the robots and tolerances of the
run's run.json, and decides each verdict again without the solver and without the run's code
path:

- **point suites** (reachable, near-singular, unreachable): MuJoCo FK of the answer against the
  target gives pos_err and rot_err, the joint limits give limit_violation; ``pose_ok`` is the pose
  within the run's tolerances, ``success`` the pose and the limits (to ``LIMIT_TOL``) and, under the
  time protocol, a call that ended within the budget (status ``over_budget`` otherwise). A trial
  without an answer (an error, or a library that returned none) must not claim a success.
- **trajectory**: the same for every frame's answer; success is every frame's, pos_err and rot_err
  the largest over the frames.
- **sim-reach**: the episode's final measured q against its target: the final error, and a success
  only within the tolerances.
- **sim-path, sim-singular, sim-servo**: the tracking verdict from frames.csv's per-period errors (every
  period inside the tracking band) where frames.csv holds the episode; the final q alone cannot re-check
  it. The largest error of the commands (``track_err_cmd_max``) and the deadline misses are checked
  against the same periods.
- every sim episode: status ``unstable`` (the simulation blew up) is never a success.
- **sim-path, sim-singular**: the tracking verdict from frames.csv's per-period errors (every period
  inside the tracking band) where frames.csv holds the episode; the final q alone cannot re-check it.
- **collisions**: the answer's collision check again, with the run's robots (their SRDFs) and each scene
  suite's scene: ``self_collision``, ``env_collision``, ``collision_ok`` exactly and ``min_distance`` to the
  tolerance below, every frame of a trajectory; the success rule's collision part with them, unless the run
  was made with ``--allow-collisions``. A robot without collision geometry must have them empty. A sim
  episode's collision columns cover every period, whose q are not kept: they are not re-checked.

Where pinocchio is installed and the robot has a URDF (:func:`robots.urdf.urdf_path`), each answer's
pose error is computed a second time with pinocchio's FK on that URDF, an implementation independent
of MuJoCo, and the two must agree. A value recomputed must equal the recorded one to
``ABS_TOL + REL_TOL * |value|`` (the same FK on another CPU differs in the last bits); a verdict must
equal it exactly. Exit 1 with the rows that disagree, 0 when every verdict is confirmed; a directory
that is not a finished run, or whose model files changed since, exits 2.
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from robots.errors import RunError

from ..rundir.io import vector_of
from ..rundir.reader import RunDir
from ..rundir.schema import ANSWER_COLUMNS, FRAMES, LIMIT_TOL, RUN_JSON, TRIAL_COLUMNS, TRIALS
from ..task import suites
from ..task.check import Checker
from ..task.paths import TRACK_BAND

ABS_TOL = 1e-9  # [m] or [rad]: a recomputed error may differ from the recorded one by this much, plus
REL_TOL = 1e-6  # this fraction of it
PIN_TOL = 1e-9  # [m] or [rad]: MuJoCo's and pinocchio's errors of the same answer agree to this
SHOW = 20  # mismatching rows listed in full


@dataclass
class Verdict:
    """What verify found: the rows checked by kind, and the disagreements."""

    checked: dict = field(default_factory=dict)  # what -> rows
    not_checked: dict = field(default_factory=dict)  # why -> rows
    independent: dict = field(default_factory=dict)  # robot -> "pinocchio" or why not
    mismatches: list = field(default_factory=list)  # one line each

    def count(self, what: str, table: dict) -> None:
        table[what] = table.get(what, 0) + 1


def _close(recorded: str, value: float) -> bool:
    if recorded == "":
        return False
    r = float(recorded)
    if not (math.isfinite(r) and math.isfinite(value)):
        return r == value
    return abs(r - value) <= ABS_TOL + REL_TOL * abs(value)


class _Pinocchio:
    """FK of a robot's URDF with pinocchio at the end-effector frame, the robot's q mapped into its model."""

    def __init__(self, robot):
        import pinocchio as pin

        from robots.urdf import EE_LINK, urdf_path

        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf_path(robot)))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(EE_LINK)
        self.qsel = np.array([self.model.idx_qs[self.model.getJointId(n)] for n in robot.joint_names])
        self.q = self.pin.neutral(self.model)

    def fk(self, q):
        full = self.q.copy()
        full[self.qsel] = q
        self.pin.framesForwardKinematics(self.model, self.data, full)
        T = self.data.oMf[self.frame]
        return np.array(T.translation), np.array(T.rotation)


def _independent(robot):
    """(pinocchio FK of the robot, "") or (None, why there is none)."""
    try:
        import pinocchio  # noqa: F401
    except ImportError:
        return None, "pinocchio not installed (pip install 'ikbench[peers]')"
    try:
        return _Pinocchio(robot), ""
    except Exception as e:  # noqa: BLE001 (a model pinocchio cannot read: say so, check with MuJoCo alone)
        return None, f"pinocchio cannot build its URDF: {' '.join(str(e).split())[:100]}"


class _Robot:
    """A robot of the run with its checker and, where available, the independent model."""

    def __init__(self, ref):
        self.robot = ref.load()
        self.checker = Checker(self.robot)
        self.pin, self.why_not = _independent(self.robot)
        self._collisions: dict = {}

    def collision(self, suite: str):
        """The collision model of ``suite`` (its scene's for a scene suite), or None without geometry."""
        if suite not in self._collisions:
            cm = suites.collision_model(suite, self.robot)
            self._collisions[suite] = cm if cm.active else None
        return self._collisions[suite]


def _frames_tracking(d: RunDir) -> dict:
    """(robot, solver, suite, trial) -> (largest pos_err, largest rot_err, largest cmd_pos_err (None where
    frames.csv has none), deadline misses) over its periods in frames.csv."""
    out: dict = {}
    if not d.has(FRAMES):
        return out
    with open(d.file(FRAMES), newline="") as f:
        for r in csv.DictReader(f):
            if not (suites.is_sim(r["suite"]) and suites.is_timed_path(r["suite"])):
                continue
            k = (r["robot"], r["solver"], r["suite"], int(r["trial"]))
            p, q = float(r["pos_err"]), float(r["rot_err"])
            c = float(r["cmd_pos_err"]) if r.get("cmd_pos_err") else None
            miss = int(r.get("deadline_miss") or 0)
            a = out.get(k, (0.0, 0.0, None, 0))
            out[k] = (max(a[0], p), max(a[1], q), c if a[2] is None else (a[2] if c is None else max(a[2], c)),
                      a[3] + miss)
    return out


def verify(path) -> Verdict:
    """Re-check every trial of the run in ``path`` (see the module).

    Raises:
        RunError: not a finished run, a trials.csv without the answer columns, a model file that changed
            since the run, or a cell that does not parse.
    """
    from ..run.specs import RobotRef, file_change

    d = RunDir.open(path, require=(RUN_JSON, TRIALS))
    meta = d.meta
    args = meta.args or {}
    try:
        tol_pos, tol_rot = float(args["tol_pos"]), float(args["tol_rot"])
        refs = {r.label: r for r in (RobotRef.from_json(x) for x in args["robots"])}
    except (KeyError, TypeError, ValueError) as e:
        raise RunError(f"{d.file(RUN_JSON)}: no tolerances or robots to verify against ({e})") from None
    protocol = meta.data.get("protocol") or {}
    allow_collisions = bool(args.get("allow_collisions", False))
    budget_s = float(protocol["budget_ms"]) * 1e-3 if protocol.get("name") == "time" else None
    for label, rec in (meta.robots or {}).items():
        why = file_change(label, rec)
        if why:
            raise RunError(f"cannot verify {d.path}: {why}")
    tracking = _frames_tracking(d)
    out = Verdict()
    arms: dict[str, _Robot] = {}
    with open(d.file(TRIALS), newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or tuple(header) != TRIAL_COLUMNS:
            missing = [c for c in ANSWER_COLUMNS if header is None or c not in header]
            raise RunError(f"{d.file(TRIALS)}: not the columns this version writes"
                           + (f" (no {', '.join(missing)}: a run from before answers were kept)" if missing else ""))
        for lineno, cells in enumerate(reader, start=2):
            if len(cells) != len(TRIAL_COLUMNS):
                raise RunError(f"{d.file(TRIALS)} line {lineno}: {len(cells)} cells, expected {len(TRIAL_COLUMNS)}")
            row = dict(zip(TRIAL_COLUMNS, cells))
            label = row["robot"]
            if label not in refs:
                raise RunError(f"{d.file(TRIALS)} line {lineno}: robot {label!r} is not one of the run's")
            if label not in arms:
                arms[label] = _Robot(refs[label])
                out.independent[label] = "pinocchio" if arms[label].pin is not None else arms[label].why_not
            where = f"line {lineno} ({label} {row['solver']} {row['suite']} trial {row['trial']})"
            try:
                problems = _check_row(row, arms[label], tol_pos, tol_rot, budget_s, tracking, out, allow_collisions)
            except ValueError as e:
                problems = [f"a cell does not parse: {e}"]
            out.mismatches.extend(f"{where}: {p}" for p in problems)
    return out


_COLLISION_CELLS = ("collision_ok", "self_collision", "env_collision", "min_distance")


def _collision_problems(row: dict, contacts, out: Verdict) -> tuple[list, bool]:
    """(disagreements of the row's collision columns with the recomputed checks of its answers, whether the
    answers are free of collisions); ``contacts`` None for a robot without collision geometry."""
    if contacts is None:
        bad = [c for c in _COLLISION_CELLS if row[c] != ""]
        return ([f"{', '.join(bad)} filled for a robot without collision geometry"] if bad else []), True
    out.count("collision checks", out.checked)
    selfc = any(c.self_collision for c in contacts)
    envc = any(c.env_collision for c in contacts)
    dist = min(c.min_distance for c in contacts)
    probs = []
    for col, v in (("self_collision", selfc), ("env_collision", envc), ("collision_ok", not (selfc or envc))):
        if row[col] != str(int(v)):
            probs.append(f"{col}={row[col]!r} but the answer gives {int(v)}")
    if not _close(row["min_distance"], dist):
        probs.append(f"min_distance={row['min_distance']!r} but the answer gives {dist!r}")
    return probs, not (selfc or envc)


def _check_row(row: dict, arm: _Robot, tol_pos: float, tol_rot: float, budget_s, tracking, out: Verdict,
               allow_collisions: bool = False) -> list:
    """The disagreements of one trials.csv row (empty when its verdict is confirmed)."""
    suite = row["suite"]
    success, pose_ok = row["success"] == "1", row["pose_ok"] == "1"
    dof = arm.robot.dof
    target = vector_of(row["target"], 12)
    q_answer = vector_of(row["q_answer"], dof)
    if target is None:
        raise ValueError("target is empty")
    poses = target.reshape(-1, 12)
    unstable = []
    if suites.is_sim(suite) and row["status"] == "unstable" and success:
        unstable.append("success=1 but the simulation became unstable (status unstable)")
    if suites.is_sim(suite) and suites.is_timed_path(suite):
        key = (row["robot"], row["solver"], suite, int(row["trial"]))
        if key not in tracking:
            out.count(f"{suite}: its periods are not in frames.csv", out.not_checked)
            return unstable
        out.count(f"{suite} (tracking errors of frames.csv)", out.checked)
        p, r, cmd, misses = tracking[key]
        tracked = p <= TRACK_BAND[0] and r <= TRACK_BAND[1]
        probs = unstable
        if cmd is not None and row.get("track_err_cmd_max", "") != "" and not _close(row["track_err_cmd_max"], cmd):
            probs.append(f"track_err_cmd_max={row['track_err_cmd_max']} but the largest command error of frames.csv "
                         f"is {cmd!r}")
        if row.get("deadline_misses", "") != "" and int(row["deadline_misses"]) != misses:
            probs.append(f"deadline_misses={row['deadline_misses']} but frames.csv has {misses} missed periods")
        if success and not tracked:
            probs.append(f"success=1 but a period's tracking error ({p:.3g} m, {r:.3g} rad) is outside the band "
                         f"{TRACK_BAND[0]:g} m / {TRACK_BAND[1]:g} rad")
        if row["pos_err"] != "" and not _close(row["pos_err"], p):
            probs.append(f"pos_err={row['pos_err']} but the largest tracking error of frames.csv is {p!r}")
        return probs
    if q_answer is None:
        out.count(f"{'sim-reach' if suites.is_sim(suite) else 'no answer'}: no answer to check", out.checked)
        probs = []
        if success or pose_ok:
            probs.append(f"success={row['success']}, pose_ok={row['pose_ok']} without an answer (q_answer empty)")
        if row["pos_err"] != "" or row["rot_err"] != "":
            probs.append("errors recorded without an answer (q_answer empty)")
        return probs
    answers = q_answer.reshape(-1, dof)
    if suites.is_sim(suite):  # sim-reach: the final measured q against the target
        poses, answers = poses[-1:], answers[-1:]
    elif len(answers) != len(poses):
        raise ValueError(f"{len(answers)} answers for {len(poses)} targets")
    probs_sim = unstable if suites.is_sim(suite) else []
    out.count(suite if suite in ("trajectory",) or suites.is_sim(suite) else "point suites", out.checked)
    from robots.spatial import Pose

    pos = rot = viol = 0.0
    every_pose = every = True
    probs = probs_sim
    for pose, q in zip(poses, answers):
        target = Pose(pose[:3], pose[3:].reshape(3, 3))
        chk = arm.checker.check(target, q, manipulability=False)
        pos, rot, viol = max(pos, chk.pos_err), max(rot, chk.rot_err), max(viol, chk.limit_violation)
        ok_pose = chk.pose_ok(tol_pos, tol_rot)
        every_pose = every_pose and ok_pose
        every = every and ok_pose and chk.within_limits
        if arm.pin is not None:
            from robots.spatial import pose_error

            p, R = arm.pin.fk(q)
            pe, re = pose_error(target.p, target.R, p, R)
            if arm.robot.position_only:
                re = 0.0
            if abs(pe - chk.pos_err) > PIN_TOL or abs(re - chk.rot_err) > PIN_TOL:
                probs.append(f"MuJoCo and pinocchio disagree on the answer's error ({chk.pos_err:.3g} m, "
                             f"{chk.rot_err:.3g} rad against {pe:.3g} m, {re:.3g} rad)")
    want, want_pose = every, every_pose
    if not suites.is_sim(suite):
        cm = arm.collision(suite)
        contacts = None if cm is None else [cm.check(q) for q in answers]
        cprobs, free = _collision_problems(row, contacts, out)
        probs += cprobs
        if not allow_collisions and not free:
            want = False
    elif row["collision_ok"] != "":
        out.count(f"{suite}: collision columns of the episode's periods (their q are not kept)", out.not_checked)
    if suites.is_sim(suite):
        if success and not want:
            probs.append(f"success=1 but the final q is {pos:.3g} m, {rot:.3g} rad from the target (tolerance "
                         f"{tol_pos:g} m, {tol_rot:g} rad)")
        if not _close(row["pos_err"], pos) or (not arm.robot.position_only and not _close(row["rot_err"], rot)):
            probs.append(f"pos_err, rot_err = {row['pos_err']}, {row['rot_err']} but the final q gives {pos!r}, {rot!r}")
        return probs
    if budget_s is not None and want and row["status"] == "over_budget":
        want = False
        if not row["time_s"] or float(row["time_s"]) <= budget_s:
            probs.append(f"status over_budget with time_s={row['time_s']} within the {budget_s * 1e3:g} ms budget")
    if budget_s is not None and success and row["time_s"] and float(row["time_s"]) > budget_s:
        probs.append(f"success=1 with time_s={row['time_s']} past the {budget_s * 1e3:g} ms budget")
    if success != want:
        probs.append(f"success={row['success']} but the answer gives {int(want)} (pos_err {pos:.3g} m, rot_err "
                     f"{rot:.3g} rad, {viol:.3g} outside the limits; tolerance {tol_pos:g} m, {tol_rot:g} rad, "
                     f"limits to {LIMIT_TOL:g})")
    if pose_ok != want_pose:
        probs.append(f"pose_ok={row['pose_ok']} but the answer gives {int(want_pose)}")
    for col, v in (("pos_err", pos), ("rot_err", rot), ("limit_violation", viol)):
        if not _close(row[col], v):
            probs.append(f"{col}={row[col]!s} but the answer gives {v!r}")
    return probs


def format_verdict(path, v: Verdict) -> str:
    lines = []
    checked = sum(v.checked.values())
    parts = ", ".join(f"{n} {what}" for what, n in sorted(v.checked.items()))
    lines.append(f"verify {path}: {checked} rows re-checked from their target, start and answer ({parts})")
    for why, n in sorted(v.not_checked.items()):
        lines.append(f"  not re-checked: {n} rows ({why})")
    for robot, how in sorted(v.independent.items()):
        lines.append(f"  {robot}: MuJoCo FK" + (" and pinocchio FK" if how == "pinocchio" else f" only ({how})"))
    if v.mismatches:
        lines.append(f"{len(v.mismatches)} rows disagree with their answer:")
        lines.extend(f"  {m}" for m in v.mismatches[:SHOW])
        if len(v.mismatches) > SHOW:
            lines.append(f"  ... and {len(v.mismatches) - SHOW} more")
    else:
        lines.append("every verdict agrees with its answer")
    return "\n".join(lines)


def run_verify(path, out=None) -> int:
    """Verify, print the verdict to ``out`` (stdout); 1 when a row disagrees, else 0."""
    v = verify(path)
    print(format_verdict(path, v), file=out or sys.stdout)
    return 1 if v.mismatches else 0
