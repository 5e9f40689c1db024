"""Peer IK libraries behind the project's Solver interface: pybullet, ikpy, mink, pink, rtb-lm, trac-ik,
eaik, ik-geo, frankik and pyroki.

Each adapter imports its library lazily, inside the adapter, so ``import solvers`` works
without the ``peers`` extra; ``available()`` then reports the pip command that installs it.
"""

from . import (eaik_ik, frankik_ik, ikgeo_ik, ikpy_ik, mink_ik, pink_ik, pybullet_ik, pyroki_ik,  # noqa: F401
               rtb_ik, tracik_ik)
