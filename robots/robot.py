"""Robot models: the built-in arms and user-supplied MJCF or URDF files."""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from .chain import Chain
from .errors import InputError, ModelError, UnknownNameError
from .files import kind_problem
from .kinematics import Kinematics
from .loading import compile_model, file_stem

MODELS = Path(__file__).resolve().parent / "models"

POSE_ROWS = (0, 1, 2, 3, 4, 5)
POSITION_ROWS = (0, 1, 2)
PLANAR_ROWS = (0, 1)
POSITION_YAW_ROWS = (0, 1, 2, 5)  # a SCARA: position and the rotation about world z
DEFAULT_VELOCITY_LIMIT = np.pi  # [rad/s], when a model gives none
UNLIMITED_HINGE = np.pi  # [rad], the range used to sample an unlimited hinge
UNLIMITED_SLIDE = 1.0  # [m]


@dataclass(frozen=True)
class RobotSpec:
    """A built-in robot: its MJCF file, its task, and a one-line description."""

    name: str
    file: str
    task_rows: tuple[int, ...]
    description: str


BUILTIN: dict[str, RobotSpec] = {
    s.name: s
    for s in (
        RobotSpec("planar2", "planar2.xml", PLANAR_ROWS, "2-link planar arm (1.0, 0.8 m), closed-form IK"),
        RobotSpec("planar3", "planar3.xml", PLANAR_ROWS, "3-link planar arm (1.0, 0.8, 0.6 m), redundant for position"),
        RobotSpec("ur5e", "ur5e.xml", POSE_ROWS, "Universal Robots UR5e, UR's DH parameters"),
        RobotSpec("panda", "panda.xml", POSE_ROWS, "Franka Emika Panda, official kinematics and limits"),
        RobotSpec("iiwa7", "iiwa7.xml", POSE_ROWS, "KUKA LBR iiwa 7 R800, KUKA's published lengths (0.34, 0.40, 0.40 m)"),
        RobotSpec("iiwa14", "iiwa14.xml", POSE_ROWS,
                  "KUKA LBR iiwa 14 R820 (0.36, 0.42, 0.40 m), kinematics of pybullet_data's model"),
        RobotSpec("gen3", "gen3.xml", POSE_ROWS,
                  "Kinova Gen3 7-DoF, DH of Kinova's user guide, joints 1, 3, 5, 7 continuous"),
        RobotSpec("ur5e-rail", "ur5e-rail.xml", POSE_ROWS, "UR5e on a 1 m linear rail: 7 joints, the first prismatic"),
        RobotSpec("scara", "scara.xml", POSITION_YAW_ROWS,
                  "4-axis SCARA (RRPR, Epson LS6-B602S lengths), position and yaw"),
    )
}


def names() -> list[str]:
    """The built-in robots' names, sorted."""
    return sorted(BUILTIN)


SINGULAR_RCOND = 1e-6  # sigma_min / sigma_max of the task Jacobian below which a home counts as singular


def _conditioned(J: np.ndarray) -> bool:
    s = np.linalg.svd(J, compute_uv=False)
    return bool(s[0] > 0 and s[-1] > SINGULAR_RCOND * s[0] and len(s) == min(J.shape))


def _real(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _vec(q) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in q) + "]"


def _check_rows(rows, what: str) -> tuple[int, ...]:
    """Task rows as a sorted tuple of distinct integers in 0..5; InputError otherwise."""
    try:
        out = tuple(int(r) for r in rows)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be distinct integers 0..5 (rows of the Jacobian), got {rows!r}") from None
    if not out or len(set(out)) != len(out) or any(r < 0 or r > 5 for r in out) \
            or any(isinstance(r, bool) for r in rows):
        raise InputError(f"{what} must be distinct integers 0..5 (rows of the Jacobian), got {rows!r}")
    return tuple(sorted(out))


# The model constants the kinematics and the Jacobian read: (array, object kind, what it is).
_FINITE_FIELDS = (
    ("body_pos", mujoco.mjtObj.mjOBJ_BODY, "pos"),
    ("body_quat", mujoco.mjtObj.mjOBJ_BODY, "orientation"),
    ("body_ipos", mujoco.mjtObj.mjOBJ_BODY, "inertial pos"),
    ("body_iquat", mujoco.mjtObj.mjOBJ_BODY, "inertial orientation"),
    ("body_mass", mujoco.mjtObj.mjOBJ_BODY, "mass"),
    ("body_inertia", mujoco.mjtObj.mjOBJ_BODY, "inertia"),
    ("jnt_pos", mujoco.mjtObj.mjOBJ_JOINT, "pos"),
    ("jnt_axis", mujoco.mjtObj.mjOBJ_JOINT, "axis"),
    ("jnt_range", mujoco.mjtObj.mjOBJ_JOINT, "range"),
    ("site_pos", mujoco.mjtObj.mjOBJ_SITE, "pos"),
    ("site_quat", mujoco.mjtObj.mjOBJ_SITE, "orientation"),
)


def _check_finite(m: mujoco.MjModel, path: Path) -> None:
    """Raise ModelError naming the first body, joint or site with a NaN or infinite constant.

    MuJoCo accepts nan and inf in an MJCF (with a printed warning); the kinematics would then
    return NaN everywhere, so such a model is refused here, once, instead.
    """
    for field, obj, what in _FINITE_FIELDS:
        a = np.asarray(getattr(m, field)).reshape(getattr(m, field).shape[0], -1)
        # (jnt_range too for unlimited joints: MuJoCo's default is 0 0, so a nan there was written by
        # the user, and autolimits quietly turns such a joint unlimited.)
        bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
        if len(bad):
            i = int(bad[0])
            kind = {mujoco.mjtObj.mjOBJ_BODY: "body", mujoco.mjtObj.mjOBJ_JOINT: "joint",
                    mujoco.mjtObj.mjOBJ_SITE: "site"}[obj]
            name = mujoco.mj_id2name(m, obj, i) or f"#{i}"
            raise ModelError(f"robot model {path}: {kind} {name!r} has a non-finite {what} {a[i].tolist()}")
    if not np.all(np.isfinite(m.qpos0)):
        raise ModelError(f"robot model {path}: a joint has a non-finite ref (qpos0 {m.qpos0.tolist()})")


class Robot:
    """A robot arm: its MuJoCo model, joint limits, home pose and end-effector site.

    Attributes:
        name: the robot's name (the built-in name, or the file's stem).
        dof: number of joints (hinge or slide) on the chain from the world to the end effector.
        joint_limits: (dof, 2) [rad or m], read-only. A joint without limits (a URDF ``continuous``
            joint, an MJCF hinge without a range) gets (-pi, pi): every angle has a representative
            there, and ``limits="wrap"`` (:class:`solvers.limits.Wrap`) treats a range of a full turn
            as a joint that wraps instead of stopping; an unlimited slide gets (-1, 1) m.
        continuous: (dof,) bool, True for the hinges without limits.
        prismatic: (dof,) bool, True for the slides.
        velocity_limits: (dof,) [rad/s or m/s], read-only.
        home: (dof,) a comfortable configuration inside the limits, read-only: the model's ``home``
            keyframe, else the middle of each range (0 for a joint without limits), moved off a
            singular configuration when the middle is one.
        model: the ``mujoco.MjModel``.
        path: the model file.
        ee_site: the end-effector site's name.
        task_rows: rows of the Jacobian the task uses (see :class:`Kinematics`).
        position_only: True when the task has no rotation rows (the target's rotation is ignored).
        notes: what loading changed or assumed (dropped geometry, fixed inertias, locked joints, the
            home and task it chose), one sentence each; empty for the built-in arms.
        locked: joint name -> value of the joints off the end effector's chain, which were locked.
    """

    def __init__(self, name: str, path: Path, ee_site: str = "ee", task_rows=None, description: str = "",
                 *, position_only: bool | None = None, geometry: bool | None = None, package_path=None,
                 file_rows: tuple[int, ...] | None = None, home=None, lock=None, srdf=None):
        home_override = home
        self.srdf = None if srdf is None else Path(srdf)
        if self.srdf is not None and not self.srdf.is_file():
            raise ModelError(f"SRDF file not found: {srdf}")
        self._geometry, self._package_path = geometry, package_path
        self._collision_models: dict = {}
        self._collision_spec = None
        self.name = name
        self.path = Path(path)
        self.ee_site = ee_site
        self.description = description
        compiled = compile_model(self.path, ee_site, geometry, package_path, lock)
        self.model, self.site_id = compiled.model, compiled.site_id
        self._spec = compiled.spec
        notes = list(compiled.notes)
        self.locked = dict(compiled.locked)
        m = self.model
        hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
        joints = [j for j in range(m.njnt) if int(m.jnt_type[j]) in (hinge, slide)]
        if len(joints) != m.njnt:
            raise ModelError(f"robot model {self.path} has ball or free joints; "
                             "only hinge and slide joints are supported")
        if not joints:
            raise ModelError(f"robot model {self.path} has no joints")
        self.joint_ids = tuple(joints)
        self.joint_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in joints)
        self.qpos_adr = tuple(int(m.jnt_qposadr[j]) for j in joints)
        self.dof_adr = tuple(int(m.jnt_dofadr[j]) for j in joints)
        self.dof = len(joints)
        self.prismatic = tuple(int(m.jnt_type[j]) == slide for j in joints)
        self.continuous = tuple(int(m.jnt_type[j]) == hinge and not m.jnt_limited[j] for j in joints)
        lim = np.empty((self.dof, 2))
        for i, j in enumerate(joints):
            if m.jnt_limited[j]:
                lim[i] = m.jnt_range[j]
            else:
                w = UNLIMITED_SLIDE if self.prismatic[i] else UNLIMITED_HINGE
                lim[i] = (-w, w)
        lim.setflags(write=False)
        self.joint_limits = lim
        unlimited = [n for n, c in zip(self.joint_names, self.continuous) if c]
        if unlimited and self.path.suffix.lower() == ".urdf":
            notes.append(f"continuous joint{'s' if len(unlimited) > 1 else ''} {', '.join(unlimited)}: "
                         "limits (-pi, pi)")
        _check_finite(m, self.path)
        b = int(m.site_bodyid[self.site_id])
        site_body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}"
        while b != 0 and m.body_jntnum[b] == 0:
            b = int(m.body_parentid[b])
        if b == 0:  # its Jacobian would be zero everywhere: no target could ever be reached
            raise ModelError(f"robot model {self.path}: no joint moves the end-effector site {ee_site!r} "
                             f"(it is fixed to body {site_body!r})")
        self.velocity_limits = self._velocity_limits(compiled.urdf_velocity, notes)
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            home = np.array(m.key_qpos[key][list(self.qpos_adr)], dtype=float)
            if not np.all(np.isfinite(home)):
                raise ModelError(f"robot model {self.path}: keyframe 'home' has a non-finite qpos {home.tolist()}")
            clipped = np.clip(home, lim[:, 0], lim[:, 1])
            if not np.array_equal(clipped, home):
                notes.append(f"keyframe 'home' lies outside the joint limits; clipped to {_vec(clipped)}")
            home = clipped
        else:
            home = self._middle()
        if home_override is not None:
            home = self._given_home(home_override, home, notes)
        self.home = home
        J = self._home_jacobian()
        rows = self._task_rows(J, task_rows, position_only, file_rows, notes)
        self.task_rows = rows
        self.position_only = not any(r >= 3 for r in rows)
        if key < 0 and home_override is None:
            home = self._off_singular(J, notes)
        home.setflags(write=False)
        self.home = home
        self.notes = tuple(notes)

    def _given_home(self, given, default: np.ndarray, notes: list[str]) -> np.ndarray:
        """Home from ``given``: dof values, or a mapping joint name -> value (the other joints keep
        ``default``); InputError when it is malformed or outside the joint limits."""
        lim = self.joint_limits
        if isinstance(given, dict):
            home = default.copy()
            for name, v in given.items():
                if name not in self.joint_names:
                    raise UnknownNameError("joint in home", name, self.joint_names, f"of {self.path}")
                home[self.joint_names.index(name)] = v if _real(v) else np.nan
        else:
            try:
                home = np.array([v if _real(v) else np.nan for v in given], dtype=float)
            except TypeError:
                raise InputError(f"home must be {self.dof} numbers or a mapping joint -> value, got {given!r}") from None
            if home.shape != (self.dof,):
                raise InputError(f"home must have {self.dof} values (joints {', '.join(self.joint_names)}), "
                                 f"got {len(home)}")
        if not np.all(np.isfinite(home)):
            raise InputError(f"home must be finite numbers, got {given!r}")
        out = np.flatnonzero((home < lim[:, 0] - 1e-12) | (home > lim[:, 1] + 1e-12))
        if len(out):
            i = int(out[0])
            raise InputError(f"home: joint {self.joint_names[i]!r} = {home[i]:.6g} is outside its limits "
                             f"[{lim[i, 0]:.6g}, {lim[i, 1]:.6g}]")
        notes.append(f"home as given: {_vec(home)}")
        return home

    def _velocity_limits(self, urdf_velocity: dict[str, float], notes: list[str]) -> np.ndarray:
        m = self.model
        vel = np.full(self.dof, DEFAULT_VELOCITY_LIMIT)
        vid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, "velocity_limits")
        if vid >= 0:
            if m.numeric_size[vid] != self.dof:
                raise ModelError(f"robot model {self.path}: custom numeric 'velocity_limits' has "
                                 f"{int(m.numeric_size[vid])} values; the robot has {self.dof} "
                                 f"joint{'s' if self.dof != 1 else ''}")
            adr = m.numeric_adr[vid]
            vel = np.array(m.numeric_data[adr:adr + self.dof], dtype=float)
            if not (np.all(np.isfinite(vel)) and np.all(vel > 0)):
                raise ModelError(f"robot model {self.path}: custom numeric 'velocity_limits' must be "
                                 f"positive and finite, got {vel.tolist()}")
        elif urdf_velocity:
            missing = []
            for i, n in enumerate(self.joint_names):
                if n in urdf_velocity:
                    vel[i] = urdf_velocity[n]
                else:
                    missing.append(n)
            if missing:
                notes.append(f"no velocity limit for {', '.join(missing)}: {DEFAULT_VELOCITY_LIMIT:.4g} assumed")
        vel.setflags(write=False)
        return vel

    def _middle(self) -> np.ndarray:
        """The middle of each joint's range; 0 for a joint without limits."""
        m = self.model
        home = np.zeros(self.dof)
        for i, j in enumerate(self.joint_ids):
            if m.jnt_limited[j]:
                home[i] = 0.5 * (self.joint_limits[i, 0] + self.joint_limits[i, 1])
        return home

    def _off_singular(self, J: np.ndarray, notes: list[str]) -> np.ndarray:
        """Home when the model has no keyframe: the middle of the ranges, or, when the task Jacobian is
        singular there (a stretched arm), the first of a few deterministic nudges that is not."""
        home = self.home.copy()
        rows = list(self.task_rows)
        if _conditioned(J[rows]):
            notes.append(f"no 'home' keyframe: home is the middle of each joint's range (0 for a joint "
                         f"without limits): {_vec(home)}")
            return home
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        span = np.where(np.array(self.continuous), 1.0, hi - lo)
        sign = np.where(np.arange(self.dof) % 2 == 0, 1.0, -1.0)
        for k in (0.1, 0.2, -0.1, -0.2, 0.3):
            cand = np.clip(home + k * sign * span, lo, hi)
            self.home = cand
            if _conditioned(self._home_jacobian()[rows]):
                notes.append(f"no 'home' keyframe, and the middle of the joint ranges {_vec(home)} is a singular "
                             f"configuration; home moved to {_vec(cand)}")
                return cand
        self.home = home
        notes.append(f"no 'home' keyframe: home is the middle of each joint's range {_vec(home)}, a singular "
                     "configuration (no nearby regular one was found)")
        return home

    def _task_rows(self, J, task_rows, position_only, file_rows, notes) -> tuple[int, ...]:
        """The task: ``task_rows`` when given, else what the file says (or the built-in's rows), adjusted
        by ``position_only``; without either, the full pose from 6 joints, position (planar when every
        joint turns about world z) below."""
        if task_rows is not None:
            return _check_rows(task_rows, "task_rows")
        if file_rows is None:
            file_rows = self._file_rows()
        guessed = self._guess_task_rows(J) if file_rows is None else file_rows
        if position_only is None:
            if file_rows is None and self.dof < 6:
                notes.append(f"{self.dof} joint{'s' if self.dof != 1 else ''} (fewer than 6): a position-only "
                             "task (position_only=False for the full pose)")
            return guessed
        if position_only:
            pos = tuple(r for r in guessed if r < 3)
            if len(pos) == len(guessed) and file_rows is None:
                return guessed
            return pos or POSITION_ROWS
        if any(r >= 3 for r in guessed):
            return guessed
        return POSE_ROWS

    def _file_rows(self) -> tuple[int, ...] | None:
        """The task rows a custom numeric ``task_rows`` in the MJCF states, else None."""
        m = self.model
        nid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, "task_rows")
        if nid < 0:
            return None
        adr, n = int(m.numeric_adr[nid]), int(m.numeric_size[nid])
        data = np.asarray(m.numeric_data[adr:adr + n], dtype=float)
        if not np.all(data == np.round(data)):
            raise ModelError(f"robot model {self.path}: custom numeric 'task_rows' must be integers 0..5, "
                             f"got {data.tolist()}")
        try:
            return _check_rows([int(x) for x in data], "custom numeric 'task_rows'")
        except InputError as e:
            raise ModelError(f"robot model {self.path}: {e}") from None

    def _home_jacobian(self) -> np.ndarray:
        """The site's Jacobian (6, dof) at home; ModelError when the pose or Jacobian is not finite.

        Computed on a scratch MjData, not through :class:`Kinematics`, which reads the task rows
        that this Jacobian decides.
        """
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[list(self.qpos_adr)] = self.home
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jac = np.zeros((6, m.nv))
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], self.site_id)
        J = jac[:, list(self.dof_adr)]
        pose = np.concatenate((d.site_xpos[self.site_id], d.site_xmat[self.site_id]))
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(J))):
            raise ModelError(f"robot model {self.path}: the end-effector pose or Jacobian at home is not finite "
                             "(are some lengths or masses too large?)")
        return J

    def _guess_task_rows(self, J: np.ndarray) -> tuple[int, ...]:
        """Planar when every joint is a hinge about world z at home (J the home Jacobian);
        position-only below 6 joints; the full pose from 6 joints up."""
        if self.dof >= 6:
            return POSE_ROWS
        if np.allclose(J[3:5], 0.0, atol=1e-12) and np.allclose(J[2], 0.0, atol=1e-12):
            return PLANAR_ROWS
        return POSITION_ROWS

    def spec(self) -> mujoco.MjSpec:
        """A copy of the ``mujoco.MjSpec`` the model was compiled from (joints locked, geometry kept or
        dropped as loaded): its compiled model has the joints, bodies and order of ``model``."""
        return self._spec.copy()

    @property
    def builtin(self) -> bool:
        """One of the built-in arms' model files."""
        return self.path.parent == MODELS and self.path.name in {s.file for s in BUILTIN.values()}

    def collision_spec(self) -> tuple[mujoco.MjSpec | None, list[str]]:
        """(the ``mujoco.MjSpec`` of the robot's collision geometry, or None without any; notes).

        An MJCF's own geoms (those whose contype or conaffinity is nonzero collide: see
        :mod:`robots.collision`); a URDF's ``<collision>`` elements, compiled with their meshes (its
        ``<visual>`` dropped) and the same joints locked, whatever ``geometry`` the robot was loaded with.
        """
        if self._collision_spec is not None:
            return self._collision_spec
        notes: list[str] = []
        spec = None
        if self.path.suffix.lower() == ".urdf":
            try:
                compiled = compile_model(self.path, self.ee_site, True, self._package_path, dict(self.locked),
                                         visual=False)
                spec = compiled.spec
                notes += [n for n in compiled.notes if "mesh" in n]
            except (ModelError, UnknownNameError) as e:
                notes.append(f"no collision model: its <collision> geometry cannot be loaded ({e})")
        elif self._geometry is False:
            notes.append("no collision model: loaded without geometry (geometry=False)")
        else:
            spec = self.spec()
        if spec is not None:
            n = sum(1 for g in spec.geoms if g.contype or g.conaffinity)
            if n == 0:
                notes.append("no collision geometry (no geom with a nonzero contype or conaffinity, no URDF "
                             "<collision>): collisions are not checked and the collision columns stay empty")
                spec = None
            else:
                src = "<collision> elements" if self.path.suffix.lower() == ".urdf" else "collision geoms"
                notes.append(f"collision model: the {n} {src} of {self.path.name}")
        self._collision_spec = (spec, notes)
        return self._collision_spec

    def forget_collision_models(self) -> None:
        """Drop the collision models and geometry made so far (each holds MuJoCo buffers and refers back to
        the robot); the next :meth:`collision_model` makes them again."""
        self._collision_models = {}
        self._collision_spec = None

    def collision_model(self, scene=None):
        """The :class:`robots.collision.CollisionModel` of the robot (and of ``scene``, a
        :class:`robots.collision.Scene`), made once per scene. Pairs are excluded by the model's own
        ``<contact><exclude>``, the robot's SRDF (``srdf=``), and, for a user's model without an SRDF,
        the pairs in collision at home."""
        cm = self._collision_models.get(scene)
        if cm is None:
            from .collision import CollisionModel

            spec, notes = self.collision_spec()
            cm = CollisionModel(self, spec, scene, self.srdf, notes,
                                exclude_home=not self.builtin and self.srdf is None)
            self._collision_models[scene] = cm
        return cm

    def kinematics(self) -> Kinematics:
        """A new MuJoCo-backed kinematics object (one MjData of its own)."""
        return Kinematics(self)

    @cached_property
    def _chain(self) -> Chain:
        return Chain(self.model, self.site_id, self.qpos_adr)

    def chain(self) -> Chain:
        """The hierarchical link model, the second implementation of the kinematics."""
        return self._chain

    def random_q(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Configurations drawn uniformly within the joint limits: (dof,) or (n, dof)."""
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        size = (self.dof,) if n is None else (n, self.dof)
        return rng.uniform(lo, hi, size=size)

    def __repr__(self):
        return f"Robot({self.name!r}, dof={self.dof})"


def load(name_or_path: str | os.PathLike, ee_site: str = "ee", task_rows=None, *,
         position_only: bool | None = None, geometry: bool | None = None, package_path=None,
         home=None, lock=None, srdf=None) -> Robot:
    """Load a built-in robot by name, or any MJCF or URDF file by path.

    What loading changed or assumed is in ``robot.notes`` (see :mod:`robots.loading`); nothing is
    printed and no warning is issued.

    Args:
        name_or_path: a built-in name (see :func:`names`) or a path to a .xml or .urdf file.
        ee_site: the end-effector site; in a URDF it may name a link, whose frame origin is then the
            end effector.
        task_rows: the task rows, e.g. (0, 1, 2, 5) for position and yaw (see :class:`Kinematics`).
        position_only: None: the file's task (a custom numeric ``task_rows`` in an MJCF, a built-in's
            own), else the full pose from 6 joints and position below; True: the position rows only;
            False: a task with the rotation (the file's, else the full pose).
        geometry: keep visual and collision geometry (None: a URDF drops it, an MJCF keeps it).
        package_path: where ``package://`` meshes are found when ``geometry=True``: a folder of
            packages, a sequence of them, or a mapping package name -> folder (``ROS_PACKAGE_PATH``
            and the folders above the URDF are searched after it).
        home: the home configuration instead of the model's: dof values, or a mapping joint name ->
            value (the other joints keep theirs); inside the joint limits.
        lock: joints to lock besides those off the end effector's chain: names (each locked at its
            keyframe value, else its reference, as off-chain joints are), or a mapping name -> value.
        srdf: an SRDF file whose ``<disable_collisions>`` pairs the collision model does not check
            (:meth:`Robot.collision_model`).

    Raises:
        InputError: ``name_or_path`` is neither a string nor a path; ``task_rows`` are not distinct
            integers 0..5.
        UnknownNameError: the name is not a built-in robot, or the site does not exist.
        ModelError: the file is missing, is not UTF-8, or MuJoCo cannot compile it; a mesh is missing;
            it has ball or free joints or none; no joint moves the site; a kinematic constant, the home
            keyframe or the ``velocity_limits`` numeric is not finite (or the latter not positive, or of
            the wrong size).
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise InputError(f"robot must be a name or a path, got {name_or_path!r} "
                         f"(a {type(name_or_path).__name__}); known names: {', '.join(names())}")
    if position_only not in (None, True, False):
        raise InputError(f"position_only must be None, True or False, got {position_only!r}")
    text = os.fspath(name_or_path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    opts = dict(position_only=position_only, geometry=geometry, package_path=package_path, home=home, lock=lock,
                srdf=srdf)
    if isinstance(text, str) and text in BUILTIN:  # also Path("panda"), which is no file name either
        spec = BUILTIN[text]
        return Robot(spec.name, MODELS / spec.file, ee_site, task_rows, spec.description,
                     file_rows=spec.task_rows, **opts)
    path = Path(text)
    looks_like_file = path.suffix.lower() in (".xml", ".urdf", ".mjcf") or os.sep in text or "/" in text
    if not looks_like_file:
        raise UnknownNameError("robot", text, names())
    if path.is_dir():
        raise ModelError(f"robot model path is a directory, not a file: {text}")
    why = kind_problem(path)
    if why == "does not exist":
        raise ModelError(f"robot model file not found: {text}")
    if why:  # a FIFO (which would block the loader for ever), a link to /dev/zero, a link loop
        raise ModelError(f"robot model file {text} {why}")
    return Robot(file_stem(path), path, ee_site, task_rows, f"user model {path.name}", **opts)
