"""Peer IK libraries behind the project's Solver interface: pybullet, ikpy, mink, pink, rtb-lm.

Each adapter imports its library lazily, inside the adapter, so ``import solvers`` works
without the ``peers`` extra; ``available()`` then reports the pip command that installs it.
"""

from . import ikpy_ik, mink_ik, pink_ik, pybullet_ik, rtb_ik  # noqa: F401  (register the adapters)
