"""Model files as people have them: from an MJCF or URDF file to the compiled arm the benchmark uses.

:func:`compile_model` reads the file with MuJoCo's parser and edits the model before compiling it,
so that files written for other tools load, and says what it changed in a list of notes (strings,
kept on the robot as ``robot.notes``; nothing is printed and no warning is issued):

- Geometry. A URDF loads kinematics-only by default (``geometry=False``): its visual and collision
  geoms and their meshes are dropped, so ``package://`` paths that MuJoCo cannot open do not matter.
  With ``geometry=True`` the URDF's visual geoms are kept as well and every mesh path is resolved:
  ``package://pkg/rest`` is looked up in the folders of ``package_path`` (a folder, a sequence of
  folders, or a mapping from package name to folder), then of ``ROS_PACKAGE_PATH``, then in the URDF's
  folder and each folder above it (pybullet's convention); a relative path is taken from the URDF's
  folder. A mesh that cannot be found is a :class:`~robots.errors.ModelError` naming where it was
  looked for. An MJCF keeps its geometry unless ``geometry=False``.
- Inertia. A body that moves and has no mass (or, once the geometry is dropped, nothing to give it
  mass) gets a negligible one; principal moments that break MuJoCo's rule "A + B >= C" (or are
  negative) are replaced by their mean, a valid inertia of the same trace. Kinematics do not depend on
  either.
- Joints off the chain from the world to the end effector (fingers, other branches of a tree) are
  locked: the joint is removed and its body fixed at the joint's value in the ``home`` keyframe, or 0
  (the joint's reference) when that lies inside its range, else the range's nearer end. What refers
  to a locked joint goes with it: the fixed tendons that couple it (a gripper's), the actuators on it
  or on such a tendon, the equality constraints on either (a URDF ``mimic`` becomes one), the sensors
  of any of them, and their keyframe entries. ``lock`` locks more joints the same way (names), or at
  given values (a mapping name -> value).
- The end effector: ``ee_site`` names a site; in an MJCF it may name a body (a site is added at the
  body's frame) or a geom (a site at the geom's frame, on its body), in a URDF a link (a site at the
  link's frame origin).
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .errors import ModelError, UnknownNameError
from .files import kind_problem, read_regular

NEGLIGIBLE_MASS = 1e-3  # [kg], given to a moving body without mass
MAX_MODEL_BYTES = 64 << 20  # [bytes] the largest model file (and each file it includes) read
# The most links (URDF) or bodies (MJCF, its includes and replicates counted) a model may have. MuJoCo's
# compile time grows about as the cube of a chain's length (0.1 s at 300 links, 3 s at 1,000, half an hour
# at 10,000, without a line of output); a robot arm has tens.
MAX_LINKS = 500
_FILE_ATTRS = ("file", "fileback", "filedown", "filefront", "fileleft", "fileright", "fileup")
_ASSET_DIRS = {"mesh": "meshdir", "skin": "meshdir", "texture": "texturedir", "hfield": "assetdir",
               "model": "assetdir"}
NEGLIGIBLE_INERTIA = 1e-6  # [kg m^2]
MESH_FORMATS = (".stl", ".obj", ".msh")  # the mesh files MuJoCo reads
GENERIC_STEMS = ("scene", "robot", "model")  # file names that say nothing: the model's own name is used


def _model_name(path: Path) -> str:
    """The name a model file gives itself (an MJCF's ``<mujoco model>``, a URDF's ``<robot name>``), made
    fit for a label (spaces to "-", no ":" or "/"); "" when it has none or it cannot be read."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError, UnicodeDecodeError):
        return ""
    name = root.get("model" if root.tag == "mujoco" else "name" if root.tag == "robot" else "", "") or ""
    name = "-".join(name.replace(":", " ").replace("/", " ").split())
    return "" if name.lower() == "mujoco-model" else name  # MuJoCo's default name says nothing either


def file_stem(path) -> str:
    """What a model file is called in a run's labels: its stem, or, where the stem is generic (``scene``,
    ``robot``, ``model``: Menagerie's scene.xml, robosuite's robot.xml), the model's own name, else the
    name of its folder."""
    p = Path(path)
    if p.stem.lower() not in GENERIC_STEMS:
        return p.stem
    return _model_name(p) or p.parent.name or p.stem


@dataclass
class Compiled:
    """A compiled model and what loading it learnt.

    Attributes:
        model: the ``mujoco.MjModel``.
        site_id: the end-effector site's id.
        notes: what was changed or assumed, one sentence each.
        urdf_velocity: joint name -> the URDF's ``<limit velocity>`` [rad/s or m/s] (URDF only).
        locked: joint name -> the value it was locked at.
        spec: the edited ``mujoco.MjSpec`` the model was compiled from.
    """

    model: mujoco.MjModel
    site_id: int
    notes: list[str] = field(default_factory=list)
    urdf_velocity: dict[str, float] = field(default_factory=dict)
    locked: dict[str, float] = field(default_factory=dict)
    spec: object = None


def _one_line(msg) -> str:
    return " ".join(str(msg).split())


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _read_text(path: Path) -> str:
    raw = read_regular(path, MAX_MODEL_BYTES, ModelError, f"robot model file {path}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:  # MuJoCo would take the bytes, and names would not decode later
        line = raw[:e.start].count(b"\n") + 1
        raise ModelError(f"cannot load robot model {path}: not UTF-8 text (byte 0x{raw[e.start]:02x}, "
                         f"line {line})") from None


def _urdf_tree(text: str):
    try:
        return ET.fromstring(text)
    except ET.ParseError:
        return None


def _urdf_velocities(root) -> dict[str, float]:
    out = {}
    if root is None:
        return out
    for j in root.iter("joint"):
        lim = j.find("limit")
        if lim is None or j.get("name") is None:
            continue
        try:
            v = float(lim.get("velocity", "nan"))
        except ValueError:
            continue
        if math.isfinite(v) and v > 0:
            out[j.get("name")] = v
    return out


def _with_visuals(root, visual: bool = True) -> str:
    """The URDF text with a ``<mujoco><compiler discardvisual="false"/>`` so MuJoCo keeps its visuals
    (``visual=False``: ``discardvisual="true"``, its ``<collision>`` elements alone), mesh paths kept."""
    ext = root.find("mujoco")
    if ext is None:
        ext = ET.SubElement(root, "mujoco")
    comp = ext.find("compiler")
    if comp is None:
        comp = ET.SubElement(ext, "compiler")
    comp.set("discardvisual", "false" if visual else "true")
    comp.set("strippath", "false")
    return ET.tostring(root, encoding="unicode")


def _package_roots(package_path) -> tuple[dict[str, Path], list[Path]]:
    """(package name -> folder, folders holding packages) from ``package_path`` and ROS_PACKAGE_PATH."""
    named: dict[str, Path] = {}
    roots: list[Path] = []
    if isinstance(package_path, Mapping):
        named = {str(k): Path(v) for k, v in package_path.items()}
    elif isinstance(package_path, (str, os.PathLike)):
        roots.append(Path(package_path))
    elif package_path is not None:
        roots.extend(Path(p) for p in package_path)
    roots.extend(Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p)
    return named, roots


def resolve_mesh(uri: str, base: Path, package_path=None) -> tuple[Path | None, list[Path]]:
    """The file a URDF mesh ``filename`` names, and the places looked at.

    Args:
        uri: ``package://pkg/rest``, ``file:///abs``, an absolute or a relative path.
        base: the URDF's folder (relative paths, and pybullet's convention for packages).
        package_path: a folder, a sequence of folders, or a mapping package name -> folder.

    Returns:
        (the existing file or None, every candidate tried in order).
    """
    tried: list[Path] = []
    if uri.startswith("package://"):
        pkg, _, rest = uri[len("package://"):].partition("/")
        named, roots = _package_roots(package_path)
        if pkg in named:
            tried.append(named[pkg] / rest)
        for r in roots:
            tried.append(r / pkg / rest)
            if r.name == pkg:
                tried.append(r / rest)
        for folder in (base, *base.parents):
            tried.append(folder / pkg / rest)
    elif uri.startswith("file://"):
        tried.append(Path(uri[len("file://"):]))
    else:
        p = Path(uri)
        tried.append(p if p.is_absolute() else base / p)
    for t in tried:
        if t.is_file():
            return t.resolve(), tried
    return None, tried


@contextmanager
def _warnings_to(notes: list[str]):
    """Turn the warnings MuJoCo issues while compiling (say, about a mesh's texture) into notes."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        text = f"MuJoCo: {_one_line(w.message)}"
        if text not in notes:
            notes.append(text)


def _drop_geometry(spec: mujoco.MjSpec, notes: list[str], what: str) -> None:
    geoms, meshes = list(spec.geoms), list(spec.meshes)
    for g in geoms:
        spec.delete(g)
    for m in meshes:
        spec.delete(m)
    if geoms or meshes:
        notes.append(f"kinematics only: dropped the {what}'s {len(geoms)} geom{'s' if len(geoms) != 1 else ''} "
                     f"and {len(meshes)} mesh{'es' if len(meshes) != 1 else ''} (geometry=True keeps them)")


def _resolve_meshes(spec: mujoco.MjSpec, base: Path, package_path, notes: list[str]) -> None:
    spec.strippath = False
    spec.meshdir = ""
    found, unreadable = 0, []
    for m in list(spec.meshes):
        path, tried = resolve_mesh(m.file, base, package_path)
        if path is None:
            where = ", ".join(str(t) for t in tried)
            raise ModelError(f"mesh {m.file!r} not found (looked at {where}); pass package_path=, set "
                             "ROS_PACKAGE_PATH, or load with geometry=False")
        if path.suffix.lower() not in MESH_FORMATS:
            unreadable.append(m)
            continue
        m.file = str(path)
        found += 1
    if unreadable:
        names = {m.name for m in unreadable}
        for g in list(spec.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in names:
                spec.delete(g)
        for m in unreadable:
            spec.delete(m)
        notes.append(f"dropped {len(unreadable)} mesh{'es' if len(unreadable) != 1 else ''} in formats MuJoCo "
                     f"does not read (it reads {', '.join(MESH_FORMATS)})")
    if found:
        notes.append(f"geometry: {found} mesh file{'s' if found != 1 else ''} resolved")


def _inertia_matrix(b) -> np.ndarray:
    fi = np.asarray(b.fullinertia, dtype=float)
    if np.isfinite(fi[0]):
        xx, yy, zz, xy, xz, yz = fi
        return np.array(((xx, xy, xz), (xy, yy, yz), (xz, yz, zz)))
    return np.diag(np.asarray(b.inertia, dtype=float))


def _fix_inertia(spec: mujoco.MjSpec, notes: list[str]) -> None:
    for b in spec.bodies:
        if b.name == "world" and b.parent is None:
            continue
        moving = len(b.joints) > 0
        name = b.name or "(unnamed body)"
        if b.explicitinertial:
            if b.mass < mujoco.mjMINVAL:
                if moving:
                    _set_inertia(b, NEGLIGIBLE_MASS, NEGLIGIBLE_INERTIA)
                    notes.append(f"link {name!r} moves but has mass {_fmt(b.mass)}; given {NEGLIGIBLE_MASS} kg")
                continue
            e = np.linalg.eigvalsh(_inertia_matrix(b))
            if not np.all(np.isfinite(e)):
                continue  # refused later, naming the body
            a, bb, c = np.sort(e)
            tol = 1e-9 * max(abs(c), mujoco.mjMINVAL)
            if a < mujoco.mjMINVAL or a + bb < c - tol:
                mean = float(np.mean(e))
                if mean < mujoco.mjMINVAL:
                    mean = NEGLIGIBLE_INERTIA
                _set_inertia(b, b.mass, mean)
                notes.append(f"link {name!r}: principal moments of inertia ({_fmt(a)}, {_fmt(bb)}, {_fmt(c)}) "
                             f"break A + B >= C or positivity; replaced by their mean {_fmt(mean)} kg m^2")
        elif moving and not len(b.geoms):
            _set_inertia(b, NEGLIGIBLE_MASS, NEGLIGIBLE_INERTIA)
            notes.append(f"link {name!r} moves but has no inertial and no geometry; given {NEGLIGIBLE_MASS} kg")


def _set_inertia(b, mass: float, moment: float) -> None:
    b.explicitinertial = True
    b.mass = mass
    b.fullinertia = [math.nan, 0.0, 0.0, 0.0, 0.0, 0.0]
    b.inertia = [moment, moment, moment]
    b.iquat = [1.0, 0.0, 0.0, 0.0]


def _body_quat(spec: mujoco.MjSpec, b) -> np.ndarray:
    if b.alt.type == mujoco.mjtOrientation.mjORIENTATION_QUAT:
        q = np.asarray(b.quat, dtype=float)
    else:
        q = np.asarray(spec.resolve_orientation(spec.compiler.degree, spec.compiler.eulerseq, b.alt), dtype=float)
    return q / np.linalg.norm(q)


def _lock_joint(spec: mujoco.MjSpec, j, value: float, ref: float) -> None:
    """Fold joint j at ``value`` into its body's fixed frame (then the caller deletes it)."""
    from .spatial import matrix_to_quat, quat_to_matrix

    b = j.parent
    t = value - ref
    if t == 0.0:
        return
    q = _body_quat(spec, b)
    R = quat_to_matrix(q)
    p = np.asarray(b.pos, dtype=float)
    axis = np.asarray(j.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    if j.type == mujoco.mjtJoint.mjJNT_SLIDE:
        b.pos = p + R @ axis * t
        return
    K = np.array(((0, -axis[2], axis[1]), (axis[2], 0, -axis[0]), (-axis[1], axis[0], 0)))
    Rj = np.eye(3) + math.sin(t) * K + (1.0 - math.cos(t)) * K @ K
    anchor = np.asarray(j.pos, dtype=float)
    b.pos = p + R @ (anchor - Rj @ anchor)
    b.quat = matrix_to_quat(R @ Rj)
    b.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT  # the quaternion, not the alternative, counts


def _chain_bodies(site_body) -> set[str]:
    out, b = set(), site_body
    while b is not None:
        out.add(b.name)
        b = b.parent
    return out


def _lock_requests(spec: mujoco.MjSpec, lock, path: Path) -> dict[str, float | None]:
    """Joint name -> the value to lock it at (None: the default rule) from ``lock``: joint names, or a
    mapping joint name -> value [rad or m]; UnknownNameError for a joint the model does not have."""
    if lock is None:
        return {}
    if isinstance(lock, str):
        lock = [lock]
    pairs = lock.items() if isinstance(lock, Mapping) else ((name, None) for name in lock)
    known = [j.name for j in spec.joints if j.name]
    out: dict[str, float | None] = {}
    for name, value in pairs:
        if name not in known:
            raise UnknownNameError("joint to lock", name, known, f"in {path}")
        if value is not None:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ModelError(f"robot model {path}: joint {name!r} cannot be locked at {value!r}: "
                                 "give a finite number [rad or m]")
            value = float(value)
        out[name] = value
    return out


def _lock_off_chain(spec: mujoco.MjSpec, site_body, path: Path, notes: list[str],
                    requested: dict[str, float | None] | None = None) -> dict[str, float]:
    """Lock every joint whose body is not on the world-to-site path, and the ``requested`` ones
    (joint name -> value, or None for the default rule); returns joint name -> value."""
    requested = requested or {}
    on_chain = _chain_bodies(site_body)
    off = [j for j in spec.joints if j.parent.name not in on_chain or j.name in requested]
    if not off:
        return {}
    if len(off) == len(spec.joints):  # nothing would move: refused later, saying so
        if requested:
            raise ModelError(f"robot model {path}: locking {', '.join(sorted(requested))} leaves no joint "
                             "on the end effector's chain")
        return {}
    probe = spec.copy()
    _drop_geometry(probe, [], "")  # only its joints are read: no meshes to load twice, and so
    for b in probe.bodies:  # no geoms to give the moving bodies their mass
        if len(b.joints):
            _set_inertia(b, 1.0, 1.0)
    try:
        with _warnings_to(notes):
            m0 = probe.compile()
    except Exception as e:
        raise ModelError(f"cannot compile robot model {path}: {_one_line(e)}") from None
    key = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_KEY, "home")
    locked: dict[str, float] = {}
    drop_q: list[int] = []
    drop_v: list[int] = []
    for j in off:
        jid = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_JOINT, j.name) if j.name else -1
        if jid < 0 or int(m0.jnt_type[jid]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ModelError(f"robot model {path}: joint {j.name or '(unnamed)'!r} off the end effector's chain "
                             "is not a named hinge or slide; it cannot be locked")
        adr = int(m0.jnt_qposadr[jid])
        ref = float(m0.qpos0[adr])
        lo, hi = (float(v) for v in m0.jnt_range[jid])
        limited = bool(m0.jnt_limited[jid])
        asked = requested.get(j.name)
        if asked is not None:
            if limited and not lo <= asked <= hi:
                raise ModelError(f"robot model {path}: joint {j.name!r} cannot be locked at {_fmt(asked)}: "
                                 f"outside its range [{_fmt(lo)}, {_fmt(hi)}]")
            value, why = asked, ""
        elif key >= 0:
            value, why = float(m0.key_qpos[key, adr]), "its value in keyframe 'home'"
        else:
            value, why = ref, "its reference position" if ref else "its zero position"
        if limited and not lo <= value <= hi:
            value = lo if abs(value - lo) <= abs(value - hi) else hi
            why = "the nearer end of its range"
        _lock_joint(spec, j, value, ref)
        locked[j.name] = value
        drop_q.append(adr)
        drop_v.append(int(m0.jnt_dofadr[jid]))
        if j.name in requested:
            notes.append(f"joint {j.name!r} locked as asked at {_fmt(value)}" + ("" if asked is not None else f" ({why})"))
        else:
            notes.append(f"joint {j.name!r} is off the chain to the end effector: locked at {_fmt(value)} ({why})")
    names = set(locked)
    dropped_act, kept_act = _drop_dependents(spec, m0, names, notes)
    keep_q = [i for i in range(m0.nq) if i not in drop_q]
    keep_v = [i for i in range(m0.nv) if i not in drop_v]
    keep_u = [i for i in range(m0.nu) if i not in dropped_act]
    keep_a = [int(m0.actuator_actadr[i]) + k for i in kept_act for k in range(int(m0.actuator_actnum[i]))]
    for k in spec.keys:
        if len(k.qpos) == m0.nq:
            k.qpos = np.asarray(k.qpos)[keep_q]
        if len(k.qvel) == m0.nv:
            k.qvel = np.asarray(k.qvel)[keep_v]
        if len(k.ctrl) == m0.nu:
            k.ctrl = np.asarray(k.ctrl)[keep_u]
        if m0.na and len(k.act) == m0.na:
            k.act = np.asarray(k.act)[keep_a]
    vel = next((n for n in spec.numerics if n.name == "velocity_limits"), None)
    if vel is not None and len(vel.data) == m0.njnt:  # one value per joint: the locked ones' go
        gone = {mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_JOINT, name) for name in locked}
        vel.data = [v for i, v in enumerate(vel.data) if i not in gone]
        vel.size = len(vel.data)
    for j in off:
        spec.delete(j)
    return locked


def _mjcf_root(path: Path, text: str):
    try:
        return ET.fromstring(text)
    except ET.ParseError:
        return None  # MuJoCo's parser reports it, with the line


def _scan_files(path: Path, root, main_dir: Path, seen: set, depth: int = 0) -> int:
    """Check every file an MJCF names (included files, meshes, textures, height fields, models) before MuJoCo
    opens it: each that exists must be a regular file (a FIFO would block MuJoCo for ever); included files are
    scanned in turn. Returns the bodies of the model, replicated ones counted as often as they are made.

    Raises:
        ModelError: a named file that is a FIFO, a device, a directory or a symbolic link loop; includes nested
            deeper than 32 or in a cycle; a file larger than MAX_MODEL_BYTES.
    """
    if depth > 32:
        raise ModelError(f"robot model {path}: includes nested deeper than 32 files (a cycle?)")
    dirs = {}
    for comp in root.iter("compiler"):
        for k in ("meshdir", "texturedir", "assetdir"):
            if comp.get(k) is not None:
                dirs[k] = comp.get(k)

    def candidates(tag: str, name: str) -> list[Path]:
        f = Path(name)
        if f.is_absolute():
            return [f]
        out = [path.parent / f, main_dir / f]
        sub = dirs.get(_ASSET_DIRS.get(tag, ""), dirs.get("assetdir"))
        if sub is not None:
            out = [main_dir / sub / f, path.parent / sub / f] + out
        return list(dict.fromkeys(out))

    for el in root.iter():
        for attr in _FILE_ATTRS:
            name = el.get(attr)
            if not name:
                continue
            for c in candidates(el.tag, name):
                why = kind_problem(c)
                if why and why != "does not exist":
                    raise ModelError(f"robot model {path}: the file of its <{el.tag} {attr}=\"{name}\"> ({c}) {why}")
    bodies = _count_bodies(root)
    for inc in root.iter("include"):
        name = inc.get("file")
        if not name:
            continue
        for c in candidates("include", name):
            if kind_problem(c):
                continue
            key = os.path.realpath(c)
            if key in seen:
                raise ModelError(f"robot model {path}: {c} includes itself (through {name!r})")
            sub = _mjcf_root(c, _read_text(c))
            if sub is not None:
                bodies += _scan_files(c, sub, main_dir, seen | {key}, depth + 1)
            break
    return bodies


def _count_bodies(el, times: int = 1) -> int:
    """Bodies under ``el``, each ``<replicate count=N>`` multiplying what it holds."""
    n = 0
    for child in el:
        k = times
        if child.tag == "replicate":
            try:
                k = times * max(1, int(child.get("count", "1")))
            except ValueError:
                pass
        n += (times if child.tag == "body" else 0) + _count_bodies(child, k)
    return n


def _check_size(path: Path, links: int, what: str) -> None:
    if links > MAX_LINKS:
        raise ModelError(f"robot model {path}: {links} {what}; ikbench loads models of at most {MAX_LINKS} (MuJoCo's "
                         f"compile time grows as about the cube of a chain's length; a robot arm has tens)")


def _urdf_ranges(root) -> dict[str, tuple[str, float, float]]:
    """joint name -> (type, lower, upper) of the revolute and prismatic joints of a URDF (absent: 0, the
    URDF's default)."""
    out = {}
    if root is None:
        return out
    for j in root.iter("joint"):
        kind, name = j.get("type"), j.get("name")
        if kind not in ("revolute", "prismatic") or name is None:
            continue
        lim = j.find("limit")
        try:
            lo = float(lim.get("lower", "0")) if lim is not None else 0.0
            hi = float(lim.get("upper", "0")) if lim is not None else 0.0
        except ValueError:
            continue  # MuJoCo's parser reports it
        out[name] = (kind, lo, hi)
    return out


def _check_ranges(spec: mujoco.MjSpec, site_body, path: Path, root, lock) -> None:
    """ModelError for a joint on the end effector's chain whose range is inverted or empty: MuJoCo quietly
    makes such a joint unlimited, and the run would benchmark an arm with a joint the file does not have."""
    on_chain = _chain_bodies(site_body)
    locked = set(lock if isinstance(lock, (list, tuple, set, Mapping)) else [lock] if lock else [])
    urdf = _urdf_ranges(root) if root is not None else None
    for j in spec.joints:
        if j.parent.name not in on_chain or not j.name or j.name in locked:
            continue
        if urdf is not None:
            if j.name not in urdf:
                continue
            kind, lo, hi = urdf[j.name]
            where = f"{kind} joint {j.name!r} has lower {_fmt(lo)} and upper {_fmt(hi)}"
        else:
            if j.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE) \
                    or j.limited == mujoco.mjtLimited.mjLIMITED_FALSE:
                continue
            lo, hi = (float(v) for v in j.range)
            if lo == hi == 0.0:  # MuJoCo's default: no range given, the joint is unlimited
                continue
            where = f"joint {j.name!r} has range=\"{_fmt(lo)} {_fmt(hi)}\""
        if lo > hi:
            raise ModelError(f"robot model {path}: {where}: the lower limit is above the upper one; write "
                             f"them in order (MuJoCo would silently make the joint unlimited)")
        if lo == hi:
            raise ModelError(f"robot model {path}: {where}: equal limits, so the joint cannot move; give its "
                             f"range, make it continuous, or lock it (lock = [{j.name!r}])")
def _drop_dependents(spec: mujoco.MjSpec, m0: mujoco.MjModel, joints: set[str],
                     notes: list[str]) -> tuple[list[int], list[int]]:
    """Delete from ``spec`` what refers to the locked ``joints`` (m0: the model before locking, whose
    element order is the spec's): fixed tendons through them, actuators on them or on those tendons,
    equality constraints on either, and the sensors of all of these. Returns (the dropped actuators'
    indices, the kept ones'), in compiled order."""
    jids = {mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joints}
    tendons = list(spec.tendons)  # compiled in this order
    gone_t: set[str] = set()
    gone_t_ids: list[int] = []
    for t in range(m0.ntendon):
        adr, num = int(m0.tendon_adr[t]), int(m0.tendon_num[t])
        through = [int(m0.wrap_objid[w]) for w in range(adr, adr + num)
                   if int(m0.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT)]
        if any(j in jids for j in through):
            gone_t_ids.append(t)
            gone_t.add(tendons[t].name)
    for t in gone_t_ids:
        name = tendons[t].name or f"#{t}"
        spec.delete(tendons[t])
        notes.append(f"tendon {name!r} through a locked joint removed")
    dropped, kept, gone_a = [], [], set()
    for i, a in enumerate(list(spec.actuators)):  # compiled in this order
        on_tendon = int(a.trntype) == int(mujoco.mjtTrn.mjTRN_TENDON)
        if (a.target in joints and not on_tendon) or (on_tendon and a.target in gone_t):
            dropped.append(i)
            gone_a.add(a.name)
            notes.append(f"actuator {a.name or f'#{i}'!r} on a locked {'tendon' if on_tendon else 'joint'} removed")
            spec.delete(a)
        else:
            kept.append(i)
    gone_t.discard("")
    gone_a.discard("")
    for e in list(spec.equalities):
        refs = joints if int(e.type) == int(mujoco.mjtEq.mjEQ_JOINT) else \
            gone_t if int(e.type) == int(mujoco.mjtEq.mjEQ_TENDON) else set()
        hit = next((n for n in (e.name1, e.name2) if n and n in refs), None)
        if hit is not None:
            what = "joint" if refs is joints else "tendon"
            spec.delete(e)
            notes.append(f"equality constraint on locked {what} {hit!r} removed")
    by_kind = {int(mujoco.mjtObj.mjOBJ_JOINT): joints, int(mujoco.mjtObj.mjOBJ_TENDON): gone_t,
               int(mujoco.mjtObj.mjOBJ_ACTUATOR): gone_a}
    for s in list(spec.sensors):
        if s.objname and s.objname in by_kind.get(int(s.objtype), ()):
            notes.append(f"sensor {s.name or s.objname!r} of a removed element removed")
            spec.delete(s)
    return dropped, kept


def _ee_frame(spec: mujoco.MjSpec, ee_site: str, path: Path, urdf: bool, notes: list[str]):
    """The body that carries the end effector, adding a site named ``ee_site`` where the name is a body
    (at its frame) or, in an MJCF, a geom (at the geom's frame); UnknownNameError listing the names
    that would do."""
    site_names = [s.name for s in spec.sites if s.name]
    if ee_site in site_names:
        return spec.site(ee_site).parent
    body = spec.body(ee_site) if ee_site else None
    if body is not None and body.name == ee_site and body.name != "world":
        body.add_site(name=ee_site, pos=[0.0, 0.0, 0.0])
        if not urdf:
            notes.append(f"end effector: body {ee_site!r}, at its frame (a site added there)")
        return body
    geom = None if urdf or not ee_site else spec.geom(ee_site)
    if geom is not None and geom.name == ee_site:
        probe = spec.copy()
        try:
            with _warnings_to([]):
                m = probe.compile()
        except Exception as e:
            raise ModelError(f"cannot compile robot model {path}: {_one_line(e)}") from None
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, ee_site)
        geom.parent.add_site(name=ee_site, pos=m.geom_pos[g].tolist(), quat=m.geom_quat[g].tolist())
        notes.append(f"end effector: geom {ee_site!r}, at its frame on body {geom.parent.name!r} (a site added there)")
        return geom.parent
    where = f"in {path}"
    bodies = [b.name for b in spec.bodies if b.name and b.name != "world"]
    if urdf:
        raise UnknownNameError("ee_site", ee_site, site_names + bodies, where)
    geoms = [g.name for g in spec.geoms if g.name]
    raise UnknownNameError("ee_site", ee_site, sorted(set(site_names + bodies + geoms)), where)


def compile_model(path: Path, ee_site: str, geometry: bool | None = None, package_path=None,
                  lock=None, visual: bool = True) -> Compiled:
    """Read, adjust (see the module docstring) and compile an MJCF or URDF file.

    Args:
        path: the model file.
        ee_site: the end-effector site; in a URDF it may name a link.
        geometry: keep the geometry (None: a URDF drops it, an MJCF keeps it).
        package_path: where ``package://`` meshes are looked up (with ``geometry=True``).
        lock: joints to lock besides those off the chain: names (each locked by the same rule), or a
            mapping joint name -> value [rad or m].
        visual: with ``geometry``, a URDF keeps its ``<visual>`` elements too (False: its ``<collision>``
            elements alone, the collision geometry of :meth:`robots.Robot.collision_spec`).

    Raises:
        UnknownNameError: no site, body or geom (in a URDF, no link) named ``ee_site``; a joint to lock
            that the model does not have.
        ModelError: the file is not UTF-8, MuJoCo cannot parse or compile it, a mesh is missing, or a
            joint off the chain cannot be locked.
    """
    text = _read_text(path)
    urdf = path.suffix.lower() == ".urdf"
    if urdf:
        tree = _urdf_tree(text)
        if tree is not None:
            _check_size(path, sum(1 for _ in tree.iter("link")), "links")
    else:
        tree = _mjcf_root(path, text)
        if tree is not None:
            _check_size(path, _scan_files(path, tree, path.parent, {os.path.realpath(path)}), "bodies")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # MuJoCo raises ValueError with "XML Error: ... line N"
        raise ModelError(f"cannot load robot model {path}: {_one_line(e)}") from None
    notes: list[str] = []
    root = _urdf_tree(text) if urdf else None
    if geometry is None:
        geometry = not urdf
    if urdf and geometry and root is not None:
        spec = mujoco.MjSpec.from_string(_with_visuals(root, visual))
        spec.modelfiledir = str(path.parent)
    if not geometry:
        _drop_geometry(spec, notes, "URDF" if urdf else "MJCF")
    elif urdf:
        _resolve_meshes(spec, path.parent, package_path, notes)
    site_body = _ee_frame(spec, ee_site, path, urdf, notes)
    _check_ranges(spec, site_body, path, root if urdf else None, lock)
    _fix_inertia(spec, notes)
    locked = _lock_off_chain(spec, site_body, path, notes, _lock_requests(spec, lock, path))
    try:
        with _warnings_to(notes):
            model = spec.compile()
    except Exception as e:
        raise ModelError(f"cannot compile robot model {path}: {_one_line(e)}") from None
    try:  # an included file may still carry names that are not UTF-8
        bytes(model.names).decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError(f"cannot load robot model {path}: a name in it (or in a file it includes) "
                         "is not UTF-8 text") from None
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, ee_site)
    return Compiled(model, site, notes, _urdf_velocities(root), locked, spec)
