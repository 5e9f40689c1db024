"""URDF written from a robot's :class:`~robots.Chain`: the same kinematics, for the peers that read URDF.

pybullet, ikpy, pinocchio (and so pink) and the Robotics Toolbox load robots from URDF; the
built-in arms are MJCF. :func:`to_urdf` writes the URDF from the chain MuJoCo compiled, so
the two descriptions cannot drift: every number is written with ``repr``, which round-trips
a float exactly, and rotations as URDF ``rpy`` (R = Rz(yaw) Ry(pitch) Rx(roll)).

Mapping, link by link (see :class:`robots.chain.Link`):

- the world is the link ``base``; every chain link becomes a URDF link of the same name
  (``body:k`` for the k-th extra joint of a body becomes ``body_k``);
- a hinge becomes a ``revolute`` joint (``continuous`` when the MJCF leaves it unlimited),
  a slide a ``prismatic`` one, named after the MuJoCo joint, with the fixed offset
  (pos, R) as its origin and the same axis; ``limit`` holds ``robot.joint_limits``, the
  velocity limit and the actuator's force range (0 when the MJCF gives none);
- a hinge whose axis does not pass through the link origin (MuJoCo's joint ``pos``) is
  written as the joint at the anchor, then a fixed joint back by -anchor;
- a body without joints becomes a ``fixed`` joint;
- the end-effector site becomes the link ``ee`` on a fixed joint ``ee_joint``;
- each body's mass and inertia go on the link whose frame is the body's frame; the other
  links of a body with several joints get a negligible 1e-9 kg (MuJoCo refuses massless
  moving bodies).

A joint with a nonzero reference (MuJoCo's ``ref``: it turns by q - qpos0) has no URDF
counterpart and is refused with :class:`~robots.errors.ModelError`.

The built-in arms' URDFs are generated once and shipped in ``robots/models/<name>.urdf``
(``python -m robots.urdf`` rewrites them; a test checks they equal the generator's output).
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import stat
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from .chain import FIXED, HINGE
from .errors import ModelError
from .spatial import quat_to_matrix

EE_LINK = "ee"
EE_JOINT = "ee_joint"
BASE_LINK = "base"
TINY_MASS = 1e-9  # [kg], for the extra links of a body with several joints
TINY_INERTIA = 1e-12  # [kg m^2]


def _f(x: float) -> str:
    """A float written so that parsing it gives back the same double (-0.0 written as 0.0)."""
    x = float(x)
    if not math.isfinite(x):
        raise ModelError(f"cannot write a non-finite value {x!r} to URDF")
    return repr(x + 0.0) if x != 0.0 else "0.0"


def _v(a) -> str:
    return " ".join(_f(x) for x in a)


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll, pitch, yaw [rad] of a rotation: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    R = np.asarray(R, dtype=float)
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: pitch = +-pi/2, put it all in yaw
        return np.array([0.0, pitch, math.atan2(-R[0, 1], R[1, 1])])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll, pitch, yaw [rad]: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _origin(p, R=None) -> str:
    rpy = np.zeros(3) if R is None else matrix_to_rpy(R)
    return f'<origin xyz="{_v(p)}" rpy="{_v(rpy)}"/>'


def _effort(model: mujoco.MjModel, j: int) -> float:
    """The joint's force limit [N m or N]: its actfrcrange, else its actuator's forcerange, else 0."""
    if model.jnt_actfrclimited[j]:
        return float(np.max(np.abs(model.jnt_actfrcrange[j])))
    for a in range(model.nu):
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == j \
                and model.actuator_forcelimited[a]:
            return float(np.max(np.abs(model.actuator_forcerange[a])))
    return 0.0


def to_urdf(robot) -> str:
    """The URDF text of a robot's kinematic chain from the world to its end-effector site.

    Args:
        robot: a :class:`robots.Robot`.

    Returns:
        The URDF document; loading it and asking for link ``ee`` gives the robot's
        end-effector pose at every q, as MuJoCo computes it from the MJCF.

    Raises:
        ModelError: a joint with a nonzero reference position, which URDF cannot express.
    """
    model = robot.model
    chain = robot.chain()
    used = {BASE_LINK, EE_LINK}

    def unique(name: str) -> str:
        name = name.replace(":", "_")
        out, k = name, 1
        while out in used:
            out, k = f"{name}_{k}", k + 1
        used.add(out)
        return out

    names = [unique(link.name) for link in chain.links]
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- {robot.name}: generated by robots.urdf from {robot.path.name}; do not edit, regenerate with",
        "     `python -m robots.urdf`. The kinematics equal the MJCF's to the last digit; efforts are the",
        "     MJCF's force limits (0 where it gives none); no geometry. -->",
        f'<robot name="{robot.name}">',
        f'  <link name="{BASE_LINK}"/>',
    ]
    # The body whose frame each link ends in: the last link made from that body gets its inertia.
    last_of_body: dict[str, int] = {}
    for i, link in enumerate(chain.links):
        last_of_body[link.name.split(":")[0]] = i
    joint_ids = robot.joint_ids
    for i, link in enumerate(chain.links):
        parent = BASE_LINK if link.parent < 0 else names[link.parent]
        child = names[i]
        body_link = child
        if link.joint == FIXED:
            lines.append(f'  <joint name="{child}_fixed" type="fixed">')
            lines.append(f'    <parent link="{parent}"/><child link="{child}"/>')
            lines.append(f"    {_origin(link.pos, link.R)}")
            lines.append("  </joint>")
        else:
            j = joint_ids[link.qindex]
            jname = robot.joint_names[link.qindex]
            if link.q0 != 0.0:
                raise ModelError(f"joint {jname!r} of {robot.path.name} has reference position {link.q0!r}; "
                                 "URDF joints turn from 0, so it cannot be written as URDF")
            lo, hi = robot.joint_limits[link.qindex]
            limited = bool(model.jnt_limited[j])
            if link.joint == HINGE:
                kind = "revolute" if limited else "continuous"
            else:
                kind = "prismatic"
            offset = link.joint == HINGE and bool(np.any(link.anchor != 0.0))
            if offset:  # the joint frame sits on the axis; the body frame is -anchor from it
                child = unique(f"{names[i]}_axis")
                origin = _origin(link.pos + link.R @ link.anchor, link.R)
            else:
                origin = _origin(link.pos, link.R)
            lines.append(f'  <joint name="{jname}" type="{kind}">')
            lines.append(f'    <parent link="{parent}"/><child link="{child}"/>')
            lines.append(f"    {origin}")
            lines.append(f'    <axis xyz="{_v(link.axis)}"/>')
            lim = f'lower="{_f(lo)}" upper="{_f(hi)}" ' if kind != "continuous" else ""
            lines.append(f'    <limit {lim}effort="{_f(_effort(model, j))}" '
                         f'velocity="{_f(robot.velocity_limits[link.qindex])}"/>')
            lines.append("  </joint>")
            if offset:
                lines.append(f'  <link name="{child}"/>')
                lines.append(f'  <joint name="{names[i]}_anchor" type="fixed">')
                lines.append(f'    <parent link="{child}"/><child link="{body_link}"/>')
                lines.append(f"    {_origin(-link.anchor)}")
                lines.append("  </joint>")
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link.name.split(":")[0])
        if last_of_body[link.name.split(":")[0]] == i and body >= 0 and model.body_mass[body] > 0:
            I = model.body_inertia[body]
            lines.append(f'  <link name="{body_link}">')
            lines.append("    <inertial>")
            lines.append(f"      {_origin(model.body_ipos[body], quat_to_matrix(model.body_iquat[body]))}")
            lines.append(f'      <mass value="{_f(model.body_mass[body])}"/>')
            lines.append(f'      <inertia ixx="{_f(I[0])}" ixy="0.0" ixz="0.0" iyy="{_f(I[1])}" iyz="0.0" '
                         f'izz="{_f(I[2])}"/>')
            lines.append("    </inertial>")
            lines.append("  </link>")
        elif link.joint != FIXED:
            # A moving link that is not a body's last (a body with several joints): MuJoCo refuses
            # massless moving bodies, so it gets a negligible mass; the kinematics do not see it.
            lines.append(f'  <link name="{body_link}">')
            lines.append("    <inertial>")
            lines.append(f"      {_origin(np.zeros(3))}")
            lines.append(f'      <mass value="{_f(TINY_MASS)}"/>')
            lines.append(f'      <inertia ixx="{_f(TINY_INERTIA)}" ixy="0.0" ixz="0.0" iyy="{_f(TINY_INERTIA)}" '
                         f'iyz="0.0" izz="{_f(TINY_INERTIA)}"/>')
            lines.append("    </inertial>")
            lines.append("  </link>")
        else:
            lines.append(f'  <link name="{body_link}"/>')
    last = names[-1] if chain.links else BASE_LINK
    lines.append(f'  <joint name="{EE_JOINT}" type="fixed">')
    lines.append(f'    <parent link="{last}"/><child link="{EE_LINK}"/>')
    lines.append(f"    {_origin(chain.site_pos, chain.site_R)}")
    lines.append("  </joint>")
    lines.append(f'  <link name="{EE_LINK}"/>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def shipped_path(name: str) -> Path:
    """Where the URDF of built-in robot ``name`` is shipped."""
    from .robot import MODELS

    return MODELS / f"{name}.urdf"


def urdf_path(robot) -> Path:
    """A URDF file of the robot, with its end effector as link ``ee``.

    The shipped file for a built-in arm; for any other robot the generated text, written
    once into a per-user temporary folder under a name made from its content hash.
    """
    from .robot import BUILTIN, MODELS

    spec = BUILTIN.get(robot.name)
    if spec is not None and robot.path == MODELS / spec.file and robot.ee_site == "ee" and not robot.locked:
        path = shipped_path(robot.name)
        if path.is_file():
            return path
    text = to_urdf(robot)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = _private_folder(Path(tempfile.gettempdir()) / f"ikbench-urdf-{os.getuid()}")
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", robot.name)  # a robot by path is named like dir/arm:ee
    path = folder / f"{stem}-{digest}.urdf"
    st = _lstat(path)
    if st is not None and stat.S_ISREG(st.st_mode) and path.read_text() == text:
        return path
    fd, tmp = tempfile.mkstemp(prefix=f".{stem}-", suffix=".tmp", dir=folder)  # a name no one could plant
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)  # a link or anything else at ``path`` is replaced, never written through
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _lstat(path: Path):
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None


def _private_folder(folder: Path) -> Path:
    """``folder`` (made if missing, 0700), only when it is a directory of this user that no one else may
    write: the temporary folder is shared, and another user's folder could hold a URDF of their making.

    Raises:
        ModelError: it is a link, not a directory, another user's, or writable by others.
    """
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
    except OSError as e:
        raise ModelError(f"cannot make the folder of generated URDFs {folder}: {e.strerror or e}") from None
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
        raise ModelError(f"the folder of generated URDFs {folder} is not a private directory of this user "
                         f"(a link, another user's, or writable by others); remove it")
    return folder


def write_builtin() -> list[Path]:
    """Regenerate the shipped URDFs of the built-in arms; returns the files written."""
    from .robot import load, names

    out = []
    for name in names():
        path = shipped_path(name)
        path.write_text(to_urdf(load(name)))
        out.append(path)
    return out


if __name__ == "__main__":
    for p in write_builtin():
        print(p, file=sys.stdout)
