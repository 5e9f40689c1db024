"""The Robotics Toolbox for Python's C++ Levenberg-Marquardt IK, ``ik_LM``, on the robot's URDF.

Settings and why:

- The robot is read with ``URDF_read`` from :func:`robots.urdf.urdf_path` and its ETS taken
  from the base to the link ``ee``; built once per robot object and cached.
- ``ik_LM`` with rtb's defaults for the method: ``method="chan"`` (damping W_n = k E I),
  ``k=1``, ``joint_limits=True`` (a solution outside the limits is rejected and the search
  goes on), ``ilimit=30`` iterations per search.
- ``tol``: rtb stops when E = 1/2 e^T W_e e < tol, with e the position error [m] stacked on
  the angle-axis rotation error [rad]. The benchmark stops when |e_p| <= tol_pos and
  |e_r| <= tol_rot; E < 1/2 min(tol_pos, tol_rot)^2 implies both, so that is the tol passed
  (5e-9 at the defaults; rtb's own default 1e-6 would accept |e| up to 1.4 mm). For
  position-only robots W_e masks the rotation rows (``mask``) and tol = 1/2 tol_pos^2.
- Restarts (rtb's ``slimit``): rtb's C++ code restarts a failed search from a random q within
  the limits, drawn from a generator that cannot be seeded (two identical calls give
  different answers). The adapter runs the same loop itself, one search per ``ik_LM`` call
  (``slimit=1``): the first from q0, the next ones from q uniform within the joint limits
  drawn from ``numpy.random.default_rng(seed)``. ``slimit=None`` fits the searches into the
  solve's ``max_iters`` (max_iters // ilimit of them, at least one), so rtb-lm gets the same
  iteration budget as every other solver.
- When a search fails, ik_LM returns neither its last iterate nor its best one but the next
  random restart point, drawn from its unseeded generator (it counts ilimit + 1 iterations
  and 2 searches for it). So when every search fails the adapter returns the start q0: a
  failed solve is then deterministic, and its errors are those of the start.
"""

from __future__ import annotations

import time

import numpy as np

from robots.chain import FIXED

from ..base import Param, positive_int, register
from ._common import PeerSolver, result


class _Model:
    def __init__(self, robot):
        import roboticstoolbox as rtb
        from roboticstoolbox.models.URDF.URDFRobot import URDF_read

        from robots.urdf import EE_LINK, urdf_path

        links, name, _ = URDF_read(str(urdf_path(robot)))
        self.robot = rtb.Robot(links, name=name)
        self.ets = self.robot.ets(end=EE_LINK)
        # The ETS numbers the joints along the chain; the robot's q may be in another order.
        self.perm = np.array([link.qindex for link in robot.chain().links if link.joint != FIXED])
        mask = np.zeros(6)
        mask[list(robot.task_rows)] = 1.0
        self.mask = None if len(robot.task_rows) == 6 else mask


@register
class RtbLM(PeerSolver):
    """roboticstoolbox ETS.ik_LM (C++), Chan's damping, seeded restarts (see the module docstring)."""

    name = "rtb-lm"
    description = "Robotics Toolbox ik_LM (C++ Levenberg-Marquardt, Chan) on the URDF, with restarts"
    MODULES = ("roboticstoolbox", "spatialmath")
    PARAMS = {
        "ilimit": Param(30, positive_int, "a positive int", "iterations per search (rtb's ilimit)"),
        "slimit": Param(None, lambda x: x is None or positive_int(x), "a positive int or None",
                        "searches (rtb's slimit); None: as many as fit in max_iters"),
    }

    def _build(self, robot):
        return _Model(robot)

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        m = self.model_for(kin)
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        ilimit = int(min(self.ilimit, max_iters)) if max_iters > 0 else 1
        searches = self.slimit or max(1, max_iters // ilimit)
        tol = 0.5 * (tol_pos if kin.position_only else min(tol_pos, tol_rot)) ** 2
        Tep = np.eye(4)
        Tep[:3, :3] = target.R
        Tep[:3, 3] = target.p
        Tep.setflags(write=False)
        rng = np.random.default_rng(seed)
        q_ets = np.array(np.clip(np.asarray(q0, dtype=float), lo, hi)[m.perm])
        lo_ets, hi_ets = lo[m.perm], hi[m.perm]
        q_start = q_ets
        best_q = None
        total, done, stopped = 0, 0, "max_iters"
        for s in range(searches):
            if s > 0:
                if deadline_ns is not None and time.perf_counter_ns() > deadline_ns:
                    stopped = "timeout"
                    break
                q_ets = rng.uniform(lo_ets, hi_ets)
            sol = m.ets.ik_LM(Tep, q0=q_ets, ilimit=ilimit, slimit=1, tol=tol, mask=m.mask, joint_limits=True,
                              k=1.0, method="chan")
            done += 1
            total += int(sol.iterations)
            if sol.success:
                best_q = np.asarray(sol.q, dtype=float)
                break
        if best_q is None or not np.all(np.isfinite(best_q)):
            best_q = q_start  # rtb returns a fresh random q, not its last iterate, when a search fails
        q = np.empty(kin.dof)
        q[m.perm] = best_q
        return result(kin, target, q, tol_pos, tol_rot, total, stopped=stopped, restarts=done - 1)
