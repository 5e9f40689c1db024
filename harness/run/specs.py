"""What a run's robots and solvers are: a built-in robot or a model file, a solver with its parameters.

A robot is a :class:`RobotRef`: a built-in name, or a model file (recorded by its absolute path, so
that every worker, local or on a Dask cluster, loads the same file) with its end-effector site or
link, and optionally a home configuration, joints to lock and where URDF meshes are found. Its
``label`` is its name in the CSVs: the built-in name, or the file's stem followed by ``:ee`` when
the end effector was named (``xarm6_robot:link6``); see :func:`unique_labels`.

A solver is a :class:`SolverSpec`: the registered solver it uses, the parameters given, and the
label it appears under in the CSVs (the name itself, the text of an inline variant such as
``dls(damping=0.05)``, or a benchmark file's ``label``).

Text forms (the CLI's, and a benchmark file's lists)::

    ur5e                     a built-in robot
    path/to/arm.xml:tool0    a model file, with its end-effector site (or URDF link)
    dls                      a solver, or a group: all, peers, own
    dls(damping=0.05, max_step=0.2)    a solver with parameters (TOML or Python literals)
"""

from __future__ import annotations

import ast
import hashlib
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import robots
import solvers
from robots.errors import IKBenchError, InputError, UnknownNameError, unknown_message
from robots.loading import file_stem

MODEL_SUFFIXES = (".xml", ".urdf", ".mjcf")
ROBOT_KEYS = ("label", "name", "path", "ee", "home", "lock", "package_path", "geometry", "srdf")
_INLINE = re.compile(r"^\s*([A-Za-z0-9_.+\-]+)\s*\((.*)\)\s*$", re.S)


def sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class RobotRef:
    """A robot of a run.

    Attributes:
        label: its name in the CSVs (and the trial seeds).
        name: the built-in robot's name, or None for a model file.
        path: the model file's absolute path, or None for a built-in robot.
        ee: the end-effector site (in a URDF, a link may be named); None: the model's ``ee`` site.
        home: a home configuration instead of the model's: dof values, or {joint: value}.
        lock: joints to lock: names, or {joint: value}.
        package_path: folders where a URDF's ``package://`` meshes are found.
        geometry: keep the geometry (None: robots.load's default, kinematics only for a URDF).
        srdf: an SRDF file's absolute path: its disabled collision pairs are not checked.
    """

    label: str
    name: str | None = None
    path: str | None = None
    ee: str | None = None
    home: list | dict | None = None
    lock: list | dict | None = None
    package_path: tuple[str, ...] = ()
    geometry: bool | None = None
    srdf: str | None = None

    @property
    def source(self) -> str:
        return self.name or self.path

    def load(self):
        """The robot, named by its label."""
        robot = robots.load(self.source, ee_site=self.ee or "ee", home=self.home, lock=self.lock,
                            package_path=list(self.package_path) or None, geometry=self.geometry, srdf=self.srdf)
        robot.name = self.label
        return robot

    def plain(self) -> bool:
        """A built-in robot as it is (its name says everything)."""
        return self.name is not None and self.label == self.name and self == RobotRef(self.name, self.name)

    def to_json(self):
        if self.plain():
            return self.name
        d = {"label": self.label}
        for k in ROBOT_KEYS[1:]:
            v = getattr(self, k)
            if v is not None and v != ():
                d[k] = list(v) if isinstance(v, tuple) else v
        return d

    @classmethod
    def from_json(cls, v) -> "RobotRef":
        if isinstance(v, RobotRef):
            return v
        if isinstance(v, str):
            ref = parse_robot(v)
            return ref if ref.name is not None else unique_labels([ref])[0]
        if isinstance(v, dict):
            unknown = sorted(set(v) - set(ROBOT_KEYS))
            if unknown:
                raise UnknownNameError("robot key", unknown[0], ROBOT_KEYS)
            kw = dict(v)
            kw["package_path"] = tuple(kw.get("package_path") or ())
            return cls(**kw)
        raise InputError(f"a robot must be a name, a path or a table, got {v!r}")


def split_ee(text: str) -> tuple[str, str | None]:
    """``"arm.urdf:tool0"`` -> ("arm.urdf", "tool0"); ``"ur5e"`` -> ("ur5e", None)."""
    base, sep, ee = text.rpartition(":")
    if sep and base and ee and "/" not in ee and os.sep not in ee:
        return base, ee
    return text, None


def looks_like_path(text: str) -> bool:
    return Path(text).suffix.lower() in MODEL_SUFFIXES or "/" in text or os.sep in text


def parse_robot(text: str, *, ee: str | None = None, package_path=(), **extra) -> RobotRef:
    """A robot from its text form (a name, or a path with an optional ``:ee``); the label of a file is
    its stem (and ``:ee``) until :func:`unique_labels` makes the labels of a run unique.

    Raises:
        UnknownNameError: neither a built-in robot nor a path.
        ModelError: a path that is not a file.
    """
    text = str(text).strip()
    base, given_ee = (text, None) if text in robots.BUILTIN else split_ee(text)
    if ee is not None and given_ee is not None and ee != given_ee:
        raise InputError(f"robot {text!r}: the end effector is given twice ({given_ee!r} and ee = {ee!r})")
    ee = ee if ee is not None else given_ee
    label = base + (f":{ee}" if ee else "")
    if base in robots.BUILTIN:
        return RobotRef(label, name=base, ee=ee, **extra)
    if not looks_like_path(base):
        raise UnknownNameError("robot", base, robots.names())
    p = Path(base).expanduser()
    if p.is_dir():
        raise robots.ModelError(f"robot model path is a directory, not a file: {base}")
    if not p.is_file():
        raise robots.ModelError(f"robot model file not found: {base}")
    pkg = tuple(str(Path(d).expanduser().resolve()) for d in package_path)
    if pkg and p.suffix.lower() == ".urdf" and extra.get("geometry") is None:
        extra["geometry"] = True  # meshes to find: the geometry is wanted
    return RobotRef(file_stem(p) + (f":{ee}" if ee else ""), path=str(p.resolve()), ee=ee, package_path=pkg,
                    **extra)


def _file_label(ref: RobotRef, depth: int) -> str:
    p = Path(ref.path)
    parts = p.parent.parts[len(p.parent.parts) - depth:] if depth else ()
    return "/".join((*parts, file_stem(p))) + (f":{ref.ee}" if ref.ee else "")


def unique_labels(refs, fixed=()) -> list[RobotRef]:
    """The refs, each once, labelled uniquely and stably: a file's label is its stem (:func:`file_stem`: the
    model's own name for a generic ``scene.xml``, ``robot.xml``, ``model.urdf``; with ``:ee``),
    prefixed with as many of its folders as it takes to differ from every other robot's label and
    from every built-in robot's name (so ``franka_panda/panda.urdf`` is ``franka_panda/panda``).
    Labels in ``fixed`` (indices of refs whose label was given) are kept as they are.

    Raises:
        InputError: two robots given the same label.
    """
    out: list[RobotRef] = []
    keep: list[bool] = []
    for i, r in enumerate(refs):
        same = next((k for k, o in enumerate(out) if _same_robot(o, r)), None)
        if same is None:
            out.append(r)
            keep.append(i in fixed)
        elif i in fixed:
            out[same], keep[same] = r, True
    depth = [0] * len(out)
    for _ in range(64):
        labels = [r.label if keep[i] or r.path is None else _file_label(r, depth[i]) for i, r in enumerate(out)]
        clash = [i for i, lab in enumerate(labels)
                 if labels.count(lab) > 1 or (out[i].path is not None and not keep[i]
                                              and lab.split(":")[0] in robots.BUILTIN)]
        movable = [i for i in clash if not keep[i] and out[i].path is not None
                   and depth[i] < len(Path(out[i].path).parent.parts)]
        if not movable:
            break
        for i in movable:
            depth[i] += 1
    for lab in labels:
        if labels.count(lab) > 1:
            raise InputError(f"two robots of the run are both named {lab!r}; give one another label")
    return [RobotRef(lab, *(getattr(r, k) for k in ROBOT_KEYS[1:])) for lab, r in zip(labels, out)]


def _same_robot(a: RobotRef, b: RobotRef) -> bool:
    return all(getattr(a, k) == getattr(b, k) for k in ROBOT_KEYS[1:])


def robot_record(ref: RobotRef, robot) -> dict:
    """run.json's record of one robot: where it came from (a file: its absolute path and sha256), its
    end effector, joints, home, locked joints and what loading changed or assumed (of the collision model:
    why a robot has none; what it is made of is in ``collision``)."""
    d = {"builtin": ref.name} if ref.name else {"path": ref.path, "sha256": sha256(ref.path)}
    cm = robot.collision_model()
    d.update(ee=robot.ee_site, dof=robot.dof, joints=list(robot.joint_names), home=[float(x) for x in robot.home],
             locked=dict(robot.locked), notes=list(robot.notes) + [n for n in cm.notes if n not in robot.notes and not cm.active],
             collision=cm.summary() if cm.active else None)
    if ref.package_path:
        d["package_path"] = list(ref.package_path)
    if ref.srdf:
        d["srdf"] = {"path": ref.srdf, "sha256": sha256(ref.srdf)}
    return d


def file_change(label: str, rec: dict) -> str:
    """"" when a robot's model file is as the run recorded it; else one line saying what changed."""
    path, old = rec.get("path"), rec.get("sha256")
    if not path or not old:
        return ""
    if not Path(path).is_file():
        return f"robot {label!r}: its model file {path} is gone"
    new = sha256(path)
    if new != old:
        return (f"robot {label!r}: its model file {path} changed since the run (sha256 {old[:12]} then, "
                f"{new[:12]} now)")
    return ""


# --- solvers ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class SolverSpec:
    """A solver of a run: ``use`` (a registered name) with ``params``, shown as ``label``."""

    label: str
    use: str
    params: dict = field(default_factory=dict)

    def cls(self):
        return solvers.get_class(self.use)

    def make(self):
        return solvers.make(self.use, **self.params)

    def to_json(self):
        if self.label == self.use and not self.params:
            return self.use
        return {"label": self.label, "use": self.use, "params": dict(self.params)}

    @classmethod
    def from_json(cls, v) -> "SolverSpec":
        if isinstance(v, SolverSpec):
            return v
        if isinstance(v, str):  # checked where the run is set up: a plugin may not be imported yet here
            return parse_solver(v, groups=False, check=False)[0]
        if isinstance(v, dict) and set(v) <= {"label", "use", "params"} and "use" in v:
            return cls(str(v.get("label") or v["use"]), str(v["use"]), dict(v.get("params") or {}))
        raise InputError(f"a solver must be a name or {{label, use, params}}, got {v!r}")


def literal(text: str):
    """A parameter value: a TOML or Python literal (number, string, true/false, inf, a list); a bare
    word is a string."""
    t = text.strip()
    try:
        return tomllib.loads(f"v = {t}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return ast.literal_eval(t)
    except (ValueError, SyntaxError):
        pass
    if t.lower() in ("inf", "+inf", "-inf"):
        return float(t)
    return t


def split_top(text: str, sep: str = ",", keep_empty: bool = False) -> list[str]:
    """``text`` split at ``sep`` outside parentheses, brackets and quotes; empty parts dropped (kept, as "",
    with ``keep_empty``)."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts if keep_empty or p.strip()]


MAX_INT_PARAM = 10**6  # the largest integer parameter of a solver (samples, restarts, iterations of a search)


def check_params(use: str, params: dict, what: str) -> None:
    """InputError (one line, naming ``what``) unless ``params`` are valid for solver ``use``; an integer
    parameter is at most MAX_INT_PARAM in size whatever its solver allows (a count of samples or restarts
    beyond it is no run that finishes)."""
    cls = solvers.get_class(use)
    spec = cls.param_spec()
    for k, v in params.items():
        if k not in spec:
            raise InputError(f"{what}: {unknown_message(f'parameter of solver {use!r}:', k, spec)}")
        if not spec[k].check(v):
            raise InputError(f"{what}: {k}={v!r} is invalid; valid: {spec[k].valid}")
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_INT_PARAM:
            raise InputError(f"{what}: {k}={v!r} is invalid; an integer parameter is at most {MAX_INT_PARAM}")
    try:
        cls(**params)
    except InputError as e:
        raise InputError(f"{what}: {e}") from None
    except Exception:  # noqa: BLE001 (a peer that cannot be built here is skipped by the plan, saying why)
        pass


def parse_solver(token: str, *, groups: bool = True, check: bool = True) -> list[SolverSpec]:
    """The solvers a token names: a name, a group (all, peers, own), or ``name(key=value, ...)``;
    with ``check``, the name must be registered and the parameters valid."""
    token = token.strip()
    m = _INLINE.match(token)
    if m is None and not check:
        return [SolverSpec(token, token)]
    if m is None:
        table = {"all": solvers.names, **solvers.GROUPS} if groups else {}
        if token in table:
            return [SolverSpec(n, n) for n in table[token]()]
        if token not in solvers.REGISTRY:
            raise UnknownNameError("solver", token, list(solvers.names()) + (sorted(table) if groups else []))
        return [SolverSpec(token, token)]
    use, inner = m.group(1), m.group(2)
    if check:
        solvers.get_class(use)
    params = {}
    if not inner.strip():
        raise InputError(f"solver {token!r}: no parameters between the parentheses; write {use!r} for its defaults")
    for item in split_top(inner, keep_empty=True):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key.isidentifier() or not value.strip():
            raise InputError(f"solver {token!r}: parameters are key=value, got {item!r}")
        if key in params:
            raise InputError(f"solver {token!r}: parameter {key!r} given twice")
        params[key] = literal(value)
    if check:
        check_params(use, params, f"solver {token!r}")
    return [SolverSpec(token, use, params)]


def _effective(spec: SolverSpec):
    """(use, every parameter with the defaults filled in) of a spec: what it runs."""
    try:
        defaults = {k: p.default for k, p in solvers.get_class(spec.use).param_spec().items()}
    except IKBenchError:
        defaults = {}
    return spec.use, repr(sorted({**defaults, **spec.params}.items()))


def unique_solvers(specs) -> tuple[SolverSpec, ...]:
    """Each spec once, in order.

    Raises:
        InputError: one label that names two different solvers, or two labels that name the same solver with
            the same parameters (``dls(damping=0.1)`` and ``dls(damping=0.10)``; ``dls`` and
            ``dls(damping=0.05)``, its default): the run would measure it twice under two names.
    """
    out: dict[str, SolverSpec] = {}
    seen: dict[tuple, str] = {}
    for s in specs:
        old = out.get(s.label)
        if old is not None and (old.use, old.params) != (s.use, s.params):
            raise InputError(f"two solvers of the run are both labelled {s.label!r}; give them different labels")
        if old is None:
            key = _effective(s)
            if key in seen:
                raise InputError(f"solvers {seen[key]!r} and {s.label!r} are the same solver with the same "
                                 f"parameters; give it once")
            seen[key] = s.label
        out.setdefault(s.label, s)
    return tuple(out.values())


def full_params(spec: SolverSpec) -> dict:
    """Every parameter of the solver, defaults included, as it runs."""
    try:
        return dict(spec.make().params)
    except Exception:  # noqa: BLE001 (a solver that cannot be built: the given ones, and the defaults)
        defaults = {k: p.default for k, p in spec.cls().param_spec().items()}
        return {**defaults, **spec.params}
