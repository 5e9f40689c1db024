"""A benchmark file (``ikbench run --config bench.toml``): the options of ``ikbench run`` as TOML.

Top-level keys are the options of ``ikbench run`` (``budget_ms`` or ``budget-ms``), with lists where
the CLI takes comma-separated names; ``[[robot]]`` and ``[[solver]]`` tables add robots and
solvers with what the CLI cannot say in a word::

    n = 50
    suites = ["reachable", "near-singular"]
    tol = "strict"
    robots = ["ur5e"]                 # names, or paths with an optional :ee
    [[robot]]
    path = "arm.urdf"                 # or name = "panda"
    ee = "link6"
    home = [0, 0.3, -1.2, 0, 0.9, 0]  # or {joint2 = 0.3}
    lock = ["joint7"]                 # or {joint7 = 0.0}
    srdf = "arm.srdf"                 # its disabled collision pairs are not checked
    [[solver]]
    label = "dls-0.05"                # its name in the CSVs (default: use)
    use = "dls"
    damping = 0.05                    # every other key is a parameter of the solver

``allow_collisions = true`` is ``--allow-collisions``; a top-level ``srdf`` is ``--srdf``. Model paths,
``package_path`` and SRDF paths are taken from the file's folder. Every error is one line naming
the file and the key, as the CLI's name the option.
"""

from __future__ import annotations

import argparse
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import robots
import solvers
from robots.errors import IKBenchError, InputError, unknown_message
from robots.files import read_regular

from ..run import config
from ..run.specs import (ROBOT_KEYS, RobotRef, SolverSpec, check_params, looks_like_path, parse_robot, parse_solver,
                         split_ee)
from ..task import suites
from .args import bounded_float, bounded_int


def _names(v):
    if isinstance(v, str):
        return [t.strip() for t in v.split(",") if t.strip()]
    if isinstance(v, list) and all(isinstance(x, str) for x in v):
        return list(v)
    raise argparse.ArgumentTypeError(f"must be a list of names, got {v!r}")


def _bool(v):
    if not isinstance(v, bool):
        raise argparse.ArgumentTypeError(f"must be true or false, got {v!r}")
    return v


def _text(v):
    if not isinstance(v, str):
        raise argparse.ArgumentTypeError(f"must be a string, got {v!r}")
    return v


def _nonempty(what: str):
    """A string that is not empty (an empty path is not "here"), as --out '' and --scheduler '' are refused."""
    def check(v):
        v = _text(v)
        if not v.strip():
            raise argparse.ArgumentTypeError(f"empty value {v!r}; give {what}")
        return v
    return check


def _typed(kind):
    """A CLI argument type applied to a TOML value (numbers only: "5" is no number in a file)."""
    def check(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise argparse.ArgumentTypeError(f"must be a number, got {v!r}")
        return kind(str(v))
    return check


def _choice(choices):
    def check(v):
        if v not in choices:
            raise argparse.ArgumentTypeError(f"invalid choice: {v!r} (choose from {', '.join(map(repr, choices))})")
        return v
    return check


# file key -> (the ``ikbench run`` option's dest, how the value is checked)
OPTIONS = {
    "robots": ("robots", _names), "solvers": ("solvers", _names), "suites": ("suites", _names),
    "n": ("n", _typed(bounded_int(config.MAX_N))), "seed": ("seed", _typed(bounded_int(config.MAX_SEED, low=0))),
    "start": ("start", _choice(suites.STARTS)),
    "tol": ("tol", _choice(tuple(config.TOLERANCES))), "strict": ("strict", _bool),
    "tol_pos": ("tol_pos", _typed(bounded_float(config.MAX_TOL_POS, " m"))),
    "tol_rot": ("tol_rot", _typed(bounded_float(config.MAX_TOL_ROT, " rad"))),
    "protocol": ("protocol", _choice(config.PROTOCOLS)),
    "searches": ("searches", _typed(bounded_int(config.MAX_SEARCHES))),
    "budget_ms": ("budget_ms", _typed(bounded_float(config.MAX_BUDGET_MS, " ms"))),
    "max_iters": ("max_iters", _typed(bounded_int(config.MAX_ITERS))),
    "timeout": ("timeout", _typed(bounded_float(config.MAX_TIMEOUT, " s"))),
    "workers": ("workers", _typed(bounded_int(config.MAX_WORKERS))),
    "batch": ("batch", _bool), "quick": ("quick", _bool), "out": ("out", _nonempty("a directory")),
    "executor": ("executor", _choice(config.EXECUTORS)),
    "scheduler": ("scheduler", _nonempty("an address such as tcp://host:8786")),
    "package_path": ("package_path", _names),
    "sim": ("sim", _choice(config.SIM_MODES)), "sim_n": ("sim_n", _typed(bounded_int(config.MAX_N))),
    "control_hz": ("control_hz", _typed(bounded_float(config.MAX_CONTROL_HZ, " Hz"))), "realtime": ("realtime", _bool),
    "allow_collisions": ("allow_collisions", _bool), "srdf": ("srdf", _text),
}
TABLES = ("robot", "solver")
MAX_BYTES = 1 << 20  # [bytes] the largest benchmark file: a file of runs of a thousand robots is a tenth of it


@dataclass
class BenchFile:
    """What a benchmark file says: option dest -> value, and its robots and solvers (in order)."""

    path: Path
    options: dict = field(default_factory=dict)
    robots: list[RobotRef] = field(default_factory=list)
    fixed_labels: set[int] = field(default_factory=set)  # indices of robots whose label the file gave
    solvers: list[SolverSpec] = field(default_factory=list)


def read(path, package_path=None) -> BenchFile:
    """The benchmark file at ``path``; InputError (one line: the file, the key, what is valid) otherwise.

    ``package_path`` (the ``--package-path`` folders) replaces the file's own top-level one."""
    path = Path(path)
    raw = read_regular(path, MAX_BYTES, InputError, f"--config {path}:")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not valid TOML ({' '.join(str(e).split())})") from None
    out = BenchFile(path)
    base = path.parent
    for key, value in data.items():
        k = key.replace("-", "_")
        if k in TABLES:
            continue
        if k not in OPTIONS:
            raise InputError(f"{path}: {unknown_message('key', key, list(OPTIONS) + list(TABLES))}")
        dest, check = OPTIONS[k]
        try:
            out.options[dest] = check(value)
        except argparse.ArgumentTypeError as e:
            raise InputError(f"{path}: {key}: {e}") from None
    pkg = [str(base / p) for p in out.options.pop("package_path", [])]
    if "srdf" in out.options:
        out.options["srdf"] = str(base / out.options["srdf"])
    if package_path is not None:
        pkg = list(package_path)
    for token in out.options.pop("robots", []):
        out.robots.append(_robot_text(path, "robots", token, pkg))
    for i, table in enumerate(_tables(path, data, "robot")):
        where = f"{path}: [[robot]] {i + 1}"
        unknown = sorted(set(table) - set(ROBOT_KEYS))
        if unknown:
            raise InputError(f"{where}: {unknown_message('key', unknown[0], ROBOT_KEYS)}")
        out.robots.append(_robot_table(where, base, table, pkg))
        if "label" in table:
            out.fixed_labels.add(len(out.robots) - 1)
    for token in out.options.pop("solvers", []):
        try:
            out.solvers.extend(parse_solver(token))
        except IKBenchError as e:
            raise InputError(f"{path}: solvers: {e}") from None
    for i, table in enumerate(_tables(path, data, "solver")):
        out.solvers.append(_solver_table(f"{path}: [[solver]] {i + 1}", table))
    return out


def _tables(path: Path, data: dict, key: str) -> list[dict]:
    v = data.get(key, [])
    if not (isinstance(v, list) and all(isinstance(t, dict) for t in v)):
        raise InputError(f"{path}: {key}: must be tables, written [[{key}]]")
    return v


def _robot_text(path: Path, key: str, token: str, pkg) -> RobotRef:
    text = token
    base, ee = split_ee(token)
    if base not in robots.BUILTIN and looks_like_path(base) and not Path(base).is_absolute():
        text = str(path.parent / base) + (f":{ee}" if ee else "")
    try:
        return parse_robot(text, package_path=pkg)
    except IKBenchError as e:
        raise InputError(f"{path}: {key}: {e}") from None


def _robot_table(where: str, base: Path, t: dict, pkg) -> RobotRef:
    for k in ("label", "name", "path", "ee"):
        if k in t and not (isinstance(t[k], str) and t[k]):
            raise InputError(f"{where}: {k}: must be a non-empty string, got {t[k]!r}")
    if ("name" in t) == ("path" in t):
        raise InputError(f"{where}: give either name (a built-in robot) or path (a model file)")
    if "geometry" in t and not isinstance(t["geometry"], bool):
        raise InputError(f"{where}: geometry: must be true or false, got {t['geometry']!r}")
    for k in ("home", "lock"):
        if k in t and not isinstance(t[k], (list, dict)):
            raise InputError(f"{where}: {k}: must be a list or a table, got {t[k]!r}")
    own_pkg = t.get("package_path")
    if own_pkg is not None:
        try:
            own_pkg = [str(base / p) for p in _names(own_pkg)]
        except argparse.ArgumentTypeError as e:
            raise InputError(f"{where}: package_path: {e}") from None
    if "srdf" in t:
        if not (isinstance(t["srdf"], str) and t["srdf"]):
            raise InputError(f"{where}: srdf: must be a non-empty string, got {t['srdf']!r}")
        if not (base / t["srdf"]).is_file():
            raise InputError(f"{where}: srdf: no such file {base / t['srdf']}")
    extra = {k: t[k] for k in ("home", "lock", "geometry") if k in t}
    if "srdf" in t:
        extra["srdf"] = str((base / t["srdf"]).resolve())
    try:
        if "name" in t:
            if t["name"] not in robots.BUILTIN:
                raise InputError(unknown_message("robot", t["name"], robots.names()))
            ref = parse_robot(t["name"], ee=t.get("ee"), **extra)
        else:
            ref = parse_robot(str(base / t["path"]), ee=t.get("ee"), package_path=own_pkg or pkg, **extra)
    except IKBenchError as e:
        raise InputError(f"{where}: {e}") from None
    if "label" in t:
        ref = RobotRef(t["label"], *(getattr(ref, k) for k in ROBOT_KEYS[1:]))
    try:
        ref.load()  # a wrong site, a joint to lock that is not there, a home outside the limits: now
    except IKBenchError as e:
        raise InputError(f"{where}: {' '.join(str(e).split())}") from None
    return ref


def _solver_table(where: str, t: dict) -> SolverSpec:
    use = t.get("use")
    if not isinstance(use, str) or not use:
        raise InputError(f"{where}: use: the solver to use is missing (use = \"dls\")")
    label = t.get("label", use)
    if not isinstance(label, str) or not label:
        raise InputError(f"{where}: label: must be a non-empty string, got {label!r}")
    params = {k: v for k, v in t.items() if k not in ("use", "label")}
    try:
        solvers.get_class(use)
        check_params(use, params, f"solver {label!r}")
    except IKBenchError as e:
        raise InputError(f"{where}: {e}") from None
    _check_label(where, label, use, params)
    return SolverSpec(label, use, params)


def _check_label(where: str, label: str, use: str, params: dict) -> None:
    """InputError for a label that reads as another solver than its table's: the name of another registered
    solver, or ``name(key=value)`` with another name or other parameters (every report would show it)."""
    if label == use:
        return
    if label in solvers.REGISTRY:
        raise InputError(f"{where}: label {label!r} is the name of another solver (this table uses {use!r}); give "
                         f"a label that is no solver's name")
    try:
        spec = parse_solver(label, groups=False)[0]
    except IKBenchError:
        return  # a label of its own, not a solver's text
    if spec.use != use or spec.params != params:
        said = ", ".join(f"{k}={v!r}" for k, v in spec.params.items())
        given = ", ".join(f"{k}={v!r}" for k, v in params.items()) or "no parameters"
        raise InputError(f"{where}: label {label!r} reads as {spec.use} with {said or 'no parameters'}, but the "
                         f"table runs {use} with {given}; give the label the table's parameters, or one that "
                         f"reads as no solver")
