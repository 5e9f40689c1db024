"""What a run is: its configuration (:class:`RunConfig`), the plugin modules, and the names it resolves."""

from __future__ import annotations

import contextlib
import importlib
import os
from dataclasses import asdict, dataclass

import robots
import solvers
from robots.errors import InputError, UnknownNameError

from ..task import suites
from ..values import nonneg_int, positive_float, positive_int
from .specs import RobotRef, SolverSpec, parse_robot, parse_solver, unique_labels, unique_solvers

# Trials per robot x solver x suite. The default run (every solver on the five default arms, 30 searches
# a target) must fit in about ten minutes on two cores: a failed target costs every search, and at 200
# it took some 32 minutes. --n 200 or more for figures to compare (the Wilson interval of 40 trials is
# some 10-15 points wide).
DEFAULT_N = 40
# The arms of the default run. gen3, ur5e-rail and scara (continuous and prismatic joints) run
# when named: the suites draw their near-singular and unreachable targets for a ball-shaped
# workspace around the shoulder, which a rail or a SCARA does not have.
DEFAULT_ROBOTS = ("iiwa7", "panda", "planar2", "planar3", "ur5e")
QUICK_N = 10  # a smoke run: about a minute on 2 cores with the core install, compile included
# Episodes per robot x solver x sim suite when --n is not given: an episode is a closed-loop run of
# 40-200 control periods, each a solve and a physics period, so a sim suite holds fewer trials.
DEFAULT_SIM_N = 8
QUICK_SIM_N = 4
SIM_MODES = ("kinematic", "dynamic")
DEFAULT_SIM = "dynamic"
DEFAULT_CONTROL_HZ = 20.0  # [Hz] the sim suites' control rate (sim-servo has its own)
MAX_CONTROL_HZ = 10_000.0  # [Hz] a period of 0.1 ms: beyond any arm controller
DEFAULT_REALTIME = True  # the sim suites apply each command after the solver's measured compute time
DEFAULT_TIMEOUT = 30.0  # [s] per solve: generous, a loaded machine must not turn slow solves into timeouts
DEFAULT_MAX_ITERS = 200
HISTORY_TRIALS = 10  # histories are kept for trials 0..HISTORY_TRIALS-1 of each combination
FRAME_TRIALS = 1000  # frames.csv keeps the frames of trajectory trials 0..FRAME_TRIALS-1
SIM_FRAME_TRIALS = 8  # and the control periods of sim episodes 0..SIM_FRAME_TRIALS-1
MAX_TIMEOUT = 1e6  # [s] the largest --timeout (11 days): a deadline in ns must fit the solvers' 64-bit clocks
MAX_ITERS = 10**9  # the largest --max-iters: an iteration count must fit the compiled solvers' integers
# The largest values of the other options (docs/exit-codes.md lists them all). Each is far beyond any run
# that can finish, and each keeps what depends on it inside its integers: a resume's done set holds a bit
# per trial (MAX_N: 125 MB), a trial seed is drawn from 63 bits.
MAX_N = 10**9  # --n, --sim-n
MAX_SEARCHES = 10**6  # --searches
MAX_WORKERS = 256  # --workers: processes of this machine (a Dask cluster brings its own)
MAX_SEED = 2**63 - 1  # --seed
MAX_TOL_POS = 1.0  # [m] --tol-pos: beyond, every target of an arm within a metre would pass
MAX_TOL_ROT = 3.141592653589793  # [rad] --tol-rot: the largest rotation error there is
MAX_BUDGET_MS = MAX_TIMEOUT * 1e3  # [ms] --budget-ms, and never more than --timeout: a target's budget is one solve's
WARMUP_LIMIT = 60.0  # [s] a warm-up solve (loading, compiling; never timed) may take this much beyond the hard limit
HARD_LIMIT_GRACE = 1.0  # [s] a solve is killed at timeout + max(grace, timeout) after it started
DEFAULT_TOL = (1e-4, 1e-3)  # [m], [rad]
TOLERANCES = {"default": DEFAULT_TOL,
              "strict": (1e-5, 1e-4),  # TRAC-IK's benchmark
              "loose": (5e-3, 0.05)}  # the cuRobo and PyRoki papers'
STRICT_TOL = TOLERANCES["strict"]
PROTOCOLS = ("single", "searches", "time")
DEFAULT_PROTOCOL = "searches"
# Searches per target. 30 is the fewest at which the numerical lm-fast passes pose and limits on at
# least 99.9% of the reachable targets of every built-in arm and of pybullet_data's xArm6 and Franka
# Panda at the default tolerance (10 leave the Panda at 99.0%). Solve time is spent on the targets a
# method fails, each of which costs every search. --searches 100 gives the Robotics Toolbox's budget.
DEFAULT_SEARCHES = 30
DEFAULT_BUDGET_MS = 5.0  # TRAC-IK's time budget per target
PLUGINS_ENV = "IKBENCH_PLUGINS"
ENTRY_POINT_GROUP = "ikbench.solvers"
EXECUTORS = ("local", "dask")


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines a run's trials (and so its trials.csv).

    Attributes:
        robots: the robots (:class:`~harness.run.specs.RobotRef`; a name or a path is taken too).
        solvers: the solvers (:class:`~harness.run.specs.SolverSpec`, each with its label and
            parameters; a name or ``name(key=value)`` is taken too), groups expanded.
        suites: suite names.
        n: trials per robot x solver x suite.
        seed: the run seed.
        start: "random" or "home".
        tol_pos: success tolerance on position [m].
        tol_rot: success tolerance on rotation [rad] (ignored for position-only robots).
        strict: True when the tolerances come from ``--strict``.
        max_iters: iteration cap passed to every solve.
        timeout: per-solve time budget [s].
        workers: worker processes.
        batch: ``--batch``: the point suites' trials of a unit go to the solver as one ``solve_batch``
            call (compiled solvers spread it over every core); each trial's time is the batch's wall
            time divided by its size, and no per-iteration history is kept. Trajectory trials stay
            sequential (each frame warm-starts from the last).
        executor: "local" (worker processes here) or "dask" (a Dask cluster).
        scheduler: the Dask scheduler address (None: ``$DASK_SCHEDULER_ADDRESS``, else a LocalCluster).
        history_trials: trials per combination whose iteration histories are kept.
        protocol: "single", "searches" or "time" (harness/run/protocol.py).
        searches: searches per target under the "searches" protocol.
        budget_ms: wall-clock budget per target under the "time" protocol [ms].
        sim: the simulation mode of the sim suites, "kinematic" or "dynamic".
        sim_n: episodes per robot x solver x sim suite (None: ``n``).
        control_hz: the sim suites' control rate [Hz] (``sim-servo`` has its own, 500 Hz).
        realtime: the sim suites apply each command after the solver's measured compute time, and drop
            one that takes the whole period (a missed deadline); the episodes then depend on the
            machine's speed and load, like the time columns.
        allow_collisions: the success rule without its collision part (pose and limits only), and the
            suites' targets drawn as before collisions were checked; the collision columns are still filled.
    """

    robots: tuple[RobotRef, ...]
    solvers: tuple[SolverSpec, ...]
    suites: tuple[str, ...]
    n: int = DEFAULT_N
    seed: int = 0
    start: str = "random"
    tol_pos: float = DEFAULT_TOL[0]
    tol_rot: float = DEFAULT_TOL[1]
    strict: bool = False
    max_iters: int = DEFAULT_MAX_ITERS
    timeout: float = DEFAULT_TIMEOUT
    workers: int = 1
    batch: bool = False
    executor: str = "local"
    scheduler: str | None = None
    history_trials: int = HISTORY_TRIALS
    protocol: str = DEFAULT_PROTOCOL
    searches: int = DEFAULT_SEARCHES
    budget_ms: float = DEFAULT_BUDGET_MS
    sim: str = DEFAULT_SIM
    sim_n: int | None = None
    control_hz: float = DEFAULT_CONTROL_HZ
    realtime: bool = DEFAULT_REALTIME
    allow_collisions: bool = False

    def n_for(self, suite: str) -> int:
        """Trials per combination of ``suite``: ``sim_n`` for a sim suite when given, else ``n``."""
        return self.sim_n if self.sim_n is not None and suites.is_sim(suite) else self.n

    def __post_init__(self):
        given = [isinstance(r, (RobotRef, dict)) for r in self.robots]
        refs = [RobotRef.from_json(r) for r in self.robots]
        if not all(given):  # names and paths: labels made unique the way the CLI makes them
            refs = unique_labels(refs, fixed={i for i, g in enumerate(given) if g})
        labels = [r.label for r in refs]
        if len(set(labels)) != len(labels):
            raise InputError(f"two robots of the run are both named {next(x for x in labels if labels.count(x) > 1)!r}")
        object.__setattr__(self, "robots", tuple(refs))
        object.__setattr__(self, "solvers", unique_solvers(SolverSpec.from_json(s) for s in self.solvers))
        for key in ("n", "max_iters", "workers", "searches"):
            positive_int(key, getattr(self, key))
        for key, top in (("n", MAX_N), ("searches", MAX_SEARCHES), ("workers", MAX_WORKERS)):
            if getattr(self, key) > top:
                raise InputError(f"{key} must be at most {top}, got {getattr(self, key)!r}")
        if self.protocol not in PROTOCOLS:
            raise UnknownNameError("protocol", self.protocol, PROTOCOLS)
        if self.sim not in SIM_MODES:
            raise UnknownNameError("sim mode", self.sim, SIM_MODES)
        if self.sim_n is not None:
            positive_int("sim_n", self.sim_n)
            if self.sim_n > MAX_N:
                raise InputError(f"sim_n must be at most {MAX_N}, got {self.sim_n!r}")
        if isinstance(self.control_hz, bool) or not isinstance(self.control_hz, (int, float)):
            raise InputError(f"control_hz must be a positive number [Hz], got {self.control_hz!r}")
        positive_float("control_hz", self.control_hz)
        if self.control_hz > MAX_CONTROL_HZ:
            raise InputError(f"control_hz must be at most {MAX_CONTROL_HZ:g} Hz, got {self.control_hz!r}")
        if not isinstance(self.realtime, bool):
            raise InputError(f"realtime must be true or false, got {self.realtime!r}")
        if not isinstance(self.allow_collisions, bool):
            raise InputError(f"allow_collisions must be true or false, got {self.allow_collisions!r}")
        for key in ("tol_pos", "tol_rot", "timeout", "budget_ms"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)):  # a string is no tolerance here
                raise InputError(f"{key} must be a positive finite number, got {v!r}")
            positive_float(key, v)
        if self.timeout > MAX_TIMEOUT:
            raise InputError(f"timeout must be at most {MAX_TIMEOUT:g} s, got {self.timeout!r}")
        if self.max_iters > MAX_ITERS:
            raise InputError(f"max_iters must be at most {MAX_ITERS}, got {self.max_iters!r}")
        for key, top, unit in (("tol_pos", MAX_TOL_POS, " m"), ("tol_rot", MAX_TOL_ROT, " rad"),
                               ("budget_ms", MAX_BUDGET_MS, " ms")):
            if getattr(self, key) > top:
                raise InputError(f"{key} must be at most {top:g}{unit}, got {getattr(self, key)!r}")
        if self.protocol == "time" and self.budget_ms > self.timeout * 1e3:
            raise InputError(f"budget_ms {self.budget_ms:g} ms is more than the timeout of {self.timeout:g} s: a "
                             f"target's budget must fit in one solve's timeout (raise --timeout, or lower "
                             f"--budget-ms)")
        nonneg_int("seed", self.seed)
        if self.seed > MAX_SEED:
            raise InputError(f"seed must be at most {MAX_SEED} (2^63 - 1), got {self.seed!r}")
        nonneg_int("history_trials", self.history_trials)
        suites.check_start(self.start)
        for s in self.suites:
            suites.check_suite(s)
        if self.executor not in EXECUTORS:
            raise UnknownNameError("executor", self.executor, EXECUTORS)
        if self.scheduler is not None and not (isinstance(self.scheduler, str) and self.scheduler.strip()):
            raise InputError(f"--scheduler: empty address {self.scheduler!r}; give one such as tcp://host:8786")
        if self.scheduler is not None and self.executor != "dask":
            raise InputError("--scheduler needs --executor dask")
        for key in ("robots", "solvers", "suites"):
            if not getattr(self, key):
                raise InputError(f"no {key} to run")

    @property
    def hard_limit(self) -> float:
        """[s] a solve still running this long after it started is abandoned and its worker replaced."""
        return self.timeout + max(HARD_LIMIT_GRACE, self.timeout)

    @property
    def robot_labels(self) -> tuple[str, ...]:
        return tuple(r.label for r in self.robots)

    @property
    def solver_labels(self) -> tuple[str, ...]:
        return tuple(s.label for s in self.solvers)

    def robot(self, label: str) -> RobotRef:
        """The robot labelled ``label``."""
        for r in self.robots:
            if r.label == label:
                return r
        raise UnknownNameError("robot of the run", label, self.robot_labels)

    def solver(self, label: str) -> SolverSpec:
        """The solver labelled ``label``."""
        for s in self.solvers:
            if s.label == label:
                return s
        raise UnknownNameError("solver of the run", label, self.solver_labels)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["robots"] = [r.to_json() for r in self.robots]
        d["solvers"] = [s.to_json() for s in self.solvers]
        d["suites"] = list(d["suites"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RunConfig":
        kw = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        kw.setdefault("realtime", False)  # a run recorded before the real-time loop ran without it
        for key in ("robots", "solvers", "suites"):
            kw[key] = tuple(kw[key])
        return cls(**kw)


def plugin_entry_points() -> list[str]:
    """The plugins installed as distributions: ``module`` or ``module:object`` of each entry point of
    the group ``ikbench.solvers``."""
    from importlib.metadata import entry_points

    return [ep.value.replace(" ", "") for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)]


class _ProcessExit(BaseException):
    """``os._exit`` called while a plugin module is imported (see :func:`_no_process_exit`)."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code


@contextlib.contextmanager
def _no_process_exit():
    """``os._exit`` raises :class:`_ProcessExit` for the duration of the block: a plugin that calls it at
    import would end ikbench at once, with its code (0: a run that "succeeded" without a line)."""
    real = os._exit

    def refuse(code):
        raise _ProcessExit(code)

    os._exit = refuse
    try:
        yield
    finally:
        os._exit = real


def _import_plugin(m: str) -> None:
    module, _, attr = m.partition(":")
    obj = importlib.import_module(module)
    for part in filter(None, attr.split(".")):
        obj = getattr(obj, part)
    if isinstance(obj, type) and issubclass(obj, solvers.Solver) and solvers.REGISTRY.get(obj.name) is not obj:
        solvers.register(obj)  # an entry point may name an undecorated class


def load_plugins(modules=None) -> list[str]:
    """Import the plugins (default: the entry points of the group ``ikbench.solvers``, then the modules
    named in ``$IKBENCH_PLUGINS``); what was imported, as ``module`` or ``module:object``."""
    where: dict[str, str] = {}
    if modules is None:
        eps = plugin_entry_points()
        env = [m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(",") if m.strip()]
        where = {**{m: f"entry point group {ENTRY_POINT_GROUP}" for m in eps}, **{m: f"${PLUGINS_ENV}" for m in env}}
        modules = list(dict.fromkeys(eps + env))
    for m in modules:
        try:
            with _no_process_exit():
                _import_plugin(m)
        except SystemExit as e:  # a plugin that exits at import must not end ikbench with its code
            raise InputError(f"cannot import plugin module {m!r} (from ${PLUGINS_ENV}): it called "
                             f"sys.exit({e.code!r}) at import") from None
        except _ProcessExit as e:
            raise InputError(f"cannot import plugin module {m!r} (from ${PLUGINS_ENV}): it called "
                             f"os._exit({e.code!r}) at import") from None
        except Exception as e:
            src = f" (from {where[m]})" if m in where else ""
            raise InputError(f"cannot import plugin module {m!r}{src}: {type(e).__name__}: "
                             f"{' '.join(str(e).split())}") from None
    return list(modules)


def resolve_solvers(spec: list[str]) -> tuple[SolverSpec, ...]:
    """Expand solver names, groups (``all``, ``peers``, ``own``) and inline variants
    (``dls(damping=0.05)``) into solver specs, in order, once each."""
    return unique_solvers(s for token in spec for s in parse_solver(token))


def resolve_robots(spec: list[str], package_path=(), *, check: bool = True) -> tuple[RobotRef, ...]:
    """The robots of ``spec`` (built-in names, or model paths with an optional ``:ee``), each once, in
    order, labelled uniquely; with ``check``, each model file is loaded once, so that a wrong site or
    a broken file is reported now. UnknownNameError for a name that is neither."""
    spec = [x for token in spec for x in (robots.names() if token == "all" else [token])]
    refs, fixed = [], set()
    for token in spec:
        if token == "zoo" or token.startswith("zoo/"):  # published arms of the installed description packages
            from robots import zoo

            arms = zoo.found()
            if token != "zoo":
                arms = [a for a in arms if a.label == token]
                if not arms:  # docs/zoo.md lists every arm and the package that ships it
                    raise UnknownNameError("zoo arm of the installed packages", token, [a.label for a in zoo.found()])
            for arm in arms:
                fixed.add(len(refs))
                refs.append(RobotRef(arm.label, path=str(arm.path), ee=arm.ee, lock=arm.lock_list(), home=arm.home,
                                     geometry=arm.geometry))
        else:
            refs.append(parse_robot(token, package_path=package_path))
    refs = unique_labels(refs, fixed=fixed)
    if check:
        for r in refs:
            if r.path is not None:
                r.load()
    return tuple(refs)
