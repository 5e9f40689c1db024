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
- Restarts (rtb's ``slimit``, default rtb's own 100): a failed search restarts from a random q
  within the limits, drawn inside rtb's C++ code by Eigen's ``Random``, that is C's ``rand()``.
  ``ik_LM`` takes no seed, so a solve with a seed first calls C's ``srand`` with it (folded to
  32 bits): the restarts, and so the answer, are then a function of the seed. One ``ik_LM``
  call per solve, as a user makes it; ``IKResult.restarts`` is the searches rtb used, minus one.
- Under the harness's protocols rtb makes one search per call (:meth:`RtbLM.for_searches`:
  ``slimit=1``, ``ilimit`` the protocol's per-search cap), and the harness restarts it from its
  own seeded starts like every solver without a start sequence of its own: ``ik_LM`` accepts only
  one q0 (its C++ restarts draw their own), so one call per search is how a user gives it a
  sequence of starts.
- ``max_iters`` caps the iterations of each search: ``ilimit`` is min(ilimit, max_iters).
  rtb's C++ call cannot be interrupted, so a deadline does not stop it.
- When every search fails, ik_LM returns neither its last iterate nor its best one but the next
  random restart point (it counts ilimit + 1 iterations and slimit + 1 searches for it), and its
  C++ loop keeps no other. The adapter then reports no answer (``IKResult.answered`` False): the
  trial's answer and errors stay empty rather than show the start or a random point as rtb's.
- What is timed (:meth:`RtbLM.prepare`): ``srand`` and the ``ik_LM`` call. The target as a
  read-only 4x4 array, q0 clipped and in the ETS's joint order, the tolerance, and the answer's
  errors by MuJoCo FK are prepared or computed outside it.
"""

from __future__ import annotations

import ctypes

import numpy as np

from robots.chain import FIXED

from ..base import Param, positive_int, register
from ._common import PeerSolver, no_answer, result

_SRAND = None


def c_srand():
    """C's ``srand``, which seeds the ``rand()`` that rtb's C++ restarts draw from."""
    global _SRAND
    if _SRAND is None:
        _SRAND = ctypes.CDLL(None).srand
        _SRAND.argtypes = (ctypes.c_uint,)
        _SRAND.restype = None
    return _SRAND


def srand_seed(seed: int) -> int:
    """A seed of up to 64 bits folded to the 32 bits C's ``srand`` takes."""
    s = int(seed) & ((1 << 64) - 1)
    return (s ^ (s >> 32)) & 0xFFFFFFFF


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
        lim = robot.joint_limits
        self.lo, self.hi = lim[:, 0].copy(), lim[:, 1].copy()
        mask = np.zeros(6)
        mask[list(robot.task_rows)] = 1.0
        self.mask = None if len(robot.task_rows) == 6 else mask
        self.srand = c_srand()


@register
class RtbLM(PeerSolver):
    """roboticstoolbox ETS.ik_LM (C++), Chan's damping, rtb's own seeded restarts (see the module docstring)."""

    name = "rtb-lm"
    description = "Robotics Toolbox ik_LM (C++ Levenberg-Marquardt, Chan) on the URDF, with its own restarts"
    MODULES = ("roboticstoolbox", "spatialmath")
    PARAMS = {
        "ilimit": Param(30, positive_int, "a positive int", "iterations per search (rtb's ilimit)"),
        "slimit": Param(100, positive_int, "a positive int", "most searches (rtb's slimit)"),
    }

    def _build(self, robot):
        return _Model(robot)

    def for_searches(self, searches: int, cap: int):
        """rtb-lm with ``slimit=searches`` searches of ``ilimit=cap`` iterations each (the protocols ask for
        one: the harness gives each search its start)."""
        if self.ilimit == cap and self.slimit == searches:
            return self
        return type(self)(**dict(self.params, ilimit=int(cap), slimit=int(searches)))

    def prepare(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True):
        m = self.model_for(kin)
        ilimit = int(min(self.ilimit, max_iters)) if max_iters > 0 else 1
        slimit = int(self.slimit)
        tol = 0.5 * (tol_pos if kin.position_only else min(tol_pos, tol_rot)) ** 2
        Tep = np.eye(4)
        Tep[:3, :3] = target.R
        Tep[:3, 3] = target.p
        Tep.setflags(write=False)
        q_start = np.clip(np.asarray(q0, dtype=float), m.lo, m.hi)
        q_ets = np.array(q_start[m.perm])  # writable: rtb's binding refuses a read-only q0
        ik_LM, mask, srand = m.ets.ik_LM, m.mask, m.srand
        cseed = None if seed is None else srand_seed(seed)

        def call(deadline_ns=None):
            if cseed is not None:
                srand(cseed)
            return ik_LM(Tep, q0=q_ets, ilimit=ilimit, slimit=slimit, tol=tol, mask=mask, joint_limits=True,
                         k=1.0, method="chan")

        def finish(sol):
            q_ans = np.asarray(sol.q, dtype=float)
            restarts = min(int(sol.searches), slimit) - 1
            if not sol.success or not np.all(np.isfinite(q_ans)):  # a fresh random q, not an iterate of rtb's
                return no_answer(q_start, int(sol.iterations), restarts,
                                 "ik_LM failed; it returns its next random restart point, not an iterate")
            q = np.empty(kin.dof)
            q[m.perm] = q_ans
            return result(kin, target, q, tol_pos, tol_rot, int(sol.iterations), restarts=restarts)

        return call, finish
