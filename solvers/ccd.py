"""Cyclic coordinate descent: one joint at a time, each turned to its best angle in closed form."""

from __future__ import annotations

import math

import numpy as np

from .base import Param, Solver, nonnegative, one_of, register
from .limits import limits_param, resolve
from .loop import Progress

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
    family = "numerical"
    PARAMS = {
        "rot_weight": Param(0.1, nonnegative, ">= 0", "w_o, orientation weight against position [m^2/rad^2]"),
        "order": Param("reverse", one_of(*CCD_ORDERS), " or ".join(CCD_ORDERS), "joint order within a sweep"),
        "limits": limits_param("wrap", "joint-limit handling (wrap: full-turn hinges by whole turns, then clamp)"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        self.limit_mode = resolve(self.limits)

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3, max_iters=200, *, seed=None, record=True,
              deadline_ns=None):
        # The sweep works on plain Python floats: its vectors have 3 entries, where a numpy call
        # costs more than the arithmetic (about 10x a float operation), and it is sequential.
        n = kin.dof
        limits = self.limit_mode.bind(kin)
        joint_value = limits.joint
        position_only = kin.position_only
        rows = list(kin.task_rows)
        wo = 0.0 if position_only else float(self.rot_weight)
        importance = self.order == "importance"
        reverse = list(range(n - 1, -1, -1))
        q = np.array(q0, dtype=float)
        limits.clip_start(q)
        gx, gy, gz = (float(v) for v in target.p)
        (g00, g01, g02), (g10, g11, g12), (g20, g21, g22) = np.asarray(target.R, dtype=float).tolist()
        w6 = np.ones(6)
        w6[3:] = wo
        run = Progress(target, position_only, tol_pos, tol_rot, max_iters, record, deadline_ns, norm="dot",
                       dof=len(q))
        e6 = run.e6
        sin, cos, atan2 = math.sin, math.cos, math.atan2
        while True:
            p, R, J6 = kin.fk_jacobian(q)
            if run.measure(p, R, q):
                break
            # A[j]: joint j's world axis (a slide's is its linear column); V[j] = (E - o_j)_perp = J_lin,j x a.
            A, V, slide = J6[3:].T.tolist(), [], []
            for j, (lx, ly, lz) in enumerate(J6[:3].T.tolist()):
                ax, ay, az = A[j]
                s = ax * ax + ay * ay + az * az < 0.25
                if s:
                    A[j] = [lx, ly, lz]
                    ax, ay, az = lx, ly, lz
                slide.append(s)
                V.append([ly * az - lz * ay, lz * ax - lx * az, lx * ay - ly * ax])
            ex, ey, ez = p.tolist()
            (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = R.tolist()
            if importance:
                order = np.argsort(-np.abs(J6[rows].T @ (w6[rows] * e6[rows])), kind="stable").tolist()
            else:
                order = reverse
            q_start = q.copy()
            qs = q.tolist()
            for j in order:
                ax, ay, az = A[j]
                dx, dy, dz = gx - ex, gy - ey, gz - ez
                ad = ax * dx + ay * dy + az * dz
                if slide[j]:
                    step = ad
                else:
                    hx, hy, hz = V[j]
                    vx, vy, vz = hx + dx - ax * ad, hy + dy - ay * ad, hz + dz - az * ad
                    K = vx * hx + vy * hy + vz * hz
                    S = ax * (hy * vz - hz * vy) + ay * (hz * vx - hx * vz) + az * (hx * vy - hy * vx)
                    if wo > 0.0:
                        # u_c: column c of the current rotation, u_c^goal: of the goal's.
                        ua0 = ax * c00 + ay * c10 + az * c20
                        ua1 = ax * c01 + ay * c11 + az * c21
                        ua2 = ax * c02 + ay * c12 + az * c22
                        ga0 = ax * g00 + ay * g10 + az * g20
                        ga1 = ax * g01 + ay * g11 + az * g21
                        ga2 = ax * g02 + ay * g12 + az * g22
                        dot = (g00 * c00 + g01 * c01 + g02 * c02 + g10 * c10 + g11 * c11 + g12 * c12
                               + g20 * c20 + g21 * c21 + g22 * c22)
                        K += wo * (dot - (ga0 * ua0 + ga1 * ua1 + ga2 * ua2))
                        sx = (c10 * g20 - c20 * g10) + (c11 * g21 - c21 * g11) + (c12 * g22 - c22 * g12)
                        sy = (c20 * g00 - c00 * g20) + (c21 * g01 - c01 * g21) + (c22 * g02 - c02 * g22)
                        sz = (c00 * g10 - c10 * g00) + (c01 * g11 - c11 * g01) + (c02 * g12 - c12 * g02)
                        S += wo * (ax * sx + ay * sy + az * sz)
                    step = atan2(S, K)
                qj = qs[j]
                new = joint_value(j, qj + step)
                step = new - qj
                qs[j] = new
                if step == 0.0:
                    continue
                if slide[j]:
                    tx, ty, tz = ax * step, ay * step, az * step
                else:
                    # Rot = so3_exp(a * step) (Rodrigues), as 9 floats
                    wx, wy, wz = ax * step, ay * step, az * step
                    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
                    if angle < 1e-12:
                        r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, -wz, wy, wz, 1.0, -wx, -wy, wx, 1.0
                    else:
                        kx, ky, kz = wx / angle, wy / angle, wz / angle
                        sn, cs = sin(angle), 1.0 - cos(angle)
                        r00 = 1.0 + cs * -(ky * ky + kz * kz)
                        r11 = 1.0 + cs * -(kx * kx + kz * kz)
                        r22 = 1.0 + cs * -(kx * kx + ky * ky)
                        r01 = -sn * kz + cs * (kx * ky)
                        r10 = sn * kz + cs * (kx * ky)
                        r02 = sn * ky + cs * (kx * kz)
                        r20 = -sn * ky + cs * (kx * kz)
                        r12 = -sn * kx + cs * (ky * kz)
                        r21 = sn * kx + cs * (ky * kz)
                    tx = r00 * hx + r01 * hy + r02 * hz - hx
                    ty = r10 * hx + r11 * hy + r12 * hz - hy
                    tz = r20 * hx + r21 * hy + r22 * hz - hz
                    c00, c10, c20 = r00 * c00 + r01 * c10 + r02 * c20, r10 * c00 + r11 * c10 + r12 * c20, \
                        r20 * c00 + r21 * c10 + r22 * c20
                    c01, c11, c21 = r00 * c01 + r01 * c11 + r02 * c21, r10 * c01 + r11 * c11 + r12 * c21, \
                        r20 * c01 + r21 * c11 + r22 * c21
                    c02, c12, c22 = r00 * c02 + r01 * c12 + r02 * c22, r10 * c02 + r11 * c12 + r12 * c22, \
                        r20 * c02 + r21 * c12 + r22 * c22
                    for k in range(j + 1, n):  # distal axes and lever arms turn with the joint
                        bx, by, bz = A[k]
                        A[k] = [r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
                                r20 * bx + r21 * by + r22 * bz]
                        bx, by, bz = V[k]
                        V[k] = [r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
                                r20 * bx + r21 * by + r22 * bz]
                ex, ey, ez = ex + tx, ey + ty, ez + tz  # dE = (tx, ty, tz)
                for k in range(j):  # proximal lever arms: (E - o_k)_perp changes by dE_perp
                    bx, by, bz = A[k]
                    t = bx * tx + by * ty + bz * tz
                    vk = V[k]
                    V[k] = [vk[0] + (tx - bx * t), vk[1] + (ty - by * t), vk[2] + (tz - bz * t)]
            q[:] = qs
            dq = q - q_start
            nrm = math.sqrt(float(dq @ dq))
            if not math.isfinite(nrm):
                q = q_start
                run.stop("error", "sweep produced a non-finite q; kept the last finite q")
                break
            run.stepped(nrm)
        return run.result(q)
