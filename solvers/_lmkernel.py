"""Compiled kernels of the fast LM solver: chain FK and Jacobian, the 6D error, a damped
normal-equation step and whole solves with restarts, for one target or a batch.

It is one file, longer than the others, because numba compiles and caches each kernel together
with the kernels it calls from the same module's globals, and :func:`solvers.fast.kernels` gets
the interpreted fallback by loading this one file a second time with numba switched off.

Every function here is written once in plain Python over numpy arrays and scalars and is
compiled by numba (``cache=True``, so the machine code is reused across processes) when numba
is importable. Without numba, or with the environment variable ``IKBENCH_NO_NUMBA=1``, the very
same source runs interpreted: correct but some 1000x slower. :func:`solvers.fast.kernels`
loads an interpreted copy on demand, which is how the fallback is tested in-process.

Packed model (from :class:`robots.Chain`, see :func:`solvers.fast.pack_chain`):

* ``MI`` int64: ``[L, dof, type_0, qindex_0, ..., type_{L-1}, qindex_{L-1}]`` with type 0 fixed,
  1 hinge, 2 slide, 3 hinge about the link's own z axis through its origin (a shortcut).
* ``MF`` float64: per link ``LINK`` = 19 values (pos 3, R 9 row-major, axis 3, anchor 3, q0), then
  the site's pos (3) and R (9), the limits lo (dof) and hi (dof), the 6 task-row weights, a
  position-only flag, and per joint the period 2 pi of a hinge whose range spans a full turn (else 0).

Nothing in the iteration allocates: a solve takes its work arrays from one buffer allocated
when it starts.
"""

from __future__ import annotations

import math
import os

import numpy as np

PURE = bool(globals().get("PURE", False)) or os.environ.get("IKBENCH_NO_NUMBA", "") not in ("", "0")
if not PURE:
    try:
        import numba
        from numba import types as _nbtypes
    except ImportError:  # the optional compiled path; the interpreted one below stays correct
        PURE = True

if PURE:
    def jit(parallel=False):
        return lambda f: f

    prange = range

    def _now_ns(buf):
        import time
        return time.perf_counter_ns()
else:
    def jit(parallel=False):
        # nogil: batch callers may use threads; no fastmath, so compiled equals interpreted
        # to rounding and results do not depend on the instruction set.
        return numba.njit(cache=True, nogil=True, parallel=parallel)

    prange = numba.prange
    # CLOCK_MONOTONIC is what time.perf_counter_ns reads on Linux, so deadlines compare directly.
    # Resolved by symbol name at load time, which keeps the function cacheable.
    _clock_gettime = _nbtypes.ExternalFunction("clock_gettime", _nbtypes.int32(_nbtypes.int32, _nbtypes.voidptr))

    @jit()
    def _now_ns(buf):
        _clock_gettime(1, buf.ctypes)
        return buf[0] * 1000000000 + buf[1]

LINK = 19  # floats per link in MF
RESTART_MARGIN = 0.2  # fraction of a joint's range that restarts avoid at each end (see solve_one)
FIXED, HINGE, SLIDE, HINGE_Z = 0, 1, 2, 3  # HINGE_Z: a hinge about the link's z axis through its origin
# status codes, indices into solvers.STATUSES
ST_CONVERGED, ST_MAX_ITERS, ST_SINGULAR, ST_UNREACHABLE, ST_ERROR, ST_TIMEOUT = 0, 1, 2, 3, 4, 5
# cfg: per-solve settings, one float array
C_TOL_POS, C_TOL_ROT, C_MAX_ITERS, C_SEARCH_ITERS, C_MAX_RESTARTS, C_LAMBDA, C_WBAR, C_MAX_STEP, C_STALL, \
    C_PROGRESS, C_CLOSEST, NCFG = range(12)
# info: per-solve outputs
I_STATUS, I_ITERS, I_POS, I_ROT, I_RESTARTS, NINFO = range(6)
# MRG32k3a (L'Ecuyer 1999): float arithmetic below 2^53, identical compiled and interpreted.
M1 = 4294967087.0
M2 = 4294944443.0


@jit()
def fk_jac(MF, MI, q, p, R, J, want_jac, tmp):
    """End-effector position p (3,) [m], rotation R (3, 3) and, if want_jac, the geometric Jacobian J
    (6, dof) at q, written in place (every column; zero for a joint that is not on the chain).
    tmp: scratch (6 * dof + 9,).

    Frames follow robots.Chain exactly: P += R pos, R = R R_link, then a hinge rotates by
    t = q - q0 about its axis through its anchor (R <- R (cos t I + sin t [a]x + (1 - cos t) a a^T),
    P <- P + R_old an - R_new an), a slide moves P by t R a. Jacobian columns: hinge a x (p - o), a;
    slide a, 0 (world-frame axis a and anchor o). A hinge about its frame's z axis through its origin
    (every joint of the built-in arms) takes a shortcut: two columns of R turn by t, P stays.
    The frame is kept in scalars, so the compiler holds it in registers.
    """
    L = MI[0]
    P0 = 0.0
    P1 = 0.0
    P2 = 0.0
    R00 = 1.0
    R01 = 0.0
    R02 = 0.0
    R10 = 0.0
    R11 = 1.0
    R12 = 0.0
    R20 = 0.0
    R21 = 0.0
    R22 = 1.0
    for l in range(L):
        b = LINK * l
        kind = MI[2 + 2 * l]
        qi = MI[3 + 2 * l]
        x = MF[b]
        y = MF[b + 1]
        z = MF[b + 2]
        P0 += R00 * x + R01 * y + R02 * z
        P1 += R10 * x + R11 * y + R12 * z
        P2 += R20 * x + R21 * y + R22 * z
        m00 = MF[b + 3]
        m01 = MF[b + 4]
        m02 = MF[b + 5]
        m10 = MF[b + 6]
        m11 = MF[b + 7]
        m12 = MF[b + 8]
        m20 = MF[b + 9]
        m21 = MF[b + 10]
        m22 = MF[b + 11]
        t00 = R00 * m00 + R01 * m10 + R02 * m20
        t01 = R00 * m01 + R01 * m11 + R02 * m21
        t02 = R00 * m02 + R01 * m12 + R02 * m22
        t10 = R10 * m00 + R11 * m10 + R12 * m20
        t11 = R10 * m01 + R11 * m11 + R12 * m21
        t12 = R10 * m02 + R11 * m12 + R12 * m22
        t20 = R20 * m00 + R21 * m10 + R22 * m20
        t21 = R20 * m01 + R21 * m11 + R22 * m21
        t22 = R20 * m02 + R21 * m12 + R22 * m22
        R00 = t00
        R01 = t01
        R02 = t02
        R10 = t10
        R11 = t11
        R12 = t12
        R20 = t20
        R21 = t21
        R22 = t22
        if kind == FIXED:
            continue
        t = q[qi] - MF[b + 18]
        if kind == HINGE_Z:
            s = math.sin(t)
            c = math.cos(t)
            x = R00
            y = R01
            R00 = x * c + y * s
            R01 = y * c - x * s
            x = R10
            y = R11
            R10 = x * c + y * s
            R11 = y * c - x * s
            x = R20
            y = R21
            R20 = x * c + y * s
            R21 = y * c - x * s
            w0 = R02
            w1 = R12
            w2 = R22
            o0 = P0
            o1 = P1
            o2 = P2
        else:
            a0 = MF[b + 12]
            a1 = MF[b + 13]
            a2 = MF[b + 14]
            n0 = MF[b + 15]
            n1 = MF[b + 16]
            n2 = MF[b + 17]
            o0 = P0 + R00 * n0 + R01 * n1 + R02 * n2
            o1 = P1 + R10 * n0 + R11 * n1 + R12 * n2
            o2 = P2 + R20 * n0 + R21 * n1 + R22 * n2
            if kind == HINGE:
                s = math.sin(t)
                c = math.cos(t)
                v = 1.0 - c
                # Rodrigues' rotation in the link frame
                r00 = c + v * a0 * a0
                r01 = v * a0 * a1 - s * a2
                r02 = v * a0 * a2 + s * a1
                r10 = v * a1 * a0 + s * a2
                r11 = c + v * a1 * a1
                r12 = v * a1 * a2 - s * a0
                r20 = v * a2 * a0 - s * a1
                r21 = v * a2 * a1 + s * a0
                r22 = c + v * a2 * a2
                x = R00
                y = R01
                z = R02
                R00 = x * r00 + y * r10 + z * r20
                R01 = x * r01 + y * r11 + z * r21
                R02 = x * r02 + y * r12 + z * r22
                x = R10
                y = R11
                z = R12
                R10 = x * r00 + y * r10 + z * r20
                R11 = x * r01 + y * r11 + z * r21
                R12 = x * r02 + y * r12 + z * r22
                x = R20
                y = R21
                z = R22
                R20 = x * r00 + y * r10 + z * r20
                R21 = x * r01 + y * r11 + z * r21
                R22 = x * r02 + y * r12 + z * r22
                P0 = o0 - (R00 * n0 + R01 * n1 + R02 * n2)
                P1 = o1 - (R10 * n0 + R11 * n1 + R12 * n2)
                P2 = o2 - (R20 * n0 + R21 * n1 + R22 * n2)
            w0 = R00 * a0 + R01 * a1 + R02 * a2
            w1 = R10 * a0 + R11 * a1 + R12 * a2
            w2 = R20 * a0 + R21 * a1 + R22 * a2
            if kind == SLIDE:
                P0 += w0 * t
                P1 += w1 * t
                P2 += w2 * t
        tmp[6 * qi] = w0
        tmp[6 * qi + 1] = w1
        tmp[6 * qi + 2] = w2
        tmp[6 * qi + 3] = o0
        tmp[6 * qi + 4] = o1
        tmp[6 * qi + 5] = o2
    s0 = LINK * L
    x = MF[s0]
    y = MF[s0 + 1]
    z = MF[s0 + 2]
    p0 = P0 + R00 * x + R01 * y + R02 * z
    p1 = P1 + R10 * x + R11 * y + R12 * z
    p2 = P2 + R20 * x + R21 * y + R22 * z
    p[0] = p0
    p[1] = p1
    p[2] = p2
    m00 = MF[s0 + 3]
    m01 = MF[s0 + 4]
    m02 = MF[s0 + 5]
    m10 = MF[s0 + 6]
    m11 = MF[s0 + 7]
    m12 = MF[s0 + 8]
    m20 = MF[s0 + 9]
    m21 = MF[s0 + 10]
    m22 = MF[s0 + 11]
    R[0, 0] = R00 * m00 + R01 * m10 + R02 * m20
    R[0, 1] = R00 * m01 + R01 * m11 + R02 * m21
    R[0, 2] = R00 * m02 + R01 * m12 + R02 * m22
    R[1, 0] = R10 * m00 + R11 * m10 + R12 * m20
    R[1, 1] = R10 * m01 + R11 * m11 + R12 * m21
    R[1, 2] = R10 * m02 + R11 * m12 + R12 * m22
    R[2, 0] = R20 * m00 + R21 * m10 + R22 * m20
    R[2, 1] = R20 * m01 + R21 * m11 + R22 * m21
    R[2, 2] = R20 * m02 + R21 * m12 + R22 * m22
    if not want_jac:
        return
    # every column is written: a joint off the path to the site (a gripper finger on a side branch)
    # has no link here and does not move the site, so its column is zero, not whatever J held
    for i in range(MI[1]):
        for r in range(6):
            J[r, i] = 0.0
    for l in range(L):
        kind = MI[2 + 2 * l]
        if kind == FIXED:
            continue
        qi = MI[3 + 2 * l]
        w0 = tmp[6 * qi]
        w1 = tmp[6 * qi + 1]
        w2 = tmp[6 * qi + 2]
        if kind == SLIDE:
            J[0, qi] = w0
            J[1, qi] = w1
            J[2, qi] = w2
            J[3, qi] = 0.0
            J[4, qi] = 0.0
            J[5, qi] = 0.0
        else:
            d0 = p0 - tmp[6 * qi + 3]
            d1 = p1 - tmp[6 * qi + 4]
            d2 = p2 - tmp[6 * qi + 5]
            J[0, qi] = w1 * d2 - w2 * d1
            J[1, qi] = w2 * d0 - w0 * d2
            J[2, qi] = w0 * d1 - w1 * d0
            J[3, qi] = w0
            J[4, qi] = w1
            J[5, qi] = w2


@jit()
def pose_error(pt, Rt, p, R, e, position_only):
    """Error twist e (6,): pt - p [m] and log(Rt R^T) [rad] (robots.so3_log's branches); returns
    (pos_err, rot_err); rotation rows zero and rot_err 0 when position_only."""
    e[0] = pt[0] - p[0]
    e[1] = pt[1] - p[1]
    e[2] = pt[2] - p[2]
    pe = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if position_only:
        e[3] = 0.0
        e[4] = 0.0
        e[5] = 0.0
        return pe, 0.0
    # E = Rt @ R.T
    E00 = Rt[0, 0] * R[0, 0] + Rt[0, 1] * R[0, 1] + Rt[0, 2] * R[0, 2]
    E01 = Rt[0, 0] * R[1, 0] + Rt[0, 1] * R[1, 1] + Rt[0, 2] * R[1, 2]
    E02 = Rt[0, 0] * R[2, 0] + Rt[0, 1] * R[2, 1] + Rt[0, 2] * R[2, 2]
    E10 = Rt[1, 0] * R[0, 0] + Rt[1, 1] * R[0, 1] + Rt[1, 2] * R[0, 2]
    E11 = Rt[1, 0] * R[1, 0] + Rt[1, 1] * R[1, 1] + Rt[1, 2] * R[1, 2]
    E12 = Rt[1, 0] * R[2, 0] + Rt[1, 1] * R[2, 1] + Rt[1, 2] * R[2, 2]
    E20 = Rt[2, 0] * R[0, 0] + Rt[2, 1] * R[0, 1] + Rt[2, 2] * R[0, 2]
    E21 = Rt[2, 0] * R[1, 0] + Rt[2, 1] * R[1, 1] + Rt[2, 2] * R[1, 2]
    E22 = Rt[2, 0] * R[2, 0] + Rt[2, 1] * R[2, 1] + Rt[2, 2] * R[2, 2]
    cs = (E00 + E11 + E22 - 1.0) * 0.5
    cs = min(1.0, max(-1.0, cs))
    v0 = E21 - E12
    v1 = E02 - E20
    v2 = E10 - E01
    sn = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    ang = math.atan2(sn, cs)
    if ang < 1e-8:
        e[3] = 0.5 * v0
        e[4] = 0.5 * v1
        e[5] = 0.5 * v2
    elif ang < math.pi - 1e-4:
        k = ang / (2.0 * sn)
        e[3] = v0 * k
        e[4] = v1 * k
        e[5] = v2 * k
    else:
        # near pi: sym(E) - cos I = (1 - cos) a a^T; its column with the largest diagonal entry,
        # normalised, is the axis; the sign comes from the skew part (robots.so3_log's rule)
        B00 = E00 - cs
        B11 = E11 - cs
        B22 = E22 - cs
        if B00 >= B11 and B00 >= B22:
            x = B00
            y = 0.5 * (E01 + E10)
            z = 0.5 * (E02 + E20)
        elif B11 >= B22:
            x = 0.5 * (E01 + E10)
            y = B11
            z = 0.5 * (E12 + E21)
        else:
            x = 0.5 * (E02 + E20)
            y = 0.5 * (E12 + E21)
            z = B22
        r = math.sqrt(x * x + y * y + z * z)
        x /= r
        y /= r
        z /= r
        if x * v0 + y * v1 + z * v2 < 0.0:
            x = -x
            y = -y
            z = -z
        e[3] = x * ang
        e[4] = y * ang
        e[5] = z * ang
    re = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
    return pe, re


@jit()
def _factor_solve(A, g, dq, dof):
    """Solve A dq = g for symmetric positive definite A (dof x dof, lower triangle used, overwritten by its
    Cholesky factor with the reciprocals of its diagonal on the diagonal). Returns False when A is not
    positive definite."""
    for j in range(dof):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        inv = 1.0 / math.sqrt(s)
        A[j, j] = inv
        for i in range(j + 1, dof):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s * inv
    for i in range(dof):  # L y = g
        s = g[i]
        for k in range(i):
            s -= A[i, k] * dq[k]
        dq[i] = s * A[i, i]
    for i in range(dof - 1, -1, -1):  # L^T dq = y
        s = dq[i]
        for k in range(i + 1, dof):
            s -= A[k, i] * dq[k]
        dq[i] = s * A[i, i]
    return True


@jit()
def lm_step(J, e, dof, damp, A, A0, g, dq, q, lo, hi, free):
    """Damped normal-equation step on the free joints F:
    (J_F^T J_F + damp I) dq_F = J_F^T e, dq = 0 off F (J and e already weighted by the task rows).

    Joint limits by an active set: F starts without the joints that sit on a limit (within 1e-12) with
    the gradient J^T e pushing them outward; a joint whose solved step still pushes it out of a limit it
    sits on leaves F and the step is solved again. The other joints then move along the limit instead of
    the clamp eating the step. Returns False when the factorisation fails (A not positive definite,
    which needs damp <= 0 at a singularity). A0 keeps the full system for the re-solves.
    """
    nblocked = 0
    e0 = e[0]
    e1 = e[1]
    e2 = e[2]
    e3 = e[3]
    e4 = e[4]
    e5 = e[5]
    for i in range(dof):
        c0 = J[0, i]
        c1 = J[1, i]
        c2 = J[2, i]
        c3 = J[3, i]
        c4 = J[4, i]
        c5 = J[5, i]
        g[i] = c0 * e0 + c1 * e1 + c2 * e2 + c3 * e3 + c4 * e4 + c5 * e5
        for j in range(i + 1):
            A0[i, j] = c0 * J[0, j] + c1 * J[1, j] + c2 * J[2, j] + c3 * J[3, j] + c4 * J[4, j] + c5 * J[5, j]
    for i in range(dof):
        A0[i, i] += damp
        if (g[i] < 0.0 and q[i] <= lo[i] + 1e-12) or (g[i] > 0.0 and q[i] >= hi[i] - 1e-12):
            free[i] = 0.0
            nblocked += 1
        else:
            free[i] = 1.0
    for _ in range(dof + 1):
        # the system with the held joints as identity rows and a zero right-hand side
        for i in range(dof):
            if nblocked == 0:
                for j in range(i + 1):
                    A[i, j] = A0[i, j]
            elif free[i] == 0.0:
                for j in range(i):
                    A[i, j] = 0.0
                A[i, i] = 1.0
                g[i] = 0.0
            else:
                for j in range(i + 1):
                    A[i, j] = A0[i, j] if free[j] != 0.0 else 0.0
        if not _factor_solve(A, g, dq, dof):
            return False
        blocked = False
        for i in range(dof):
            if free[i] != 0.0 and ((dq[i] < 0.0 and q[i] <= lo[i] + 1e-12) or (dq[i] > 0.0 and q[i] >= hi[i] - 1e-12)):
                free[i] = 0.0
                blocked = True
                nblocked += 1
        if not blocked:
            return True
    return True


@jit()
def rng_uniform(s):
    """Next uniform in (0, 1) from the MRG32k3a state s (6,), advanced in place."""
    p1 = 1403580.0 * s[1] - 810728.0 * s[0]
    p1 -= math.floor(p1 / M1) * M1
    s[0] = s[1]
    s[1] = s[2]
    s[2] = p1
    p2 = 527612.0 * s[5] - 1370589.0 * s[3]
    p2 -= math.floor(p2 / M2) * M2
    s[3] = s[4]
    s[4] = s[5]
    s[5] = p2
    d = p1 - p2
    if d <= 0.0:
        d += M1
    return d / (M1 + 1.0)


if PURE:
    def rng_seed(seed, s):
        """Fill the MRG32k3a state s (6,) from a 63-bit seed by splitmix64 (Python-int version)."""
        x = int(seed) & 0xFFFFFFFFFFFFFFFF
        m = 0xFFFFFFFFFFFFFFFF
        for k in range(6):
            x = (x + 0x9E3779B97F4A7C15) & m
            z = x
            z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
            z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
            z = z ^ (z >> 31)
            s[k] = float(z % 4294944442 + 1)
else:
    @jit()
    def rng_seed(seed, s):
        """Fill the MRG32k3a state s (6,) from a 63-bit seed by splitmix64 (wrapping uint64 arithmetic)."""
        x = np.uint64(seed)
        for k in range(6):
            x = x + np.uint64(0x9E3779B97F4A7C15)
            z = x
            z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            z = z ^ (z >> np.uint64(31))
            s[k] = float(z % np.uint64(4294944442)) + 1.0


@jit()
def _restart(q, lo, hi, rng, restarts, dof):
    """A fresh start into q: uniform in the middle 60% of each range, or for every 4th restart the whole
    range, so starts next to the limits are never ruled out while fewer searches leave through one."""
    m = 0.0 if restarts % 4 == 0 else RESTART_MARGIN
    for i in range(dof):
        q[i] = lo[i] + (hi[i] - lo[i]) * (m + (1.0 - 2.0 * m) * rng_uniform(rng))


@jit()
def _next_start(q, starts, lo, hi, rng, k, dof):
    """The start of search k >= 1 into q: the caller's starts[k] (inside the limits) where given, else a
    random one (:func:`_restart`)."""
    if k < starts.shape[0]:
        for i in range(dof):
            q[i] = min(hi[i], max(lo[i], starts[k, i]))
    else:
        _restart(q, lo, hi, rng, k, dof)


@jit()
def _nearest_turn(x, x0, lo, hi, per):
    """x moved by whole periods ``per`` (a full-turn hinge; 0: none) toward x0 while it stays in [lo, hi]."""
    if per > 0.0:
        while x - x0 > 0.5 * per and x - per >= lo:
            x -= per
        while x0 - x > 0.5 * per and x + per <= hi:
            x += per
    return x


@jit()
def solve_one(MF, MI, pt, Rt, q0, qstart, starts, cfg, deadline, rng, q_out, info, hist, work, clk):
    """A whole solve: damped LM from qstart, then from random configurations until converged or out of budget.

    Per iteration: FK, Jacobian and error at q; converged when pos_err <= tol_pos and rot_err <= tol_rot;
    else the Sugihara-damped step (J^T W J + (lambda E + wbar) I) dq = J^T W e with E = e^T W e / 2,
    |dq| scaled to <= max_step, q <- q + dq kept in the limits: a hinge whose range spans at least a full
    turn wraps by 2 pi (the same pose), any other joint stops at its limit (see lm_step for the joints held
    there). A search ends after search_iters iterations, or, where a later search exists (restarts and
    iterations left), after `stall` iterations in a row in which its best E did not fall below `progress`
    times the previous best while it is farther than 10 tolerances from the target: the last search runs to
    its cap. Search k >= 1 starts at starts[k] when k < starts.shape[0] (a caller's sequence of starts; row 0
    is not used), else at a random configuration (uniform in the middle 60% of each range, every 4th restart
    in the whole range). Budget: max_iters iterations in total, max_restarts restarts, and the deadline
    (``deadline``, perf_counter_ns; 0 = none, checked every 8 iterations; an argument of its own, not in
    cfg, so that a caller's settings stay one cached array while every solve has its own deadline).

    With cfg[C_CLOSEST] set, a converged search does not end the solve: its q (each full-turn hinge
    moved by whole turns toward q0 within the limits, the same pose) is kept when it is nearer q0 than
    the converged ones before it, and the next search starts, until the restarts or iterations run out
    (or the deadline passes); the answer is the converged q nearest q0 (|q - q0| over the joints).

    The first search starts at qstart (q0 itself, or a start the caller computed from it, such as the closed
    form's nearest solution); q0 is the reference of the closest mode. Both are taken within the limits.

    Writes the configuration of the converged search, or the best q seen (the lowest
    max(pos_err / tol_pos, rot_err / tol_rot), the harness's measure of a best answer), to q_out; info
    gets status, iterations, pos_err, rot_err, restarts of that q. hist (rows >= max_iters + 1, or 0 rows)
    gets per-iteration pos_err, rot_err, |dq|.
    """
    L = MI[0]
    dof = MI[1]
    so = LINK * L + 12
    lo = MF[so: so + dof]
    hi = MF[so + dof: so + 2 * dof]
    w = MF[so + 2 * dof: so + 2 * dof + 6]
    position_only = MF[so + 2 * dof + 6] != 0.0
    per = MF[so + 2 * dof + 7: so + 3 * dof + 7]
    full = w[0] == 1.0 and w[1] == 1.0 and w[2] == 1.0 and w[3] == 1.0 and w[4] == 1.0 and w[5] == 1.0
    tol_pos = cfg[C_TOL_POS]
    tol_rot = cfg[C_TOL_ROT]
    max_iters = int(cfg[C_MAX_ITERS])
    search_iters = int(cfg[C_SEARCH_ITERS])
    max_restarts = int(cfg[C_MAX_RESTARTS])
    lam = cfg[C_LAMBDA]
    wbar = cfg[C_WBAR]
    max_step = cfg[C_MAX_STEP]
    stall_n = int(cfg[C_STALL])
    progress = cfg[C_PROGRESS]
    record = hist.shape[0] > 0
    closest = cfg[C_CLOSEST] != 0.0
    # carve the work buffer: q, dq, best_q, g, p, e, R, J, A, tmp, free, A0, qs (the clipped start)
    q = work[0: dof]
    dq = work[dof: 2 * dof]
    best_q = work[2 * dof: 3 * dof]
    g = work[3 * dof: 4 * dof]
    p = work[4 * dof: 4 * dof + 3]
    e = work[4 * dof + 3: 4 * dof + 9]
    o = 4 * dof + 9
    R = work[o: o + 9].reshape((3, 3))
    o += 9
    J = work[o: o + 6 * dof].reshape((6, dof))
    o += 6 * dof
    A = work[o: o + dof * dof].reshape((dof, dof))
    o += dof * dof
    tmp = work[o: o + 6 * dof + 9]
    o += 6 * dof + 9
    free = work[o: o + dof]
    o += dof
    A0 = work[o: o + dof * dof].reshape((dof, dof))
    o += dof * dof
    qs = work[o: o + dof]
    for i in range(dof):
        if not (abs(q0[i]) < math.inf and abs(qstart[i]) < math.inf):
            info[I_STATUS] = -1  # bad input: the caller raises
            return
        qs[i] = min(hi[i], max(lo[i], q0[i]))
        q[i] = min(hi[i], max(lo[i], qstart[i]))
        best_q[i] = q[i]
    for k in range(1, starts.shape[0]):
        for i in range(dof):
            if not abs(starts[k, i]) < math.inf:
                info[I_STATUS] = -2  # a start that is not finite: the caller raises
                return
    best_score = math.inf
    best_pe = math.inf
    best_re = math.inf
    status = ST_MAX_ITERS
    it = 0
    restarts = 0
    search_it = 0
    search_best = math.inf
    since_better = 0
    found = False  # closest: a search has converged
    near_d = math.inf
    while True:
        fk_jac(MF, MI, q, p, R, J, True, tmp)
        pe, re = pose_error(pt, Rt, p, R, e, position_only)
        E = 0.0
        for k in range(6):
            E += w[k] * e[k] * e[k]
        E *= 0.5
        if not (E < math.inf):
            if not found:
                status = ST_ERROR
            break
        if record:
            hist[it, 0] = pe
            hist[it, 1] = re
            hist[it, 2] = 0.0
        score = max(pe / tol_pos, re / tol_rot)
        if score < best_score and not found:
            best_score = score
            best_pe = pe
            best_re = re
            for i in range(dof):
                best_q[i] = q[i]
        if pe <= tol_pos and re <= tol_rot:
            if not closest:
                status = ST_CONVERGED
                best_pe = pe
                best_re = re
                for i in range(dof):
                    best_q[i] = q[i]
                break
            d = 0.0
            for i in range(dof):
                x = _nearest_turn(q[i], qs[i], lo[i], hi[i], per[i])
                dq[i] = x  # dq is free between steps: the candidate
                d += (x - qs[i]) * (x - qs[i])
            if d < near_d:
                near_d = d
                found = True
                status = ST_CONVERGED
                best_pe = pe
                best_re = re
                for i in range(dof):
                    best_q[i] = dq[i]
            if restarts >= max_restarts or it >= max_iters:
                break
            restarts += 1
            _next_start(q, starts, lo, hi, rng, restarts, dof)
            search_it = 0
            search_best = math.inf
            since_better = 0
            continue
        if it >= max_iters:
            break
        if deadline > 0.0 and (it & 7) == 7 and _now_ns(clk) > deadline:
            if not found:
                status = ST_TIMEOUT
            break
        if E < progress * search_best:
            search_best = E
            since_better = 0
        else:
            since_better += 1
        # a search within 10x of the tolerances is not abandoned for slow progress (near a singularity
        # the last digits come linearly), only at its iteration cap
        near = pe <= 10.0 * tol_pos and re <= 10.0 * tol_rot
        later = restarts < max_restarts  # a later search exists (iterations too: it < max_iters here)
        if search_it >= search_iters or (later and since_better >= stall_n and not near):
            if not later:
                break
            restarts += 1
            _next_start(q, starts, lo, hi, rng, restarts, dof)
            search_it = 0
            search_best = math.inf
            since_better = 0
            continue  # a restart costs an evaluation, not an iteration
        if not full:  # weight the task rows: W J, W e (W is 0 or 1 per row)
            for r in range(6):
                if w[r] == 0.0:
                    e[r] = 0.0
                    for i in range(dof):
                        J[r, i] = 0.0
        if not lm_step(J, e, dof, lam * E + wbar, A, A0, g, dq, q, lo, hi, free):
            if not found:
                status = ST_SINGULAR
            break
        n = 0.0
        for i in range(dof):
            n += dq[i] * dq[i]
        n = math.sqrt(n)
        if not (n < math.inf):
            if not found:
                status = ST_ERROR
            break
        if n > max_step:
            f = max_step / n
            for i in range(dof):
                dq[i] *= f
            n = max_step
        if record:
            hist[it, 2] = n
        for i in range(dof):
            v = q[i] + dq[i]
            if v > hi[i]:
                # a hinge whose range spans a full turn wraps (same pose, inside the limits); others stop
                v = v - per[i] * math.ceil((v - hi[i]) / per[i]) if per[i] > 0.0 else hi[i]
            elif v < lo[i]:
                v = v + per[i] * math.ceil((lo[i] - v) / per[i]) if per[i] > 0.0 else lo[i]
            q[i] = v
        it += 1
        search_it += 1
    for i in range(dof):
        q_out[i] = best_q[i]
    info[I_STATUS] = status
    info[I_ITERS] = it
    info[I_POS] = best_pe
    info[I_ROT] = best_re
    info[I_RESTARTS] = restarts


@jit()
def work_size(dof):
    return 4 * dof + 9 + 9 + 6 * dof + dof * dof + 6 * dof + 9 + dof + dof * dof + dof


@jit()
def solve_single(MF, MI, pt, Rt, q0, qstart, starts, cfg, seed, deadline, q_out, info, hist):
    """One solve (see solve_one) with its own work buffer; restarts past the given starts drawn from
    rng_seed(seed)."""
    work = np.empty(work_size(MI[1]))
    clk = np.zeros(2, np.int64)
    rng = np.empty(6)
    rng_seed(seed, rng)
    solve_one(MF, MI, pt, Rt, q0, qstart, starts, cfg, deadline, rng, q_out, info, hist, work, clk)


@jit(parallel=True)
def solve_many(MF, MI, PT, RT, Q0, QSTART, STARTS, cfg, deadline, SEEDS, Q_out, INFO):
    """B independent solves (see solve_one), spread over the threads with prange; solve b's later searches
    start at STARTS[b] (B, S, dof; S = 0 for none). Solve b draws its other restarts from
    rng_seed(SEEDS[b]), so it equals solve_single with that seed, whatever the thread count or schedule."""
    B = PT.shape[0]
    nw = work_size(MI[1])
    empty_hist = np.empty((0, 3))
    for b in prange(B):
        work = np.empty(nw)
        clk = np.zeros(2, np.int64)
        rng = np.empty(6)
        rng_seed(SEEDS[b] & 0x7FFFFFFFFFFFFFFF, rng)
        solve_one(MF, MI, PT[b], RT[b], Q0[b], QSTART[b], STARTS[b], cfg, deadline, rng, Q_out[b], INFO[b],
                  empty_hist, work, clk)


@jit()
def fk_jac_many(MF, MI, Q, P, RS, JS):
    """FK and Jacobian at each row of Q (B, dof) into P (B, 3), RS (B, 3, 3), JS (B, 6, dof)."""
    tmp = np.empty(6 * MI[1] + 9)
    for b in range(Q.shape[0]):
        fk_jac(MF, MI, Q[b], P[b], RS[b], JS[b], True, tmp)


# --- the entry points, each compiled once -------------------------------------------------------
# A lazily compiled kernel gets a specialisation of its own for every combination of argument types
# it sees, and an input array that is read-only in one call (a Pose's, a cached start) and writable in
# another is another type: each would compile the whole solve again (tens of seconds). So each entry
# point called from Python is compiled for one signature, its inputs typed read-only (a writable array
# converts to read-only) and its outputs writable, and then held to it.

def _signatures():
    from numba import types as t

    f, i = t.float64, t.int64

    def ro(nd, dt=f):
        return t.Array(dt, nd, "C", readonly=True)

    def rw(nd, dt=f):
        return t.Array(dt, nd, "C")

    return {
        "solve_single": (ro(1), ro(1, i), ro(1), ro(2), ro(1), ro(1), ro(2), ro(1), i, f, rw(1), rw(1), rw(2)),
        "solve_many": (ro(1), ro(1, i), ro(2), ro(3), ro(2), ro(2), ro(3), ro(1), f, ro(1, i), rw(2), rw(2)),
        "fk_jac_many": (ro(1), ro(1, i), ro(2), rw(2), rw(3), rw(3)),
    }


ENTRIES = ("solve_single", "solve_many", "fk_jac_many")


def ready(names=ENTRIES) -> None:
    """Compile (or load from numba's cache) each entry point in ``names`` for its one signature, and keep
    it to that signature (a no-op for the interpreted twin, or an entry ready already)."""
    if PURE:
        return
    sigs = _signatures()
    for name in names:
        fn = globals()[name]
        if fn._can_compile:
            fn.compile(sigs[name])
            fn.disable_compile()


def missing(names=ENTRIES) -> list[str]:
    """The entry points in ``names`` that :func:`ready` would have to compile: neither compiled here nor in
    numba's cache (empty for the interpreted twin)."""
    if PURE:
        return []
    sigs = _signatures()
    return [name for name in names if globals()[name]._can_compile
            and globals()[name]._cache.load_overload(sigs[name], globals()[name].targetctx) is None]
