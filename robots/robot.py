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
from .kinematics import Kinematics

MODELS = Path(__file__).resolve().parent / "models"

POSE_ROWS = (0, 1, 2, 3, 4, 5)
POSITION_ROWS = (0, 1, 2)
PLANAR_ROWS = (0, 1)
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
        RobotSpec("iiwa7", "iiwa7.xml", POSE_ROWS, "KUKA LBR iiwa 7 R800, kinematics of pybullet_data's model"),
    )
}


def names() -> list[str]:
    """The built-in robots' names, sorted."""
    return sorted(BUILTIN)


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split())


def _compile(path: Path, ee_site: str) -> tuple[mujoco.MjModel, int]:
    """Compile an MJCF or URDF file; for a URDF, ``ee_site`` may name a link (a site is added there)."""
    try:
        path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:  # MuJoCo would take the bytes, and names would not decode later
        raw = path.read_bytes()
        line = raw[:e.start].count(b"\n") + 1
        raise ModelError(f"cannot load robot model {path}: not UTF-8 text (byte 0x{raw[e.start]:02x}, "
                         f"line {line})") from None
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # MuJoCo raises ValueError with "XML Error: ... line N"
        raise ModelError(f"cannot load robot model {path}: {_one_line(e)}") from None
    site_names = [s.name for s in spec.sites if s.name]
    if ee_site not in site_names:
        body = spec.body(ee_site) if path.suffix.lower() == ".urdf" else None
        if body is None:
            where = f"in {path}"
            if path.suffix.lower() == ".urdf":
                links = [b.name for b in spec.bodies if b.name and b.name != "world"]
                raise UnknownNameError("ee_site", ee_site, site_names + links, where)
            raise UnknownNameError("ee_site", ee_site, site_names, where)
        body.add_site(name=ee_site, pos=[0.0, 0.0, 0.0])
    try:
        model = spec.compile()
    except Exception as e:
        raise ModelError(f"cannot compile robot model {path}: {_one_line(e)}") from None
    try:  # an included file may still carry names that are not UTF-8
        bytes(model.names).decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError(f"cannot load robot model {path}: a name in it (or in a file it includes) "
                         "is not UTF-8 text") from None
    return model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, ee_site)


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
        dof: number of joints (hinge or slide).
        joint_limits: (dof, 2) [rad or m], read-only.
        velocity_limits: (dof,) [rad/s or m/s], read-only.
        home: (dof,) a comfortable configuration inside the limits, read-only.
        model: the ``mujoco.MjModel``.
        path: the model file.
        ee_site: the end-effector site's name.
        task_rows: rows of the Jacobian the task uses (see :class:`Kinematics`).
    """

    def __init__(self, name: str, path: Path, ee_site: str = "ee", task_rows=None, description: str = ""):
        self.name = name
        self.path = Path(path)
        self.ee_site = ee_site
        self.description = description
        self.model, self.site_id = _compile(self.path, ee_site)
        m = self.model
        joints = [j for j in range(m.njnt) if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]
        if len(joints) != m.njnt:
            raise ModelError(f"robot model {self.path} has ball or free joints; only hinge and slide joints are supported")
        if not joints:
            raise ModelError(f"robot model {self.path} has no joints")
        self.joint_ids = tuple(joints)
        self.joint_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in joints)
        self.qpos_adr = tuple(int(m.jnt_qposadr[j]) for j in joints)
        self.dof_adr = tuple(int(m.jnt_dofadr[j]) for j in joints)
        self.dof = len(joints)
        lim = np.empty((self.dof, 2))
        for i, j in enumerate(joints):
            if m.jnt_limited[j]:
                lim[i] = m.jnt_range[j]
            else:
                w = UNLIMITED_HINGE if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) else UNLIMITED_SLIDE
                lim[i] = (-w, w)
        lim.setflags(write=False)
        self.joint_limits = lim
        _check_finite(m, self.path)
        b = int(m.site_bodyid[self.site_id])
        site_body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}"
        while b != 0 and m.body_jntnum[b] == 0:
            b = int(m.body_parentid[b])
        if b == 0:  # its Jacobian would be zero everywhere: no target could ever be reached
            raise ModelError(f"robot model {self.path}: no joint moves the end-effector site {ee_site!r} "
                             f"(it is fixed to body {site_body!r})")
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
        vel.setflags(write=False)
        self.velocity_limits = vel
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        home = np.array(m.key_qpos[key][list(self.qpos_adr)] if key >= 0 else m.qpos0[list(self.qpos_adr)], dtype=float)
        if not np.all(np.isfinite(home)):
            raise ModelError(f"robot model {self.path}: keyframe 'home' has a non-finite qpos {home.tolist()}")
        home = np.clip(home, lim[:, 0], lim[:, 1])
        home.setflags(write=False)
        self.home = home
        J = self._home_jacobian()
        if task_rows is None:
            task_rows = self._guess_task_rows(J)
        self.task_rows = tuple(task_rows)
        self.position_only = len(self.task_rows) < 6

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


def load(name_or_path: str | os.PathLike, ee_site: str = "ee", task_rows=None) -> Robot:
    """Load a built-in robot by name, or any MJCF or URDF file by path.

    Args:
        name_or_path: a built-in name (see :func:`names`) or a path to a .xml or .urdf file.
        ee_site: the end-effector site; in a URDF it may name a link, at whose origin a site is added.
        task_rows: override the task rows (see :class:`Kinematics`).

    Raises:
        InputError: ``name_or_path`` is neither a string nor a path.
        UnknownNameError: the name is not a built-in robot, or the site does not exist.
        ModelError: the file is missing, is not UTF-8, or MuJoCo cannot compile it; it has ball or free
            joints or none; no joint moves the site; a kinematic constant, the home keyframe or the
            ``velocity_limits`` numeric is not finite (or the latter not positive, or of the wrong size).
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise InputError(f"robot must be a name or a path, got {name_or_path!r} "
                         f"(a {type(name_or_path).__name__}); known names: {', '.join(names())}")
    text = os.fspath(name_or_path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if isinstance(text, str) and text in BUILTIN:  # also Path("panda"), which is no file name either
        spec = BUILTIN[text]
        return Robot(spec.name, MODELS / spec.file, ee_site, spec.task_rows if task_rows is None else task_rows,
                     spec.description)
    path = Path(text)
    looks_like_file = path.suffix.lower() in (".xml", ".urdf", ".mjcf") or os.sep in text or "/" in text
    if not looks_like_file:
        raise UnknownNameError("robot", text, names())
    if path.is_dir():
        raise ModelError(f"robot model path is a directory, not a file: {text}")
    if not path.is_file():
        raise ModelError(f"robot model file not found: {text}")
    return Robot(path.stem, path, ee_site, task_rows, f"user model {path.name}")
