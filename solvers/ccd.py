"""Cyclic coordinate descent: one joint at a time, each turned to its best angle in closed form."""

from __future__ import annotations

import math
import time

import numpy as np

from robots.spatial import so3_exp, so3_log

from .base import (FULL_TURN, LIMIT_MODES, IKResult, Param, Solver, full_turn_hinges, nonnegative, one_of,
                   register)

CCD_ORDERS = ("reverse", "importance")


@register
class CCD(Solver):
    """Cyclic coordinate descent (CCD), with orientation (Wang & Chen 1991).

    One iteration is one sweep over the joints, from the last to the first (``order="reverse"``)
    or in decreasing order of importance |J_j^T W e| at the start of the sweep
    (``order="importance"``). Joint j (world axis a through point o) is turned by the angle phi
    that maximises

        g(phi) = w_p (G - o) . Rot(a, phi) (E - o) + w_o sum_c u_c^goal . Rot(a, phi) u_c

    (E the end effector, G the goal, u_c the columns of the end-effector and goal rotations;
    w_p = 1, w_o = ``rot_weight`` [m^2/rad^2]; position-only robots use w_o = 0). Only the
    components perpendicular to a depend on phi, and with v_h = (E - o)_perp, v_d = (G - o)_perp:

        g(phi) = const + K cos(phi) + S sin(phi),
        K = w_p v_d . v_h + w_o sum_c (u_c^goal . u_c - (a . u_c^goal)(a . u_c)),
        S = w_p a . (v_h x v_d) + w_o sum_c a . (u_c x u_c^goal),

    so phi* = atan2(S, K); it is then clamped to the joint's limits. A slide joint moves by
    a . (G - E). The geometry of the sweep comes from one FK and Jacobian per sweep: a is the
    angular column of J, and (E - o)_perp = J_lin,j x a; after each joint turn, E, the rotation
    and the distal joints' axes are turned with it and the proximal joints' lever arms updated,
    so the sweep needs no further kinematics calls.
    """

    name = "ccd"
    description = "cyclic coordinate descent: each joint turned to its best angle, last to first"
    family = "heuristic"
    PARAMS = {
        "rot_weight": Param(0.1, nonnegative, ">= 0", "w_o, orientation weight against position [m^2/rad^2]"),
        "order": Param("reverse", one_of(*CCD_ORDERS), " or ".join(CCD_ORDERS), "joint order within a sweep"),
        "limits": Param("wrap", one_of(*LIMIT_MODES), " or ".join(LIMIT_MODES),
                        "joint-limit handling (wrap: full-turn hinges by whole turns, then clamp)"),
    }

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        n = kin.dof
        lo, hi = kin.joint_limits[:, 0], kin.joint_limits[:, 1]
        clamp = self.limits != "ignore"
        turn = np.zeros(n, dtype=bool)
        if self.limits == "wrap":
            t = full_turn_hinges(kin)
            if t is not None:
                turn[t] = True
        position_only = kin.position_only
        rows = list(kin.task_rows)
        wo = 0.0 if position_only else float(self.rot_weight)
        importance = self.order == "importance"
        reverse = list(range(n - 1, -1, -1))
        q = np.array(q0, dtype=float)
        if clamp:
            np.clip(q, lo, hi, out=q)
        G, Rg = target.p, target.R
        hist = np.zeros((max_iters + 1, 3)) if record else None
        w6 = np.ones(6)
        w6[3:] = wo
        status, message, it = "max_iters", "", 0
        e6 = np.zeros(6)
        while True:
            p, R, J6 = kin.fk_jacobian(q)
            e6[:3] = G - p
            if position_only:
                e6[3:] = 0.0
                rot_err = 0.0
            else:
                e6[3:] = so3_log(Rg @ R.T)
                rot_err = math.sqrt(float(e6[3:] @ e6[3:]))
            pos_err = math.sqrt(float(e6[:3] @ e6[:3]))
            if record:
                hist[it, 0], hist[it, 1] = pos_err, rot_err
            if pos_err <= tol_pos and rot_err <= tol_rot:
                status = "converged"
                break
            if it >= max_iters:
                break
            if deadline_ns is not None and time.perf_counter_ns() > deadline_ns:
                status, message = "timeout", "per-solve time budget exceeded"
                break
            A = J6[3:].T.copy()  # (n, 3) joint axes (zero for a slide)
            Jl = J6[:3].T
            slide = np.einsum("ij,ij->i", A, A) < 0.25
            A[slide] = Jl[slide]  # a slide's axis is its linear column
            V = np.cross(Jl, A)  # (E - o)_perp for each hinge
            E = p.copy()
            Rc = R.copy()
            if importance:
                order = np.argsort(-np.abs(J6[rows].T @ (w6[rows] * e6[rows])), kind="stable").tolist()
            else:
                order = reverse
            q_start = q.copy()
            for j in order:
                a = A[j]
                d = G - E
                if slide[j]:
                    step = float(a @ d)
                else:
                    vh = V[j]
                    vd = vh + d - a * float(a @ d)
                    K = float(vd @ vh)
                    S = float(a @ np.cross(vh, vd))
                    if wo > 0.0:
                        ua = a @ Rc  # a . u_c for each column c
                        ga = a @ Rg
                        K += wo * (float(np.einsum("ij,ij->", Rg, Rc)) - float(ga @ ua))
                        S += wo * float(a @ np.cross(Rc.T, Rg.T).sum(axis=0))
                    step = math.atan2(S, K)
                new = q[j] + step
                if turn[j] and (new > hi[j] or new < lo[j]):
                    new -= FULL_TURN * math.floor((new - lo[j]) / FULL_TURN)
                if clamp:
                    new = min(hi[j], max(lo[j], new))
                step = new - q[j]
                q[j] = new
                if step == 0.0:
                    continue
                if slide[j]:
                    dE = a * step
                    E += dE
                else:
                    Rot = so3_exp(a * step)
                    dE = Rot @ V[j] - V[j]
                    E += dE
                    Rc = Rot @ Rc
                    if j + 1 < n:
                        A[j + 1:] = A[j + 1:] @ Rot.T
                        V[j + 1:] = V[j + 1:] @ Rot.T
                if j > 0:  # proximal lever arms: (E - o_k)_perp changes by dE_perp
                    Ak = A[:j]
                    V[:j] += dE - Ak * (Ak @ dE)[:, None]
            dq = q - q_start
            nrm = math.sqrt(float(dq @ dq))
            if not math.isfinite(nrm):
                q = q_start
                status, message = "error", "sweep produced a non-finite q; kept the last finite q"
                break
            if record:
                hist[it, 2] = nrm
            it += 1
        return IKResult(q=q.copy(), success=status == "converged", iterations=it, pos_err=pos_err,
                        rot_err=rot_err, status=status, history=hist[: it + 1].copy() if record else None,
                        message=message)
