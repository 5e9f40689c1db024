"""The reach task, target suites, runner, reports and CLI of ikbench.

Rooms: ``task`` (suites, the reach env, the FK re-check), ``run`` (config, plan, timing, workers,
journal, executors), ``rundir`` (the run directory: schema, run.json, reader, statistics),
``reports`` (text, plots, animation, HTML), ``ci`` (compare, gate), ``cli`` (``ikbench``).

Importing ``harness`` registers the Gymnasium environment ``ikbench/Reach-v0``. In a fresh
interpreter, ``gymnasium.make("harness:ikbench/Reach-v0")`` imports it first (Gymnasium's
``module:env-id`` form; Gymnasium 1.x reads no plugin entry points), and after that, or after
``import harness``, ``gymnasium.make("ikbench/Reach-v0")`` works too. docs/env.md describes the action,
the observation, the reward and termination.
"""

import os
import signal as _signal
import sys as _sys


def _interrupted_at_start(signum, frame):
    """Ctrl-C while the ``ikbench`` command is still importing (before its main runs): one line, exit 130."""
    os.write(2, b"ikbench: interrupted\n")
    os._exit(130)


def _is_the_command() -> bool:
    """Is this process the ``ikbench`` command (the console script, or ``python -m harness.cli``)?"""
    argv = list(getattr(_sys, "orig_argv", _sys.argv))
    by_m = any(a == "-m" and b == "harness.cli" for a, b in zip(argv, argv[1:])) or "-mharness.cli" in argv
    return by_m or os.path.basename(_sys.argv[0] if _sys.argv else "") == "ikbench"


if (_is_the_command() and _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler
        and __import__("threading").current_thread() is __import__("threading").main_thread()):
    _signal.signal(_signal.SIGINT, _interrupted_at_start)  # harness.cli.main puts the default back

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede mujoco's GL import

import gymnasium as _gym  # noqa: E402

from .task import suites  # noqa: E402
from .task.env import MAX_EPISODE_STEPS, ReachEnv  # noqa: E402
from .task.episode import run_episode  # noqa: E402

ENV_ID = "ikbench/Reach-v0"
if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="harness.task.env:ReachEnv", max_episode_steps=MAX_EPISODE_STEPS)

__all__ = ["ENV_ID", "ReachEnv", "run_episode", "suites"]
