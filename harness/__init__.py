"""The reach task, target suites, runner, reports and CLI of ikbench.

Importing ``harness`` registers the Gymnasium environment ``ikbench/Reach-v0``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede mujoco's GL import

import gymnasium as _gym  # noqa: E402

from . import suites  # noqa: E402
from .env import ReachEnv, run_episode  # noqa: E402

ENV_ID = "ikbench/Reach-v0"
if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="harness.env:ReachEnv")

__all__ = ["ENV_ID", "ReachEnv", "run_episode", "suites"]
