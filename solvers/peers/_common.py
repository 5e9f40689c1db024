"""What the peer adapters share: lazy imports, the per-robot model cache, and the result.

Every adapter decides its status the same way, from the returned q and MuJoCo FK through
the kinematics object: "converged" when pos_err <= tol_pos and rot_err <= tol_rot (the
rotation ignored for position-only robots), whatever the peer itself said; the peer's own
verdict, where it has one and it differs, goes into the message.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time
import weakref
from contextlib import contextmanager

import numpy as np

from robots.errors import PeerUnavailableError

from ..base import IKResult, Solver
from ..loop import error_twist, pose_errors

PEERS_HINT = "pip install 'ikbench[peers]'"


@contextmanager
def _quiet_c_output():
    """Silence what C code writes to file descriptors 1 and 2 while a peer is imported: pybullet
    prints its build time from its module init, into ``ikbench list`` and every run's log.
    Python-level output is flushed first; an ImportError still propagates as an exception."""
    streams = []
    for stream in (sys.stdout, sys.stderr):
        try:
            streams.append((stream, stream.fileno()))
        except (AttributeError, OSError, ValueError):  # captured or replaced: nothing to guard
            pass
    if not streams:
        yield
        return
    import ctypes

    libc = ctypes.CDLL(None)
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = []
    try:
        for stream, fd in streams:
            stream.flush()
            saved.append((fd, os.dup(fd)))
            os.dup2(devnull, fd)
        yield
    finally:
        libc.fflush(None)
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def _import(module: str):
    if sys.modules.get(module) is not None:  # imported already (None: blocked, import raises)
        return sys.modules[module]
    with _quiet_c_output():
        return importlib.import_module(module)


def import_peer(module: str, hint: str = PEERS_HINT, solver: str = ""):
    """Import a peer library, or raise PeerUnavailableError carrying the pip command.

    The message reads "solver 'ikpy' needs ikpy, which is not installed; pip install 'ikbench[peers]'".
    """
    try:
        return _import(module)
    except ImportError:
        who = f"solver {solver!r}" if solver else "this solver"
        raise PeerUnavailableError(f"{who} needs {module}, which is not installed; {hint}") from None


def peer_available(modules: tuple[str, ...], hint: str = PEERS_HINT) -> tuple[bool, str]:
    """(True, "") when every module imports; else (False, the pip command)."""
    for module in modules:
        try:
            _import(module)
        except ImportError:
            return False, hint
    return True, ""


class PeerSolver(Solver):
    """Base of the peer adapters: ``peer = True``, a per-robot model cache, a common result.

    Subclasses set ``MODULES`` (the imports their library needs), ``HINT`` (the pip
    command that installs it) and ``NEEDS_URDF`` (False for a library that reads the MJCF), and build their library's model in ``_build(robot)``; it is
    called once per robot object and kept as long as that robot lives.
    """

    peer = True
    family = "peer"
    MODULES: tuple[str, ...] = ()
    HINT: str = PEERS_HINT
    NEEDS_URDF = True  # the library reads the robot from robots.urdf.urdf_path

    def __init__(self, **params):
        super().__init__(**params)
        self._models: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @classmethod
    def available(cls) -> tuple[bool, str]:
        return peer_available(cls.MODULES, cls.HINT)

    def supports(self, kin) -> tuple[bool, str]:
        if self.NEEDS_URDF:
            from robots.errors import ModelError
            from robots.urdf import urdf_path

            try:
                urdf_path(kin.robot)
            except ModelError as e:
                return False, str(e)
        return True, ""

    def model_for(self, kin):
        """The peer's model of ``kin.robot``, built on first use and cached on the robot."""
        robot = kin.robot
        m = self._models.get(robot)
        if m is None:
            for module in self.MODULES:
                import_peer(module, self.HINT, self.name)
            m = self._build(robot)
            self._models[robot] = m
        return m

    def _build(self, robot):
        raise NotImplementedError

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        """One solve: :meth:`prepare`'s ``finish(call(deadline_ns))``."""
        call, finish = self.prepare(kin, target, q0, tol_pos, tol_rot, max_iters, seed=seed, record=record)
        return finish(call(deadline_ns))

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        """(call, finish) of one solve. ``call(deadline_ns)`` is the library call as its user makes it, on
        arguments already in the library's types; ``finish(raw)`` maps its answer back to the robot's joint
        order and builds the IKResult, errors by MuJoCo FK. ``call`` sets the library's shared state
        (start configuration, task target) itself, so it may be called again, or after another prepare."""
        raise NotImplementedError


def continuous_joints(kin) -> list[str]:
    """Names of the robot's joints without limits (their range in the benchmark is (-pi, pi))."""
    robot = kin.robot
    return [n for n, c in zip(robot.joint_names, getattr(robot, "continuous", ())) if c]


def unbounded_reason(kin, peer: str) -> str:
    """Why a peer that leaves joints without limits unbounded does not support the robot; "" when it does."""
    names = continuous_joints(kin)
    if not names:
        return ""
    return (f"{peer} leaves continuous joints unbounded ({', '.join(names)}), so its answers may lie a whole "
            "turn outside the (-pi, pi) range they have here")


def integrate_qp(pose, qp_step, integrate, failures, peer: str, target, position_only: bool, tol_pos: float,
                 tol_rot: float, max_iters: int, record: bool, deadline_ns):
    """The loop mink and pink share, as their user writes it: measure, test, one QP velocity step,
    integrate with dt = 1.

    ``pose()`` gives the current (p (3,), R (3, 3)); ``qp_step()`` the QP's joint velocity;
    ``integrate(v)`` applies it; ``failures`` are the peer's exceptions that end a solve with
    status "error". The error is :func:`solvers.loop.error_twist` with numpy's dot for the norms
    (the measure of :class:`solvers.loop.Progress` with ``norm="dot"``); the loop ends within
    tolerance, after ``max_iters`` steps, or past the deadline (status "timeout"). Returns
    (iterations, stopped status, message, history or None): "max_iters" when the peer's own pose came
    within tolerance, since :func:`result` decides convergence by MuJoCo FK.
    """
    e = np.zeros(6)
    ep, er = e[:3], e[3:]
    pt, Rt = target.p, target.R
    hist = np.zeros((max_iters + 1, 3)) if record else None
    it, stopped, message = 0, "max_iters", ""
    clock = time.perf_counter_ns
    while True:
        p, R = pose()
        error_twist(pt, Rt, p, R, e, position_only)
        pos = math.sqrt(float(ep @ ep))
        rot = 0.0 if position_only else math.sqrt(float(er @ er))
        if hist is not None:
            hist[it, 0] = pos
            hist[it, 1] = rot
        if pos <= tol_pos and rot <= tol_rot or it >= max_iters:
            break
        if deadline_ns is not None and clock() > deadline_ns:
            stopped, message = "timeout", "per-solve time budget exceeded"
            break
        try:
            v = qp_step()
        except failures as exc:
            stopped, message = "error", f"{type(exc).__name__}: {' '.join(str(exc).split())}"
            break
        ss = float(v @ v)
        if not math.isfinite(ss) and not np.all(np.isfinite(v)):
            stopped, message = "error", f"{peer} returned a non-finite velocity; kept the last finite q"
            break
        if hist is not None:
            hist[it, 2] = math.sqrt(ss) if math.isfinite(ss) else float(np.linalg.norm(v))
        it += 1
        integrate(v)
    return it, stopped, message, None if hist is None else hist[: it + 1].copy()


def result(kin, target, q, tol_pos, tol_rot, iterations, *, stopped="max_iters", history=None, restarts=0,
           message="") -> IKResult:
    """The IKResult of a peer's answer q: errors by MuJoCo FK, status from the tolerances.

    Args:
        stopped: the status when q is not within tolerance ("max_iters", "timeout", "error").
    """
    q = np.array(q, dtype=float)
    if q.shape != (kin.dof,) or not np.all(np.isfinite(q)):
        raise ValueError(f"peer returned q of shape {q.shape} with non-finite values: {q}")
    pos, rot = pose_errors(kin, target, q)
    ok = pos <= tol_pos and rot <= tol_rot
    return IKResult(q=q, success=ok, iterations=int(iterations), pos_err=pos, rot_err=rot,
                    status="converged" if ok else stopped, history=history, restarts=int(restarts),
                    message=message)


def no_answer(q0, iterations: int, restarts: int = 0, message: str = "") -> IKResult:
    """A failed solve of a library that returned no answer of its own (``IKResult.answered`` False): q is
    the start, the errors NaN, so that the harness reports no answer rather than the start as one."""
    return IKResult(q=np.array(q0, dtype=float), success=False, iterations=int(iterations), pos_err=math.nan,
                    rot_err=math.nan, status="max_iters", restarts=int(restarts), message=message, answered=False)


def error_result(kin, target, q0, exc: BaseException, iterations: int = 0) -> IKResult:
    """Status "error" at the start configuration, with the peer's exception as the message."""
    q = np.array(q0, dtype=float)
    pos, rot = pose_errors(kin, target, q)
    return IKResult(q=q, success=False, iterations=iterations, pos_err=pos, rot_err=rot, status="error",
                    message=f"{type(exc).__name__}: {' '.join(str(exc).split())}")


def rotation_from_frobenius(d: float) -> float:
    """Rotation angle [rad] between R and R_t from ||R - R_t||_F = 2 sqrt(2) sin(angle / 2)."""
    return 2.0 * math.asin(min(1.0, d / (2.0 * math.sqrt(2.0))))


@contextmanager
def quiet_stdout():
    """Silence C-level stdout (pybullet prints URDF import warnings there) for a block."""
    sys.stdout.flush()
    fd = 1  # the C library's stdout, whatever Python's sys.stdout is
    try:
        saved = os.dup(fd)
    except OSError:  # no file descriptor 1: nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
