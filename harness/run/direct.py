"""The peer libraries called directly, as their users write the call: the reference the adapters
are measured against; and the project's own compiled kernels on preallocated arrays, the floor
under their ``solve``.

Each ``direct_*`` function takes (adapter, kin, target, q0, seed, max_iters, tol_pos, tol_rot) and
returns ``(call, answer)``: ``call(deadline_ns=None)`` is the library call alone, on arguments
already built (what a timer should hold), and ``answer(raw)`` maps what it returned to q (dof,)
in the robot's joint order. They use the adapter's cached library objects, built once per robot
as a user would build them, with the adapter's settings, so that both sides solve the same
problem and their answers can be compared to the bit. Neither side's answer is trusted: the
caller re-checks q by MuJoCo FK and the joint limits.

:func:`direct_for` picks the function of a solver, or says why there is none.
"""

from __future__ import annotations

import math

import numpy as np


def direct_pybullet(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``resetJointState`` to q0 and one ``calculateInverseKinematics`` with the adapter's settings
    (maxNumIterations, residualThreshold, jointDamping, solver, null-space lists when it uses them)."""
    body = adapter.model_for(kin)
    p = body.p
    b, ee, c, joints = body.body, body.ee, body.client, body.joints
    pos = target.p.tolist()
    start = np.asarray(q0, dtype=float).tolist()
    kwargs = adapter.ik_kwargs(kin, body, target, q0, adapter.max_num_iterations or max_iters)

    def call(deadline_ns=None):
        for j, v in zip(joints, start):
            p.resetJointState(b, j, v, physicsClientId=c)
        return p.calculateInverseKinematics(b, ee, pos, **kwargs)

    return call, lambda out: np.asarray(out, dtype=float)[body.order]


def direct_rtb(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``ets.ik_LM(Tep, q0=q, ilimit=30, slimit=100, tol=tol, joint_limits=True)`` (the adapter's ilimit
    and slimit, 30 and 100 by default), after C's ``srand(seed)``: ik_LM takes no seed, its restarts
    draw from C's rand()."""
    from solvers.peers.rtb_ik import srand_seed

    m = adapter.model_for(kin)
    ets, srand = m.ets, m.srand
    Tep = np.eye(4)
    Tep[:3, :3], Tep[:3, 3] = target.R, target.p
    Tep.setflags(write=False)
    q = np.array(np.clip(q0, m.lo, m.hi)[m.perm])
    tol = 0.5 * (tol_pos if kin.position_only else min(tol_pos, tol_rot)) ** 2
    s = srand_seed(0 if seed is None else seed)
    ilimit = int(min(adapter.ilimit, max_iters))
    slimit = int(adapter.slimit)
    extra = {} if m.mask is None else {"mask": m.mask}  # position-only robots weigh the rotation rows out

    def call(deadline_ns=None):
        srand(s)
        return ets.ik_LM(Tep, q0=q, ilimit=ilimit, slimit=slimit, tol=tol, joint_limits=True, **extra)

    def answer(sol):
        out = np.empty(kin.dof)
        out[m.perm] = sol.q if sol.success else q  # rtb returns a fresh random q when every search fails
        return out

    return call, answer


def direct_ikpy(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``chain.inverse_kinematics_frame(frame, initial_position, orientation_mode="all",
    optimizer="least_squares")`` with a callback that stops scipy within tolerance."""
    c = adapter.model_for(kin)
    full = np.zeros(c.n_links)
    full[c.active] = np.clip(q0, kin.joint_limits[:, 0], kin.joint_limits[:, 1])[c.inverse]
    frame = np.eye(4)
    frame[:3, :3], frame[:3, 3] = target.R, target.p
    chain = c.chain
    half = 2.0 * math.sqrt(2.0)

    def stop_at_tolerance(intermediate_result):  # a user's callback: stop scipy once the pose is good enough
        r = intermediate_result.fun
        if (math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) <= tol_pos
                and 2.0 * math.asin(min(1.0, float(np.linalg.norm(r[3:])) / half)) <= tol_rot):
            raise StopIteration

    def call(deadline_ns=None):
        return chain.inverse_kinematics_frame(frame, initial_position=full, orientation_mode="all",
                                              optimizer="least_squares", optimizer_budget=max_iters,
                                              optimizer_kwargs={"callback": stop_at_tolerance})

    return call, lambda out: np.asarray(out, dtype=float)[c.active][c.order]


def _qp_loop(pose, step, integrate, target, max_iters, failures, tol_pos, tol_rot):
    """A user's differential-IK loop: measure the pose, stop within tolerance, else step and integrate;
    a failed QP (one of the library's ``failures``) ends it. The error is the adapter's own measure
    (solvers.loop.error_twist, numpy norms), so that both sides stop at the same iteration."""
    from solvers.loop import error_twist

    e = np.zeros(6)
    pt, Rt = target.p, target.R
    for it in range(max_iters + 1):
        p, R = pose()
        error_twist(pt, Rt, p, R, e)
        if math.sqrt(float(e[:3] @ e[:3])) <= tol_pos and math.sqrt(float(e[3:] @ e[3:])) <= tol_rot:
            return
        if it == max_iters:
            return
        try:
            v = step()
        except failures:
            return
        integrate(v)


def direct_mink(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """mink's FrameTask and ConfigurationLimit, ``solve_ik`` with daqp and ``integrate_inplace`` in a loop."""
    m = adapter.model_for(kin)
    mink = m.mink
    conf = mink.Configuration(kin.robot.model)
    task = mink.FrameTask(m.ee, "site", position_cost=1.0, orientation_cost=1.0, gain=1.0, lm_damping=0.0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = target.R, target.p
    goal = mink.SE3.from_matrix(T)
    tasks, limits = [task], [mink.ConfigurationLimit(kin.robot.model)]
    q = np.clip(q0, kin.joint_limits[:, 0], kin.joint_limits[:, 1])
    data, site, damping = conf.data, m.site, adapter.damping

    def call(deadline_ns=None):
        conf.update(q)
        task.set_target(goal)
        _qp_loop(lambda: (data.site_xpos[site], data.site_xmat[site].reshape(3, 3)),
                 lambda: mink.solve_ik(conf, tasks, 1.0, "daqp", damping=damping, limits=limits),
                 lambda v: conf.integrate_inplace(v, 1.0), target, max_iters, m.failures, tol_pos, tol_rot)
        return data.qpos.copy()

    return call, lambda out: out[m.qsel]


def direct_pink(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """pink's FrameTask and the adapter's limit, ``solve_ik`` with daqp and ``integrate_inplace`` in a loop."""
    m = adapter.model_for(kin)
    pink, pin = m.pink, m.pin
    conf = pink.Configuration(m.model, m.model.createData(), m.q)
    task = pink.FrameTask(m.frame, position_cost=1.0, orientation_cost=1.0, lm_damping=0.0, gain=1.0)
    goal = pin.SE3(np.array(target.R), np.array(target.p))
    tasks, limits = [task], [m.limit]
    q = m.q.copy()
    q[m.qsel] = np.clip(q0, kin.joint_limits[:, 0], kin.joint_limits[:, 1])
    frame, damping = m.frame, adapter.damping

    def pose():
        T = conf.get_transform_frame_to_world(frame)
        return T.translation, T.rotation

    def call(deadline_ns=None):
        conf.update(q)
        task.set_target(goal)
        _qp_loop(pose, lambda: pink.solve_ik(conf, tasks, 1.0, "daqp", damping=damping, limits=limits),
                 lambda v: conf.integrate_inplace(v, 1.0), target, max_iters, m.failures, tol_pos, tol_rot)
        return np.array(conf.q)

    return call, lambda out: out[m.qsel]


def direct_lmfast(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3, starts=None):
    """lm-fast's (or analytic+lm's) compiled kernels on preallocated arrays (what its ``solve`` wraps): the
    closed form's nearest solution as the start where the solver uses it, then ``solve_single`` (with the
    caller's start sequence, when given)."""
    from solvers.fast import _seed63, _starts, packed_for

    pk = packed_for(kin)
    K, AK = adapter._K, adapter._AK if pk.kind >= 0 else None
    adapter._prepare_kernels()
    cfg = adapter._cfg(tol_pos, tol_rot, max_iters)
    start = np.array(q0, dtype=float)
    S = _starts(starts, pk.dof)
    q, info, hist = np.empty(pk.dof), np.empty(K.NINFO), np.empty((0, 3))
    s = _seed63(seed)
    pt, Rt = target.p, target.R

    def call(deadline_ns=None):
        qs = q if AK is not None and AK.nearest(pk.G, pt, Rt, start, pk.kind, q) > 0 else start
        K.solve_single(pk.MF, pk.MI, pt, Rt, start, qs, S, cfg, s, 0.0, q, info, hist)
        return q

    return call, lambda out: out.copy()


def direct_analytic(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """The closed forms' compiled kernel ``solve_arm`` on preallocated arrays (what ``analytic``'s ``solve``
    wraps); its answer is every solution it kept, (k, dof), nearest to q0 first."""
    from solvers.analytic import arm_of

    arm, why = arm_of(kin)
    if arm is None:
        raise ValueError(why)
    from solvers import _analytickernel as ak

    K, cfg = adapter._K, adapter._cfg(arm)
    K.ready(("solve_arm",))
    G, pt, Rt = arm.G, target.p, target.R
    start = np.array(q0, dtype=float)  # the kernel clips it into the limits in place: the same start after
    out = np.empty((8 * max(1, int(cfg[ak.C_SAMPLES])), arm.dof))
    info = np.empty((3, 3))

    def call(deadline_ns=None):
        return K.solve_arm(G, pt, Rt, start, cfg, out, info)

    return call, lambda m: out[:max(0, m)].copy()


def direct_tracik(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``pytracik.ik(solver, seed, x, y, z, qx, qy, qz, qw)`` on the adapter's TRAC_IK solver (its timeout,
    epsilon and solve type), after C's ``srand(seed)``; TRAC-IK gives no configuration when it fails."""
    import pytracik

    from solvers.peers.rtb_ik import srand_seed

    m = adapter.model_at(kin, adapter.epsilon_for(tol_pos, tol_rot))
    start = np.clip(np.asarray(q0, dtype=float), kin.joint_limits[:, 0], kin.joint_limits[:, 1])
    seed_q = np.ascontiguousarray(start[m.perm])
    w, x, y, z = (float(v) for v in target.quat)
    px, py, pz = (float(v) for v in target.p)
    s, srand, solver = srand_seed(0 if seed is None else seed), m.srand, m.solver

    def call(deadline_ns=None):
        srand(s)
        return pytracik.ik(solver, seed_q, px, py, pz, x, y, z, w)

    def answer(out):
        if out[0] < 0:
            return start
        q = np.empty(kin.dof)
        q[m.perm] = out[1:]
        q[m.continuous] = np.mod(q[m.continuous] + math.pi, 2 * math.pi) - math.pi
        return q

    return call, answer


def _held(adapter, kin, q0):
    plan, why = adapter.plan_for(kin)
    if plan is None:
        raise ValueError(why)
    return adapter.model_at(kin, adapter.held_value(kin, plan, q0))


def direct_eaik(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``robot.calculate_IK(T)`` of EAIK on the 4x4 target, the robot built as the adapter builds it (the held
    joint of a 7-joint arm at the start's value); its answer is every exact solution, (k, dof)."""
    plan, rob = _held(adapter, kin, q0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = target.R, target.p

    def answer(sol):
        Q = np.empty((len(sol.Q), kin.dof))
        Q[:, plan.order] = np.asarray(sol.Q, dtype=float).reshape(-1, kin.dof)
        return Q[~np.asarray(sol.is_LS, dtype=bool)]

    return (lambda deadline_ns=None: rob.calculate_IK(T)), answer


def direct_ikgeo(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``robot.get_ik(R, t)`` of IK-Geo on the target in its frame (R_06 transposed: the binding reads row-major
    data as column-major), the robot as the adapter builds it; its answer is every exact solution, (k, dof)."""
    _, m = _held(adapter, kin, q0)
    Rt, t = m.frame(target.p, target.R)
    get_ik = m.robot.get_ik

    def answer(sols):
        return np.array([m.to_q(theta, kin.dof) for theta, ls in sols if not ls]).reshape(-1, kin.dof)

    return (lambda deadline_ns=None: get_ik(Rt, t)), answer


def direct_frankik(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """``frankik.ik_full(T, q0, q7, False)`` on the flange pose (the Panda's ee) at the start's q7 (or the
    adapter's q7); its answer is every solution it returns (the rows that are not NaN), (k, 7)."""
    import frankik

    plan, _ = adapter.plan_for(kin)
    if plan is None:
        raise ValueError(adapter.supports(kin)[1])
    q7 = adapter.held_value(kin, plan, q0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = target.R, target.p
    start = np.array(q0, dtype=float)
    ik_full = frankik.ik_full

    def answer(rows):
        Q = np.asarray(rows, dtype=float).reshape(-1, 7)
        return Q[np.all(np.isfinite(Q), axis=1)]

    return (lambda deadline_ns=None: ik_full(T, start, q7, False)), answer


def direct_pyroki(adapter, kin, target, q0, seed, max_iters, tol_pos=1e-4, tol_rot=1e-3):
    """PyRoki's basic IK problem (pose cost and limit cost, jaxls LM, dense Cholesky) jitted, on the target
    as wxyz_xyz and the start in PyRoki's joint order, its answer read back to numpy; compiled before
    (``adapter.warm``), as its users compile once and solve many times."""
    from solvers.peers.pyroki_ik import _wxyz_xyz

    m = adapter.model_for(kin)
    adapter.warm(kin, max_iters)
    T = _wxyz_xyz([target.p], [target.R])[0]
    start = m.to_pyroki(q0)
    one, robot, link, hard = m.one, m.robot, m.link, adapter.limits == "constraint"

    def call(deadline_ns=None):
        return np.asarray(one(robot, link, T, start, max_iters=int(max_iters), hard=hard)[0])

    return call, m.from_pyroki


DIRECT = {"pybullet": direct_pybullet, "rtb-lm": direct_rtb, "ikpy": direct_ikpy, "mink": direct_mink,
          "pink": direct_pink, "lm-fast": direct_lmfast, "analytic+lm": direct_lmfast, "analytic": direct_analytic,
          "trac-ik": direct_tracik, "eaik": direct_eaik, "ik-geo": direct_ikgeo, "frankik": direct_frankik,
          "pyroki": direct_pyroki}
"""The direct call of each solver that has one, by registered name."""


def direct_for(solver, kin):
    """(the ``direct_*`` function of ``solver`` on ``kin``'s robot, "") or (None, why there is none)."""
    fn = DIRECT.get(solver.name)
    if fn is None:
        return None, f"no direct call of {solver.name}"
    if solver.name == "analytic":
        from solvers.analytic import arm_of

        arm, why = arm_of(kin)
        if arm is None:
            return None, why
    if solver.name == "pybullet" and solver.calls != 1:
        return None, "the direct call is one calculateInverseKinematics; the adapter makes up to calls=" \
                     f"{solver.calls}"
    return fn, ""
