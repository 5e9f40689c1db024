"""Compiled kernels of the closed-form arm solvers: the subproblems of rotation about an axis, the
product-of-exponentials forward kinematics, and every solution of a pose for the UR5e, the Panda
(its last joint given) and the iiwa (its arm angle given).

One file for the same reason as :mod:`solvers._lmkernel`: numba caches a kernel together with the
kernels it calls from the same module, and :func:`solvers.analytic_common.kernels` gets the
interpreted fallback by loading this file a second time with numba switched off. Every function is
plain Python over floats, tuples and numpy arrays, compiled with ``cache=True`` when numba is
importable and ``IKBENCH_NO_NUMBA`` is unset; without, the same source runs interpreted.

Vectors are 3-tuples and rotation matrices 9-tuples (row-major), so nothing but the solution
buffers is allocated.

Packed geometry ``G`` (float64, from :func:`solvers.analytic_common.pack`), for n joints:
``[n, h_1..h_n (3 each), o_1..o_n (3 each), p_T (3), R_T (9)]``: at q = 0, joint i turns about the
unit axis h_i through the point o_i (world frame), and the end effector sits at p_T with rotation
R_T. The forward kinematics is then T(q) = exp(xi_1 q_1) ... exp(xi_n q_n) T(0). Each arm's
packing chooses the points o_i on their axes so that the arm's intersecting axes share a point.

The subproblems (after Paden and Kahan, in the form of Elias and Wen's IK-Geo):

* ``_sp1``: theta with rot(k, theta) p = q;
* ``_sp2``: theta1, theta2 with rot(k1, theta1) p1 = rot(k2, theta2) p2 (up to 2);
* ``_sp3``: theta with |rot(k, theta) p1 - p2| = d (up to 2);
* ``_sp4``: theta with h . rot(k, theta) p = d (up to 2).

Branch labels: each arm's solutions come from three two-way choices, and a raw buffer with one
column more than the arm's joints gets each solution's choices there as the integer
4 shoulder + 2 elbow + wrist (0..7), each bit 0 for the first root of its subproblem and 1 for the
second (``_sp4``'s phi + acos before phi - acos, ``_sp2``'s + before - along k1 x k2). A root changes
sides only where the two roots meet, at a singularity of that choice, so a label names the same
branch of the solution set at every target. The choices: UR shoulder q1, elbow q3, wrist q5; Panda
shoulder (q1, q2, q3), elbow q4, wrist (q5, q6); iiwa shoulder (q1, q2, q3), elbow q4, wrist (q5,
q6, q7). A free joint (a continuum of solutions) takes the first root.
"""

from __future__ import annotations

import math
import os

import numpy as np

PURE = bool(globals().get("PURE", False)) or os.environ.get("IKBENCH_NO_NUMBA", "") not in ("", "0")
if not PURE:
    try:
        import numba
    except ImportError:  # the optional compiled path; the interpreted one below stays correct
        PURE = True

if PURE:
    def jit(f):
        return f

    def jit_parallel(f):
        return f

    prange = range
else:
    def jit(f):
        # no fastmath: compiled equals interpreted to rounding
        return numba.njit(cache=True, nogil=True)(f)

    def jit_parallel(f):
        return numba.njit(cache=True, nogil=True, parallel=True)(f)

    prange = numba.prange

TWO_PI = 2.0 * math.pi
REACH_TOL = 1e-9
"""A cosine (or squared sine) up to REACH_TOL beyond its range counts as on the boundary: one
(double) solution there instead of none. Targets beyond the reach by less than about REACH_TOL
times the link lengths are solved on the boundary."""
DEGEN_TOL = 1e-12
"""A subproblem whose vector lies on its rotation axis to DEGEN_TOL (relative) is degenerate: the
angle is free (a continuum of solutions), and the start's value of that joint is taken."""
WRIST_FREE_TOL = 1e-24
"""The UR wrist is singular (q6 free, kept at the start's value) where the parts of its two unit
vectors perpendicular to h6 have a product of at most WRIST_FREE_TOL, both of about |sin q5|: for
|q5| up to about 1e-12 rad, where any q6 moves the pose by at most |q5| pi. Above it q6 comes from
their directions, whose rounding of about 1e-16 turns it by 1e-16 / |q5|, which moves the pose by
about 1e-16 (the wrist solves q5 to rounding, :func:`_sp4_of`)."""
LIMIT_TOL = 1e-12
"""A solution up to LIMIT_TOL [rad] outside a joint limit is clipped onto it."""
DUP_TOL = 1e-9
"""Solutions whose joints all agree to DUP_TOL [rad] are one solution (double roots)."""

F_FREE = 1
"""Bit of info[2, 1]: a subproblem was degenerate and its free joint kept the start's value."""
ARM_UR, ARM_PANDA, ARM_IIWA = 0, 1, 2
# cfg (float64): the arm, clamp to the limits (1) or not (0), the redundancy parameter (q7 or the arm
# angle; nan: the start's), the number of samples of a sweep (0: none)
C_ARM, C_CLAMP, C_VALUE, C_SAMPLES, NCFG = range(5)


# --- vectors and rotations ----------------------------------------------------------------------

@jit
def _vec(G, i):
    return (G[i], G[i + 1], G[i + 2])


@jit
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@jit
def _scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@jit
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@jit
def _unit(a):
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


@jit
def _rot(k, t, p):
    """rot(k, t) p by Rodrigues' formula (k a unit vector)."""
    c = math.cos(t)
    s = math.sin(t)
    kp = _dot(k, p) * (1.0 - c)
    x = _cross(k, p)
    return (p[0] * c + x[0] * s + k[0] * kp, p[1] * c + x[1] * s + k[1] * kp, p[2] * c + x[2] * s + k[2] * kp)


@jit
def _wrap_pi(a):
    """a moved by whole turns into [-pi, pi)."""
    return a - TWO_PI * math.floor(a / TWO_PI + 0.5)


@jit
def _perp(k):
    """A unit vector perpendicular to the unit vector k."""
    ax, ay, az = abs(k[0]), abs(k[1]), abs(k[2])
    if ax <= ay and ax <= az:
        e = (1.0, 0.0, 0.0)
    elif ay <= az:
        e = (0.0, 1.0, 0.0)
    else:
        e = (0.0, 0.0, 1.0)
    return _unit(_cross(k, e))


@jit
def _mat(R):
    return (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2])


@jit
def _mv(M, v):
    return (M[0] * v[0] + M[1] * v[1] + M[2] * v[2], M[3] * v[0] + M[4] * v[1] + M[5] * v[2],
            M[6] * v[0] + M[7] * v[1] + M[8] * v[2])


@jit
def _mtv(M, v):
    return (M[0] * v[0] + M[3] * v[1] + M[6] * v[2], M[1] * v[0] + M[4] * v[1] + M[7] * v[2],
            M[2] * v[0] + M[5] * v[1] + M[8] * v[2])


@jit
def _mmt(A, B):
    """A B^T."""
    return (A[0] * B[0] + A[1] * B[1] + A[2] * B[2], A[0] * B[3] + A[1] * B[4] + A[2] * B[5],
            A[0] * B[6] + A[1] * B[7] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[1] + A[5] * B[2], A[3] * B[3] + A[4] * B[4] + A[5] * B[5],
            A[3] * B[6] + A[4] * B[7] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[1] + A[8] * B[2], A[6] * B[3] + A[7] * B[4] + A[8] * B[5],
            A[6] * B[6] + A[7] * B[7] + A[8] * B[8])


@jit
def _mm(A, B):
    """A B."""
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@jit
def _rotmat(k, t):
    """The matrix rot(k, t) (k a unit vector), row-major."""
    c = math.cos(t)
    s = math.sin(t)
    v = 1.0 - c
    x, y, z = k[0], k[1], k[2]
    return (c + x * x * v, x * y * v - z * s, x * z * v + y * s,
            y * x * v + z * s, c + y * y * v, y * z * v - x * s,
            z * x * v - y * s, z * y * v + x * s, c + z * z * v)


# --- subproblems --------------------------------------------------------------------------------

@jit
def _sp1(p, q, k):
    """(theta, m2): theta turns p about k onto q (in least squares); m2 = (|p_perp| |q_perp|)^2, the
    perpendicular parts' product squared, which is 0 where theta is free."""
    s = _dot(k, _cross(p, q))
    c = _dot(p, q) - _dot(k, p) * _dot(k, q)
    return math.atan2(s, c), s * s + c * c


@jit
def _sp1_perp(p, q, k):
    """:func:`_sp1` from the parts of p and q perpendicular to k, projected first: the same (theta, m2),
    accurate where p and q lie near k (``_sp1``'s p . q - (k . p)(k . q) then cancels to its rounding)."""
    pp = _sub(p, _scale(k, _dot(k, p)))
    qq = _sub(q, _scale(k, _dot(k, q)))
    s = _dot(k, _cross(pp, qq))
    c = _dot(pp, qq)
    return math.atan2(s, c), s * s + c * c


@jit
def _sp4(h, p, k, d):
    """(count, theta_a, theta_b) with h . rot(k, theta) p = d; count 0 (none), 2 (a double root
    gives two equal angles) or -1 (every theta: h or p on the axis, and d met)."""
    kp = _dot(k, p)
    kh = _dot(k, h)
    A = _dot(h, p) - kp * kh
    B = _dot(h, _cross(k, p))
    e = d - kp * kh
    rho = math.sqrt(A * A + B * B)  # lengths of a few metres: no overflow, and cheaper than hypot
    scale = _norm(h) * _norm(p)
    if rho <= DEGEN_TOL * scale:
        if abs(e) <= REACH_TOL * scale:
            return -1, 0.0, 0.0
        return 0, 0.0, 0.0
    x = e / rho
    if x > 1.0:
        if x > 1.0 + REACH_TOL:
            return 0, 0.0, 0.0
        x = 1.0
    elif x < -1.0:
        if x < -1.0 - REACH_TOL:
            return 0, 0.0, 0.0
        x = -1.0
    phi = math.atan2(B, A)
    dl = math.acos(x)
    return 2, phi + dl, phi - dl


@jit
def _sp4_of(h, p, k, u):
    """:func:`_sp4` for d = h . u, where u is rot(h, phi) rot(k, theta) p for some unknown phi: the
    same (count, theta_a, theta_b), with the half-width of the root pair taken from |h x u| instead of
    from acos(e / rho).

    With h_k = k . h, p_k = k . p, c0 = h_k p_k and e = d - c0, the half-width is atan2(s, e), s^2 =
    rho^2 - e^2 = |h x u|^2 - (|h|^2 p_k^2 + h_k^2 |p|^2 - 2 c0^2 - 2 e c0) (turning u about h keeps
    |h x u|). Near a double root acos(e / rho) loses half the digits (an error of 1e-16 in e / rho
    moves it by 1.5e-8 rad); the cross product keeps them all where h and p are perpendicular to k,
    as the UR wrist's are, and is no worse than acos elsewhere."""
    kp = _dot(k, p)
    kh = _dot(k, h)
    c0 = kp * kh
    A = _dot(h, p) - c0
    B = _dot(h, _cross(k, p))
    e = _dot(h, u) - c0
    rho2 = A * A + B * B
    nh2 = _dot(h, h)
    np2 = _dot(p, p)
    scale = math.sqrt(nh2 * np2)
    if rho2 <= (DEGEN_TOL * scale) ** 2:
        if abs(e) <= REACH_TOL * scale:
            return -1, 0.0, 0.0
        return 0, 0.0, 0.0
    x = _cross(h, u)
    s2 = _dot(x, x) - (nh2 * kp * kp + kh * kh * np2 - 2.0 * c0 * c0 - 2.0 * e * c0)
    if s2 < 0.0:
        if s2 < -2.0 * REACH_TOL * rho2:
            return 0, 0.0, 0.0
        s2 = 0.0
    phi = math.atan2(B, A)
    dl = math.atan2(math.sqrt(s2), e)
    return 2, phi + dl, phi - dl


@jit
def _sp3(p1, p2, k, d):
    """(count, theta_a, theta_b) with |rot(k, theta) p1 - p2| = d (see :func:`_sp4`)."""
    return _sp4(p2, p1, k, 0.5 * (_dot(p1, p1) + _dot(p2, p2) - d * d))


@jit
def _sp2(p1, k1, p2, k2, free1, free2):
    """(count, t1a, t2a, t1b, t2b, degenerate) with rot(k1, t1) p1 = rot(k2, t2) p2, for unit k1 not
    parallel to k2 and |p1| = |p2|. Where p1 lies on k1 (p2 on k2), t1 (t2) is free and takes the
    value free1 (free2); then count is 1 and degenerate True."""
    n1 = _norm(p1)
    p1a = _dot(k1, p1)
    p2a = _dot(k2, p2)
    on1 = n1 * n1 - p1a * p1a <= (DEGEN_TOL * n1) ** 2
    n2 = _norm(p2)
    on2 = n2 * n2 - p2a * p2a <= (DEGEN_TOL * n2) ** 2
    if on1 or on2:
        if on1 and on2:
            return 1, free1, free2, free1, free2, True
        if on1:
            t2, _ = _sp1(p2, _rot(k1, free1, p1), k2)
            return 1, free1, t2, free1, t2, True
        t1, _ = _sp1(p1, _rot(k2, free2, p2), k1)
        return 1, t1, free2, t1, free2, True
    c = _dot(k1, k2)
    nn = 1.0 - c * c
    n = _cross(k1, k2)
    al = (p1a - c * p2a) / nn
    be = (p2a - c * p1a) / nn
    x0 = _add(_scale(k1, al), _scale(k2, be))
    r2 = 0.5 * (n1 * n1 + n2 * n2)
    g2 = (r2 - _dot(x0, x0)) / nn
    if g2 < 0.0:
        if g2 < -REACH_TOL * r2 / nn:
            return 0, 0.0, 0.0, 0.0, 0.0, False
        g2 = 0.0
    g = math.sqrt(g2)
    xa = _add(x0, _scale(n, g))
    xb = _sub(x0, _scale(n, g))
    t1a, _ = _sp1(p1, xa, k1)
    t1b, _ = _sp1(p1, xb, k1)
    # the second angle from the first, by atan2: accurate where the first is
    t2a, _ = _sp1(p2, _rot(k1, t1a, p1), k2)
    t2b, _ = _sp1(p2, _rot(k1, t1b, p1), k2)
    return 2, t1a, t2a, t1b, t2b, False


# --- forward kinematics and errors --------------------------------------------------------------

@jit
def fk(G, q):
    """(p, R) of the end effector at q: the product of exponentials (R a row-major 9-tuple)."""
    n = int(G[0])
    O = 1 + 3 * n
    R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    p = (0.0, 0.0, 0.0)
    for i in range(n):
        h = _vec(G, 1 + 3 * i)
        o = _vec(G, O + 3 * i)
        Ri = _rotmat(h, q[i])
        t = _sub(o, _mv(Ri, o))
        p = _add(p, _mv(R, t))
        R = _mm(R, Ri)
    pT = _vec(G, 1 + 6 * n)
    b = 4 + 6 * n
    RT = (G[b], G[b + 1], G[b + 2], G[b + 3], G[b + 4], G[b + 5], G[b + 6], G[b + 7], G[b + 8])
    return _add(p, _mv(R, pT)), _mm(R, RT)


@jit
def fk_into(G, q, p_out, R_out):
    """:func:`fk` into arrays p_out (3,) and R_out (3, 3)."""
    p, R = fk(G, q)
    for i in range(3):
        p_out[i] = p[i]
        for j in range(3):
            R_out[i, j] = R[3 * i + j]


@jit
def _errors(G, pt, Rt, q):
    """(position error [m], rotation angle of R_t R^T [rad]) of q."""
    p, R = fk(G, q)
    pe = math.sqrt((pt[0] - p[0]) ** 2 + (pt[1] - p[1]) ** 2 + (pt[2] - p[2]) ** 2)
    E = _mmt(_mat(Rt), R)
    c = 0.5 * (E[0] + E[4] + E[8] - 1.0)
    s = 0.5 * math.sqrt((E[7] - E[5]) ** 2 + (E[2] - E[6]) ** 2 + (E[3] - E[1]) ** 2)
    return pe, math.atan2(s, c)


@jit
def _target_rotation(G, Rt):
    """R_t R_T(0)^T: the product of the joint rotations that the target asks for."""
    n = int(G[0])
    b = 4 + 6 * n
    RT = (G[b], G[b + 1], G[b + 2], G[b + 3], G[b + 4], G[b + 5], G[b + 6], G[b + 7], G[b + 8])
    return _mmt(_mat(Rt), RT)


# --- solutions: representatives, limits, order --------------------------------------------------

@jit
def _admit(raw, nraw, q0, lo, hi, clamp, out):
    """Copy the raw solutions into ``out``, each joint in its representative (angle + 2 pi k) nearest
    to q0; with ``clamp``, the one within the limits, dropping a solution that has none. Duplicates
    (to DUP_TOL) are dropped; the rest are ordered by joint distance to q0. Returns their count."""
    dof = q0.shape[0]
    m = 0
    for s in range(nraw):
        ok = True
        for j in range(dof):
            x = raw[s, j]
            x = q0[j] + _wrap_pi(x - q0[j])
            if clamp:
                if x > hi[j] + LIMIT_TOL:
                    x -= TWO_PI
                elif x < lo[j] - LIMIT_TOL:
                    x += TWO_PI
                if x > hi[j] + LIMIT_TOL or x < lo[j] - LIMIT_TOL:
                    ok = False
                    break
                x = min(hi[j], max(lo[j], x))
            out[m, j] = x
        if not ok:
            continue
        dup = False
        for r in range(m):
            same = True
            for j in range(dof):
                if abs(out[r, j] - out[m, j]) > DUP_TOL:
                    same = False
                    break
            if same:
                dup = True
                break
        if not dup:
            m += 1
    # insertion sort by squared distance to q0, each distance computed once
    dist = np.empty(max(1, m))
    for a in range(m):
        d = 0.0
        for j in range(dof):
            d += (out[a, j] - q0[j]) ** 2
        dist[a] = d
    for a in range(1, m):
        da = dist[a]
        b = a
        while b > 0 and dist[b - 1] > da:
            dist[b] = dist[b - 1]
            dist[b - 1] = da
            for j in range(dof):
                t = out[b, j]
                out[b, j] = out[b - 1, j]
                out[b - 1, j] = t
            b -= 1
    return m


@jit
def _report(G, pt, Rt, q0, out, m, nraw, flags, param, info):
    """info (3, 3): row 0 the start's position and rotation errors and |q - q0|, row 1 the errors of
    q = out[0] (the start's when m = 0), row 2 (raw count, flags, the parameter used)."""
    pe0, re0 = _errors(G, pt, Rt, q0)
    info[0, 0] = pe0
    info[0, 1] = re0
    info[0, 2] = 0.0
    info[1, 2] = 0.0
    if m > 0:
        pe, re = _errors(G, pt, Rt, out[0])
        info[1, 0] = pe
        info[1, 1] = re
        d = 0.0
        for j in range(q0.shape[0]):
            d += (out[0, j] - q0[j]) ** 2
        info[0, 2] = math.sqrt(d)
    else:
        info[1, 0] = pe0
        info[1, 1] = re0
    info[2, 0] = nraw
    info[2, 1] = flags
    info[2, 2] = param


# --- UR5e ---------------------------------------------------------------------------------------

@jit
def _ur_closing(wl, p12, p23, p34, p45, h2, th0):
    """The angle th about h2 nearest th0 for which |wl - rot(h2, th) p45 - p12|, the shoulder-to-wrist
    distance, lies within the elbow triangle's range (just inside its ends)."""
    c = _sub(wl, p12)
    z = _dot(h2, _add(p23, p34))
    a = _norm(_sub(p23, _scale(h2, _dot(h2, p23))))
    b = _norm(_sub(p34, _scale(h2, _dot(h2, p34))))
    lo2 = (a - b) ** 2 + z * z
    hi2 = (a + b) ** 2 + z * z
    v = _sub(c, _rot(h2, th0, p45))
    r2 = _dot(v, v)
    margin = 1e-12 * hi2
    r2 = min(hi2 - margin, max(lo2 + margin, r2))
    n, ta, tb = _sp4(c, p45, h2, 0.5 * (_dot(c, c) + _dot(p45, p45) - r2))
    if n <= 0:
        return th0
    da = abs(_wrap_pi(ta - th0))
    db = abs(_wrap_pi(tb - th0))
    return ta if da <= db else tb


@jit
def ur_raw(G, pt, Rt, q0, raw, start):
    """Every solution of the UR geometry (axes 2, 3, 4 parallel; axes 5 and 6 meeting in o5 = o6)
    into raw[start:]; returns (count, flags).

    With w the point o6 moved by the target minus o1, all in world coordinates:
    h2 . R01^T w = h2 . (o5 - o1) (joints 2-4 keep h2) gives q1 (subproblem 4);
    h2 . R01^T R06 h6 = h2 . rot(h5, q5) h6 gives q5 (subproblem 4, its root pair from |h2 x R01^T R06 h6|:
    :func:`_sp4_of`);
    rot(h6, q6) R06^T R01 h2 = rot(h5, -q5) h2 gives q6 (subproblem 1);
    R14 = rot(h2, q2 + q3 + q4) follows, then q3 from the distance of the elbow triangle
    (subproblem 3), q2 (subproblem 1) and q4 from the sum.
    """
    h1 = _vec(G, 1)
    h2 = _vec(G, 4)
    h3 = _vec(G, 7)
    h4 = _vec(G, 10)
    h5 = _vec(G, 13)
    h6 = _vec(G, 16)
    o1 = _vec(G, 19)
    o2 = _vec(G, 22)
    o3 = _vec(G, 25)
    o4 = _vec(G, 28)
    o5 = _vec(G, 31)
    o6 = _vec(G, 34)
    pT = _vec(G, 37)
    s3 = _dot(h2, h3)
    s4 = _dot(h2, h4)
    R06 = _target_rotation(G, Rt)
    p = (pt[0], pt[1], pt[2])
    w = _sub(_sub(p, _mv(R06, _sub(pT, o6))), o1)
    delta = _dot(h2, _sub(o5, o1))
    z6 = _mv(R06, h6)
    x2 = _perp(h2)
    x6 = _perp(h6)
    p45 = _sub(o5, o4)
    p12 = _sub(o2, o1)
    p23 = _sub(o3, o2)
    p34 = _sub(o4, o3)
    m32 = _sub(o2, o3)
    flags = 0
    cnt = 0
    n1, t1a, t1b = _sp4(w, h2, h1, delta)
    if n1 == -1:
        n1, t1a, flags = 1, q0[0], flags | F_FREE
    for i1 in range(n1):
        q1 = t1a if i1 == 0 else t1b
        wl = _rot(h1, -q1, w)
        n5, t5a, t5b = _sp4_of(h2, h6, h5, _rot(h1, -q1, z6))
        if n5 == -1:
            n5, t5a, flags = 1, q0[4], flags | F_FREE
        a6 = _mtv(R06, _rot(h1, q1, h2))
        for i5 in range(n5):
            q5 = t5a if i5 == 0 else t5b
            b6 = _rot(h5, -q5, h2)
            q6, mag2 = _sp1_perp(a6, b6, h6)  # a6, b6 lie near h6 close to the wrist singularity
            free6 = mag2 <= WRIST_FREE_TOL * WRIST_FREE_TOL
            if free6:
                q6 = q0[5]
                flags |= F_FREE
            y = _rot(h1, -q1, _mv(R06, _rot(h6, -q6, _rot(h5, -q5, x2))))
            th, _ = _sp1(x2, y, h2)
            v = _sub(_sub(wl, _rot(h2, th, p45)), p12)
            n3, t3a, t3b = _sp3(p34, m32, h3, _norm(v))
            if n3 == 0 and free6:
                # the wrist singular: q6 and q2 + q3 + q4 trade along a family on which the wrist
                # point moves; take the member nearest the start's q6 where the elbow triangle closes
                th = _ur_closing(wl, p12, p23, p34, p45, h2, th)
                y6 = _rot(h5, -q5, _rot(h2, -th, _rot(h1, -q1, _mv(R06, x6))))
                q6, _ = _sp1(x6, y6, h6)
                v = _sub(_sub(wl, _rot(h2, th, p45)), p12)
                n3, t3a, t3b = _sp3(p34, m32, h3, _norm(v))
            if n3 == -1:
                n3, t3a, flags = 1, q0[2], flags | F_FREE
            for i3 in range(n3):
                q3 = t3a if i3 == 0 else t3b
                u = _add(p23, _rot(h3, q3, p34))
                q2, _ = _sp1(u, v, h2)
                r = start + cnt
                raw[r, 0] = q1
                raw[r, 1] = q2
                raw[r, 2] = q3
                raw[r, 3] = s4 * (th - q2 - s3 * q3)
                raw[r, 4] = q5
                raw[r, 5] = q6
                if raw.shape[1] > 6:
                    raw[r, 6] = 4 * i1 + 2 * i3 + i5
                cnt += 1
    return cnt, flags


# --- Panda: spherical shoulder (1, 2, 3), axes 5 and 6 meeting, q7 given ------------------------

@jit
def _euler(R, h1, h2, h3, free1, flags):
    """The two (q_i, q_i+1, q_i+2) with rot(h1, a) rot(h2, b) rot(h3, c) = R (R a 9-tuple), for h2
    perpendicular to h1 and h3: (count, a, b, c, a', b', c', flags)."""
    n, t1a, t2a, t1b, t2b, deg = _sp2(_mv(R, h3), h1, h3, h2, -free1, 0.0)
    if deg:
        flags |= F_FREE
    x = _perp(h3)
    Rx = _mv(R, x)
    ca, _ = _sp1(x, _rot(h2, -t2a, _rot(h1, t1a, Rx)), h3)
    cb, _ = _sp1(x, _rot(h2, -t2b, _rot(h1, t1b, Rx)), h3)
    return n, -t1a, t2a, ca, -t1b, t2b, cb, flags


@jit
def panda_raw(G, pt, Rt, q7, q0, raw, start):
    """Every solution with joint 7 at q7 into raw[start:]; returns (count, flags).

    With S = o1 = o2 = o3 the shoulder and o5 = o6 the wrist point, the target and q7 give R06 and
    w = R03 ((o4 - S) + rot(h4, q4) (o5 - o4)), the wrist from the shoulder: |w| gives q4
    (subproblem 3); rot(h5, -q5) R43 u = rot(h6, q6) R06^T w gives q5, q6 (subproblem 2); R03 gives
    q1, q2, q3 (subproblems 2 and 1).
    """
    h1 = _vec(G, 1)
    h2 = _vec(G, 4)
    h3 = _vec(G, 7)
    h4 = _vec(G, 10)
    h5 = _vec(G, 13)
    h6 = _vec(G, 16)
    h7 = _vec(G, 19)
    S = _vec(G, 22)
    o4 = _vec(G, 31)
    o5 = _vec(G, 34)
    o6 = _vec(G, 37)
    o7 = _vec(G, 40)
    pT = _vec(G, 43)
    R07 = _target_rotation(G, Rt)
    R06 = _mm(R07, _rotmat(h7, -q7))
    p = (pt[0], pt[1], pt[2])
    w = _sub(_sub(_sub(p, _mv(R07, _sub(pT, o7))), _mv(R06, _sub(o7, o6))), S)
    w6 = _mtv(R06, w)
    p4s = _sub(o4, S)
    p45 = _sub(o5, o4)
    flags = 0
    cnt = 0
    n4, t4a, t4b = _sp3(p45, _sub(S, o4), h4, _norm(w))
    if n4 == -1:
        n4, t4a, flags = 1, q0[3], flags | F_FREE
    for i4 in range(n4):
        q4 = t4a if i4 == 0 else t4b
        u = _add(p4s, _rot(h4, q4, p45))
        n56, t1a, t2a, t1b, t2b, deg = _sp2(_rot(h4, -q4, u), h5, w6, h6, -q0[4], q0[5])
        if deg:
            flags |= F_FREE
        for i56 in range(n56):
            q5 = -t1a if i56 == 0 else -t1b
            q6 = t2a if i56 == 0 else t2b
            R03 = _mm(_mm(_mm(R06, _rotmat(h6, -q6)), _rotmat(h5, -q5)), _rotmat(h4, -q4))
            ne, a1, a2, a3, b1, b2, b3, flags = _euler(R03, h1, h2, h3, q0[0], flags)
            for ie in range(ne):
                r = start + cnt
                raw[r, 0] = a1 if ie == 0 else b1
                raw[r, 1] = a2 if ie == 0 else b2
                raw[r, 2] = a3 if ie == 0 else b3
                raw[r, 3] = q4
                raw[r, 4] = q5
                raw[r, 5] = q6
                raw[r, 6] = q7
                if raw.shape[1] > 7:
                    raw[r, 7] = 4 * ie + 2 * i4 + i56
                cnt += 1
    return cnt, flags


# --- iiwa: spherical shoulder (1, 2, 3) and wrist (5, 6, 7), the arm angle given ----------------

@jit
def _reference(G, u):
    """The unit vector perpendicular to u from which the arm angle is measured: the base axis h1's
    part perpendicular to u, or, with u along h1, the part of h2 (at q = 0) perpendicular to u."""
    h1 = _vec(G, 1)
    v = _sub(h1, _scale(u, _dot(h1, u)))
    if _norm(v) <= 1e-9:
        h2 = _vec(G, 4)
        v = _sub(h2, _scale(u, _dot(h2, u)))
    return _unit(v)


@jit
def arm_angle(G, q):
    """The arm angle [rad] of configuration q: the angle of the elbow point about the line from the
    shoulder to the wrist, from the plane of that line and the base axis (see :func:`_reference`),
    positive about the shoulder-to-wrist direction."""
    h1 = _vec(G, 1)
    h2 = _vec(G, 4)
    h3 = _vec(G, 7)
    h4 = _vec(G, 10)
    S = _vec(G, 22)
    E = _vec(G, 31)
    W = _vec(G, 34)
    R03 = _mm(_mm(_rotmat(h1, q[0]), _rotmat(h2, q[1])), _rotmat(h3, q[2]))
    e = _mv(R03, _sub(E, S))
    wv = _add(e, _mv(_mm(R03, _rotmat(h4, q[3])), _sub(W, E)))
    u = _unit(wv)
    v = _reference(G, u)
    return math.atan2(_dot(e, _cross(u, v)), _dot(e, v))


@jit
def _frame_map(a, b, a2, b2):
    """(R, ok): the rotation (9-tuple) taking the direction of a to that of a2 and the half plane of
    (a, b) to that of (a2, b2); with a and b parallel (ok False) the least rotation from a onto a2."""
    e1 = _unit(a)
    c = _cross(a, b)
    f1 = _unit(a2)
    c2 = _cross(a2, b2)
    nc, nc2 = _norm(c), _norm(c2)
    ok = nc > DEGEN_TOL * _norm(a) * _norm(b) and nc2 > DEGEN_TOL * _norm(a2) * _norm(b2)
    if not ok:  # the arm stretched (or folded): the least rotation from a onto a2
        ax = _cross(e1, f1)
        s = _norm(ax)
        cth = _dot(e1, f1)
        if s <= DEGEN_TOL:
            ax = _perp(e1) if cth < 0.0 else (0.0, 0.0, 1.0)
            return _rotmat(ax, 0.0 if cth > 0.0 else math.pi), False
        return _rotmat(_scale(ax, 1.0 / s), math.atan2(s, cth)), False
    e3 = _scale(c, 1.0 / nc)
    e2 = _cross(e3, e1)
    f3 = _scale(c2, 1.0 / nc2)
    f2 = _cross(f3, f1)
    R = (f1[0] * e1[0] + f2[0] * e2[0] + f3[0] * e3[0], f1[0] * e1[1] + f2[0] * e2[1] + f3[0] * e3[1],
         f1[0] * e1[2] + f2[0] * e2[2] + f3[0] * e3[2],
         f1[1] * e1[0] + f2[1] * e2[0] + f3[1] * e3[0], f1[1] * e1[1] + f2[1] * e2[1] + f3[1] * e3[1],
         f1[1] * e1[2] + f2[1] * e2[2] + f3[1] * e3[2],
         f1[2] * e1[0] + f2[2] * e2[0] + f3[2] * e3[0], f1[2] * e1[1] + f2[2] * e2[1] + f3[2] * e3[1],
         f1[2] * e1[2] + f2[2] * e2[2] + f3[2] * e3[2])
    return R, True


@jit
def iiwa_raw(G, pt, Rt, psi, q0, raw, start):
    """Every solution at arm angle psi into raw[start:]; returns (count, flags).

    With S = o1 = o2 = o3, the elbow point E = o4 and the wrist W = o5 = o6 = o7, the target gives the
    wrist w from the shoulder; |w| gives q4 (subproblem 3); psi places the elbow on its circle about
    w; R03 takes (E - S, (E - S) + rot(h4, q4) (W - E)) to (elbow, w); q1, q2, q3 from R03 and q5, q6,
    q7 from R47 (subproblems 2 and 1).
    """
    h1 = _vec(G, 1)
    h2 = _vec(G, 4)
    h3 = _vec(G, 7)
    h4 = _vec(G, 10)
    h5 = _vec(G, 13)
    h6 = _vec(G, 16)
    h7 = _vec(G, 19)
    S = _vec(G, 22)
    E = _vec(G, 31)
    W = _vec(G, 34)
    pT = _vec(G, 43)
    R07 = _target_rotation(G, Rt)
    p = (pt[0], pt[1], pt[2])
    wv = _sub(_sub(p, _mv(R07, _sub(pT, W))), S)
    c = _norm(wv)
    pes = _sub(E, S)
    pwe = _sub(W, E)
    a = _norm(pes)
    b = _norm(pwe)
    flags = 0
    cnt = 0
    if c <= DEGEN_TOL * (a + b):
        return 0, flags
    n4, t4a, t4b = _sp3(pwe, _scale(pes, -1.0), h4, c)
    if n4 <= 0:
        return 0, flags
    u = _scale(wv, 1.0 / c)
    v = _reference(G, u)
    ca = min(1.0, max(-1.0, (a * a + c * c - b * b) / (2.0 * a * c)))
    sa = math.sqrt(1.0 - ca * ca)
    cross_uv = _cross(u, v)
    radial = _add(_scale(v, math.cos(psi)), _scale(cross_uv, math.sin(psi)))
    elbow = _scale(_add(_scale(u, ca), _scale(radial, sa)), a)
    for i4 in range(n4):
        q4 = t4a if i4 == 0 else t4b
        u4 = _add(pes, _rot(h4, q4, pwe))
        R03, ok = _frame_map(u4, pes, wv, elbow)  # exact on the wrist, the elbow follows
        if not ok:
            flags |= F_FREE
        ne, a1, a2, a3, b1, b2, b3, flags = _euler(R03, h1, h2, h3, q0[0], flags)
        for ie in range(ne):
            q1 = a1 if ie == 0 else b1
            q2 = a2 if ie == 0 else b2
            q3 = a3 if ie == 0 else b3
            R03e = _mm(_mm(_rotmat(h1, q1), _rotmat(h2, q2)), _rotmat(h3, q3))
            R47 = _mm(_mm(_rotmat(h4, -q4), (R03e[0], R03e[3], R03e[6], R03e[1], R03e[4], R03e[7],
                                              R03e[2], R03e[5], R03e[8])), R07)
            nw, c1, c2, c3, d1, d2, d3, flags = _euler(R47, h5, h6, h7, q0[4], flags)
            for iw in range(nw):
                r = start + cnt
                raw[r, 0] = q1
                raw[r, 1] = q2
                raw[r, 2] = q3
                raw[r, 3] = q4
                raw[r, 4] = c1 if iw == 0 else d1
                raw[r, 5] = c2 if iw == 0 else d2
                raw[r, 6] = c3 if iw == 0 else d3
                if raw.shape[1] > 7:
                    raw[r, 7] = 4 * ie + 2 * i4 + iw
                cnt += 1
    return cnt, flags


# --- the entry points ---------------------------------------------------------------------------

@jit
def raw_solutions(G, pt, Rt, q0, kind, value, raw):
    """Every solution of the pose (pt, Rt) for the arm ``kind`` at the redundancy parameter ``value``
    (the Panda's q7, the iiwa's arm angle; ignored for the UR) into raw (8, dof + 1), before the
    limits and as the subproblems give them (angles not wrapped, duplicates kept), each with its
    branch label in the last column (see the module). A free joint takes q0's value. Returns the
    count."""
    qc = np.empty(q0.shape[0])  # the solvers see a writable start, as in every other entry: one compile of each
    for j in range(q0.shape[0]):
        qc[j] = q0[j]
    if kind == ARM_UR:
        n, _ = ur_raw(G, pt, Rt, qc, raw, _nothing(q0))
    elif kind == ARM_PANDA:
        n, _ = panda_raw(G, pt, Rt, value, qc, raw, _nothing(q0))
    else:
        n, _ = iiwa_raw(G, pt, Rt, value, qc, raw, _nothing(q0))
    return n


@jit
def _nothing(q):
    """0 as a plain int64 (not the literal 0), for the arms' solvers' ``start``: called with the literal in
    one place and with a running count in another, each would be compiled twice."""
    return q.shape[0] - q.shape[0]


@jit
def limits(G):
    """(lo, hi) views of the joint limits stored after the geometry (see
    :func:`solvers.analytic.arm_of`)."""
    n = int(G[0])
    b = 13 + 6 * n
    return G[b:b + n], G[b + n:b + 2 * n]


@jit
def _kept(G, pt, Rt, q0, kind, clamp, value, samples, out):
    """Every solution of the pose (pt, Rt) for the arm ``kind`` into out, as :func:`_admit` keeps them
    from q0 (already within the limits when ``clamp``); ``value`` the Panda's q7 or the iiwa's arm angle
    (nan: q0's), or ``samples`` > 0 of them over the range. Returns (count kept, raw count, flags, the
    value used)."""
    dof = q0.shape[0]
    lo, hi = limits(G)
    ns = max(1, samples)
    raw = np.empty((8 * ns, dof))
    nraw = _nothing(q0)
    flags = 0
    if kind == ARM_UR:
        nraw, flags = ur_raw(G, pt, Rt, q0, raw, nraw)
    elif kind == ARM_PANDA:
        if math.isnan(value):
            value = q0[6]
        for k in range(ns):
            if samples == 0:
                v = value
            elif samples == 1:
                v = 0.5 * (lo[6] + hi[6])
            else:
                v = lo[6] + (hi[6] - lo[6]) * k / (samples - 1)
            c, f = panda_raw(G, pt, Rt, v, q0, raw, nraw)
            nraw += c
            flags |= f
    else:
        if math.isnan(value):
            value = arm_angle(G, q0)
        for k in range(ns):
            v = value if samples == 0 else -math.pi + TWO_PI * k / samples
            c, f = iiwa_raw(G, pt, Rt, v, q0, raw, nraw)
            nraw += c
            flags |= f
    return _admit(raw, nraw, q0, lo, hi, clamp, out), nraw, flags, value


@jit
def _start(G, q0, clamp, qc):
    """q0 into qc, within the limits when ``clamp``; False when q0 is not finite."""
    lo, hi = limits(G)
    for j in range(q0.shape[0]):
        if not math.isfinite(q0[j]):
            return False
        qc[j] = min(hi[j], max(lo[j], q0[j])) if clamp else q0[j]
    return True


@jit
def solve_arm(G, pt, Rt, q0, cfg, out, info):
    """Every solution of the pose (pt, Rt) into out (8 max(1, samples), dof), as :func:`_admit`
    keeps them, for the arm cfg[C_ARM]. q0 is clipped into the limits in place when cfg[C_CLAMP];
    info as :func:`_report`. Returns the count kept, or -1 for a q0 that is not finite.

    Panda: joint 7 at cfg[C_VALUE] (nan: q0's), or over cfg[C_SAMPLES] values of q7 evenly spaced
    over its range, ends included (the midpoint for 1). iiwa: the arm angle cfg[C_VALUE] (nan: q0's,
    :func:`arm_angle`), or cfg[C_SAMPLES] arm angles evenly spaced over [-pi, pi).
    """
    clamp = cfg[C_CLAMP] != 0.0
    if not _start(G, q0, clamp, q0):
        return -1
    m, nraw, flags, value = _kept(G, pt, Rt, q0, int(cfg[C_ARM]), clamp, cfg[C_VALUE], int(cfg[C_SAMPLES]), out)
    _report(G, pt, Rt, q0, out, m, nraw, flags, value, info)
    return m


@jit
def solutions(G, pt, Rt, q0, cfg, out):
    """:func:`solve_arm`'s solutions alone, without its report and leaving q0 as it is: every solution
    into out, nearest q0 first. Returns the count, or -1 for a q0 that is not finite."""
    qc = np.empty(q0.shape[0])
    clamp = cfg[C_CLAMP] != 0.0
    if not _start(G, q0, clamp, qc):
        return -1
    return _kept(G, pt, Rt, qc, int(cfg[C_ARM]), clamp, cfg[C_VALUE], int(cfg[C_SAMPLES]), out)[0]


@jit
def nearest(G, pt, Rt, q0, kind, q_out):
    """The closed-form solution of (pt, Rt) within the limits nearest q0 into q_out (dof,), for the arm
    ``kind`` (the Panda at q0's q7, the iiwa at q0's arm angle), q0 taken within the limits first: the
    first of :func:`solve_arm`'s solutions. Returns the number of raw solutions within the limits (a
    double root counted twice; 0: none, q_out untouched), or -1 for a q0 that is not finite. What
    :class:`solvers.fast.FastLM` starts its first search from."""
    dof = q0.shape[0]
    qc = np.empty(dof)
    if not _start(G, q0, True, qc):
        return -1
    raw = np.empty((8, dof))
    if kind == ARM_UR:
        nraw, _ = ur_raw(G, pt, Rt, qc, raw, _nothing(q0))
    elif kind == ARM_PANDA:
        nraw, _ = panda_raw(G, pt, Rt, qc[6], qc, raw, _nothing(q0))
    else:
        nraw, _ = iiwa_raw(G, pt, Rt, arm_angle(G, qc), qc, raw, _nothing(q0))
    # _admit's rule without its order: the nearest of the solutions that have a representative within
    # the limits (each joint's representative nearest the start), found in one pass
    lo, hi = limits(G)
    m = 0
    best = math.inf
    for s in range(nraw):
        d = 0.0
        for j in range(dof):
            x = qc[j] + _wrap_pi(raw[s, j] - qc[j])
            if x > hi[j] + LIMIT_TOL:
                x -= TWO_PI
            elif x < lo[j] - LIMIT_TOL:
                x += TWO_PI
            if x > hi[j] + LIMIT_TOL or x < lo[j] - LIMIT_TOL:
                d = -1.0
                break
            x = min(hi[j], max(lo[j], x))
            raw[s, j] = x
            d += (x - qc[j]) ** 2
        if d < 0.0:
            continue
        m += 1
        if d < best:
            best = d
            for j in range(dof):
                q_out[j] = raw[s, j]
    return m


@jit_parallel
def nearest_many(G, PT, RT, Q0, kind, Q_out, counts):
    """:func:`nearest` for each row: target (PT[b], RT[b]), start Q0[b], into Q_out[b] and counts[b]."""
    for b in prange(PT.shape[0]):
        counts[b] = nearest(G, PT[b], RT[b], Q0[b], kind, Q_out[b])


# --- the entry points, each compiled once -------------------------------------------------------
# As in solvers._lmkernel: each entry point called from Python is compiled for one signature (inputs
# read-only, which a writable array converts to; outputs writable) and then held to it, so that a
# read-only array in one call and a writable one in the next do not compile the closed forms again.

def _signatures():
    from numba import types as t

    f, i = t.float64, t.int64

    def ro(nd, dt=f):
        return t.Array(dt, nd, "C", readonly=True)

    def rw(nd, dt=f):
        return t.Array(dt, nd, "C")

    return {
        "solve_arm": (ro(1), ro(1), ro(2), rw(1), ro(1), rw(2), rw(2)),
        "solutions": (ro(1), ro(1), ro(2), ro(1), ro(1), rw(2)),
        "nearest": (ro(1), ro(1), ro(2), ro(1), i, rw(1)),
        "raw_solutions": (ro(1), ro(1), ro(2), ro(1), i, f, rw(2)),
        "fk_into": (ro(1), ro(1), rw(1), rw(2)),
        "arm_angle": (ro(1), ro(1)),
        "nearest_many": (ro(1), ro(2), ro(3), ro(2), i, rw(2), rw(1, i)),
    }


ENTRIES = ("solve_arm", "solutions", "nearest", "raw_solutions", "fk_into", "arm_angle", "nearest_many")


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
