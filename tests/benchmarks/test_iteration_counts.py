"""Iteration counts are deterministic: gate on them exactly.

Twelve seeded reachable targets per robot (FK of uniform random configurations, numpy
``default_rng(2024)``), solved from the home pose with the default tolerances (1e-4 m,
1e-3 rad) and max_iters=200. Any change of a count means the solver's numerics changed: if
that was on purpose, replace the list with the counts this test prints.
"""

from __future__ import annotations

import numpy as np
import pytest

import robots
import solvers
from robots import Pose

EXPECTED = {
    ("panda", "dls"): [28, 12, 39, 8, 5, 193, 200, 8, 127, 5, 6, 123],
    ("panda", "lm"): [19, 8, 14, 12, 6, 12, 200, 7, 7, 6, 6, 11],
    ("ur5e", "dls"): [14, 109, 12, 12, 8, 200, 15, 9, 17, 69, 200, 200],
    ("ur5e", "lm"): [10, 11, 200, 12, 15, 59, 7, 17, 200, 14, 200, 14],
}


def _targets(robot, kin, n=12, seed=2024):
    Q = robot.random_q(np.random.default_rng(seed), n)
    return [Pose(*(x.copy() for x in kin.fk(q))) for q in Q]


@pytest.mark.parametrize("robot_name, solver_name", sorted(EXPECTED))
def test_iteration_counts_are_exactly_the_recorded_ones(robot_name, solver_name):
    """dls and lm take exactly the recorded number of iterations on each seeded target, twice over."""
    robot = robots.load(robot_name)
    kin = robot.kinematics()
    solver = solvers.make(solver_name)
    targets = _targets(robot, kin)
    counts = [solver.solve(kin, t, kin.home, max_iters=200).iterations for t in targets]
    again = [solver.solve(kin, t, kin.home, max_iters=200).iterations for t in targets]
    assert counts == again, "iteration counts differ between two identical solves"
    assert counts == EXPECTED[(robot_name, solver_name)], f"{robot_name}/{solver_name} now takes {counts}"
