"""The arm itself: a MuJoCo rendering of one trajectory trial, saved as a GIF.

The run's CSVs hold errors, not joint configurations, so the frames are recomputed: the
trajectory suite gives the same targets and start for the same seed, and one solver of the run
(its best on that suite, dls on a tie) tracks them, warm-started frame to frame as the runner does.
Each frame shows the arm at its solution, the target as a green sphere (with its orientation
as a small RGB triad on arms with an orientation task) and the end effector's trail in magenta.

Rendering is offscreen (``mujoco.Renderer``); ``MUJOCO_GL`` defaults to ``egl`` so that no
display is needed. It may be set to ``osmesa`` where EGL is missing.
"""

from __future__ import annotations

import io
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import robots  # noqa: E402
import solvers  # noqa: E402
from robots.errors import InputError, RunError  # noqa: E402

from ..run.config import DEFAULT_MAX_ITERS, DEFAULT_TOL  # noqa: E402
from ..run.specs import RobotRef, SolverSpec, file_change  # noqa: E402
from ..task import suites  # noqa: E402
from ..task.check import Checker  # noqa: E402
from ..task.gl import headless_gl  # noqa: E402

WIDTH, HEIGHT = 400, 300  # [px] of each GIF frame
FRAME_MS = 80  # [ms] per frame in the GIF
MAX_FRAMES = 60  # frames beyond this are subsampled evenly
TARGET_RGBA = (0.1, 0.85, 0.2, 0.55)
TRAIL_RGBA = (0.85, 0.2, 0.85, 0.9)  # magenta: not to be confused with the red x axis
ARM_ALPHA = 0.75  # opacity of the arm, so a target inside a link shows through
PREFERRED_SOLVERS = ("dls", "dls-adaptive", "lm", "sdls", "pinv")


def render_model(robot) -> mujoco.MjModel:
    """The robot's model with a floor, lights and a sky added for rendering (kinematics unchanged).

    The joints, bodies and their order are those of ``robot.model``, so a configuration of
    ``robot`` is a ``qpos`` of this model. A model without geometry (a URDF loaded kinematics-only)
    is drawn as capsules from each link's origin to its children's.
    """
    spec = robot.spec()
    spec.compiler.discardvisual = False  # a URDF's default would drop the floor (a visual-only geom)
    if robot.model.ngeom == 0:
        _stick_figure(spec, float(robot.model.stat.extent))
    extent = float(robot.model.stat.extent)
    low = _lowest_point(robot)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.global_.offwidth = max(WIDTH, 640)
    spec.visual.global_.offheight = max(HEIGHT, 480)
    spec.add_texture(name="ikbench_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.85, 0.9, 0.97], rgb2=[0.45, 0.55, 0.7],
                     width=64, height=64)
    spec.add_texture(name="ikbench_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.82, 0.82, 0.8], rgb2=[0.72, 0.72, 0.7],
                     width=256, height=256)
    spec.add_material(name="ikbench_floor", textures=["", "ikbench_grid"], texrepeat=[6, 6], rgba=[1, 1, 1, 1])
    wb = spec.worldbody
    wb.add_light(name="ikbench_key", pos=[extent, -extent, 3 * extent], dir=[-1, 1, -3],
                 diffuse=[0.5, 0.5, 0.5], castshadow=False)  # shadows triple the cost of software rendering
    wb.add_light(name="ikbench_top", pos=[0, 0, 4 * extent], dir=[0, 0, -1], diffuse=[0.4, 0.4, 0.4],
                 castshadow=False)
    wb.add_geom(name="ikbench_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3 * extent, 3 * extent, 0.05],
                pos=[0, 0, low - 0.002], material="ikbench_floor", rgba=[1, 1, 1, 1], contype=0, conaffinity=0)
    try:
        m = spec.compile()
    except Exception as e:
        raise RunError(f"cannot compile the render model of {robot.name}: {' '.join(str(e).split())}") from None
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ikbench_floor")
    arm = np.arange(m.ngeom) != floor
    m.geom_rgba[arm, 3] = np.minimum(m.geom_rgba[arm, 3], ARM_ALPHA)  # the target inside a link stays visible
    return m


def _stick_figure(spec: mujoco.MjSpec, extent: float) -> None:
    """Capsules along the links (parent origin to child origin), so that a model without geometry shows."""
    radius = 0.02 * max(extent, 0.5)
    for b in spec.bodies:
        parent = b.parent
        if parent is None or b.name == "world" or parent.name == "world" and not len(b.joints):
            continue
        pos = np.asarray(b.pos, dtype=float)
        if np.linalg.norm(pos) < 1e-6:
            continue
        parent.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *pos], size=[radius, 0, 0],
                        rgba=[0.55, 0.6, 0.7, 1], contype=0, conaffinity=0, mass=0)


def _lowest_point(robot) -> float:
    """The lowest z [m] of the robot's geoms at its home pose (where the floor goes)."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[list(robot.qpos_adr)] = robot.home
    mujoco.mj_kinematics(m, d)
    if m.ngeom == 0:
        return 0.0
    return float(np.min(d.geom_xpos[:, 2] - m.geom_rbound))


def _camera(robot, points: np.ndarray) -> mujoco.MjvCamera:
    """A free camera that frames the robot base and the given points [m]."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    pts = np.vstack([points, np.zeros((1, 3))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    span = float(max(np.linalg.norm(hi - lo), 0.3))
    if robot.position_only:  # planar arms move in the horizontal plane: look down on them
        cam.elevation, cam.azimuth = -75.0, 90.0
        cam.distance = 1.5 * span
    else:
        cam.elevation, cam.azimuth = -25.0, 135.0
        cam.distance = 1.3 * span
    cam.lookat[:] = centre
    return cam


def _add_sphere(scene, pos, radius: float, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_SPHERE), np.array([radius, 0, 0], float),
                        np.asarray(pos, float), np.eye(3).ravel(), np.asarray(rgba, np.float32))
    scene.ngeom += 1


def _add_segment(scene, a, b, width: float, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_CAPSULE), np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, int(mujoco.mjtGeom.mjGEOM_CAPSULE), width, np.asarray(a, float), np.asarray(b, float))
    scene.ngeom += 1


def render_frames(robot, qs: np.ndarray, targets, labels=None, *, width: int = WIDTH, height: int = HEIGHT) -> list[np.ndarray]:
    """Render the arm at each configuration with its target.

    Args:
        robot: a :class:`robots.Robot`.
        qs: (T, dof) joint configurations [rad].
        targets: T :class:`robots.Pose` targets, drawn as spheres (plus an orientation triad when
            the robot has an orientation task).
        labels: optional T strings written in the frame's top-left corner.
        width, height: image size [px].

    Returns:
        T RGB images, each (height, width, 3) uint8.
    """
    from PIL import Image, ImageDraw

    qs = np.asarray(qs, float)
    if qs.ndim != 2 or qs.shape[1] != robot.dof or len(qs) != len(targets) or len(qs) == 0:
        raise RunError(f"render_frames: need (T, {robot.dof}) configurations and T targets, got {qs.shape} and {len(targets)}")
    m = render_model(robot)
    d = mujoco.MjData(m)
    adr = list(robot.qpos_adr)
    tp = np.array([t.p for t in targets], float)
    kin = robot.kinematics()
    ee = np.array([kin.fk(q)[0] for q in qs])
    bodies = []
    for q in qs[:: max(1, len(qs) // 10)]:
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        bodies.append(d.xpos[1:].copy())
    cam = _camera(robot, np.vstack([tp, ee, *bodies]))
    radius = 0.03 * max(float(robot.model.stat.extent), 0.5)
    axis_len = 5 * radius
    images = []
    try:
        headless_gl()
        renderer = mujoco.Renderer(m, height, width)
    except Exception as e:  # no EGL/OSMesa: say how to fix it instead of a traceback
        raise RunError(f"cannot render with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {' '.join(str(e).split())}; "
                       "set MUJOCO_GL=egl or osmesa") from None
    try:
        for i, q in enumerate(qs):
            d.qpos[adr] = q
            mujoco.mj_kinematics(m, d)
            renderer.update_scene(d, camera=cam)
            scn = renderer.scene
            _add_sphere(scn, tp[i], radius, TARGET_RGBA)
            if not robot.position_only:
                R = np.asarray(targets[i].R, float)
                for k, rgba in enumerate(((0.9, 0.1, 0.1, 1), (0.1, 0.8, 0.1, 1), (0.1, 0.2, 0.9, 1))):
                    _add_segment(scn, tp[i], tp[i] + axis_len * R[:, k], 0.15 * radius, rgba)
            for j in range(max(0, i - 60), i):
                _add_segment(scn, ee[j], ee[j + 1], 0.12 * radius, TRAIL_RGBA)
            img = renderer.render().copy()
            if labels is not None:
                im = Image.fromarray(img)
                ImageDraw.Draw(im).text((6, 4), labels[i], fill=(20, 20, 20))
                img = np.asarray(im)
            images.append(img)
    finally:
        renderer.close()
    return images


def gif_bytes(images: list[np.ndarray], frame_ms: int = FRAME_MS) -> bytes:
    """The images as a looping GIF."""
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, np.stack(images), extension=".gif", duration=frame_ms, loop=0)
    return buf.getvalue()


def run_solvers(run) -> dict[str, SolverSpec]:
    """Label -> the solver spec of each solver of the run (as its run.json records them)."""
    out = {}
    for v in run.meta.args.get("solvers") or []:
        try:
            spec = SolverSpec.from_json(v)
        except InputError:
            continue
        out[spec.label] = spec
    return out


def run_robot(run, label: str):
    """The robot ``label`` of the run, loaded as the run loaded it.

    Raises:
        RunError: it is not a robot of the run or a built-in one, or its model file is gone or
            changed since the run (one line saying which).
    """
    ref = None
    for v in run.meta.args.get("robots") or []:
        try:
            r = RobotRef.from_json(v)
        except InputError:
            continue
        if r.label == label:
            ref = r
    if ref is None:
        if label not in robots.names():
            raise RunError(f"cannot animate robot {label!r}: run.json does not say where its model is")
        ref = RobotRef(label, label)
    why = file_change(label, run.meta.robots.get(label, {}))
    if why:
        raise RunError(f"not animated: {why}")
    return ref.load()


def animation_solver(run, robot: str) -> str:
    """The solver (label) to animate on ``robot``: the run's solver with the best trajectory success
    (ties broken by ``PREFERRED_SOLVERS``, then label); ``dls`` when none of the run's can run here."""
    s = run.summary[run.summary["robot"] == robot]
    traj = s[s["suite"] == "trajectory"].set_index("solver")["success_rate"]
    rank = {n: i for i, n in enumerate(PREFERRED_SOLVERS)}
    specs = run_solvers(run)
    use = {n: specs[n].use if n in specs else n for n in dict.fromkeys(s["solver"])}
    ran = [n for n, u in use.items() if u in solvers.names() and solvers.available(u)[0]]
    ran.sort(key=lambda n: (-float(traj.get(n, 0.0)), rank.get(use[n], len(rank)), n))
    return ran[0] if ran else "dls"


def track_trajectory(robot, trial, solver, tol_pos: float, tol_rot: float, max_iters: int):
    """Solve every frame of a trajectory trial, warm-started from the previous frame's solution.

    Returns:
        qs (T, dof) [rad], pos_err (T,) [m], rot_err (T,) [rad] as measured by MuJoCo FK.
    """
    kin = robot.kinematics()
    checker = Checker(robot)
    q = np.array(trial.q0, float)
    qs, pe, re = [], [], []
    for target in trial.targets:
        res = solver.solve(kin, target, q, tol_pos=tol_pos, tol_rot=tol_rot, max_iters=max_iters,
                           seed=trial.seed, record=True)  # as the runner calls it
        q = np.array(res.q, float)
        chk = checker.check(target, q, manipulability=False)
        qs.append(q)
        pe.append(chk.pos_err)
        re.append(chk.rot_err)
    return np.array(qs), np.array(pe), np.array(re)


def animation_trial(run, robot: str, solver: str) -> int:
    """The first trajectory trial the solver tracked successfully in the run (trials.csv), else 0."""
    t = run.trials
    t = t[(t["robot"] == robot) & (t["solver"] == solver) & (t["suite"] == "trajectory")]
    ok = t[t["success"].astype(str).str.lower().isin(("1", "true", "1.0"))]
    return int(ok["trial"].min()) if not ok.empty else 0


def arm_gif(run, robot_name: str, *, trial_index: int | None = None) -> bytes:
    """A GIF of a trajectory trial of the run's seed on ``robot_name``, tracked by
    :func:`animation_solver` with the run's tolerances.

    Args:
        run: a :class:`harness.reports.plots.RunData`.
        robot_name: a robot of the run (its label).
        trial_index: the trial to show; default :func:`animation_trial`.

    Raises:
        RunError: the robot cannot be re-loaded (:func:`run_robot`), or it cannot be rendered here.
    """
    robot = run_robot(run, robot_name)
    meta = run.meta
    seed = int(meta.arg("seed", 0))
    start = str(meta.arg("start", "random"))
    tol_pos = float(meta.arg("tol_pos", DEFAULT_TOL[0]))
    tol_rot = float(meta.arg("tol_rot", DEFAULT_TOL[1]))
    max_iters = int(meta.arg("max_iters", DEFAULT_MAX_ITERS))
    name = animation_solver(run, robot_name)
    if trial_index is None:
        trial_index = animation_trial(run, robot_name, name)
    # the run's draws: free of collisions unless --allow-collisions (a run from before collisions were checked)
    collision = None if meta.arg("allow_collisions", True) else robot.collision_model()
    trial = suites.trial("trajectory", robot, trial_index, seed, start if start in suites.STARTS else "random",
                         collision)
    spec = run_solvers(run).get(name, SolverSpec(name, name))
    qs, pe, re = track_trajectory(robot, trial, spec.make(), tol_pos, tol_rot, max_iters)
    idx = np.unique(np.linspace(0, len(qs) - 1, min(len(qs), MAX_FRAMES)).round().astype(int))
    targets = [trial.targets[i] for i in idx]
    labels = []
    for i in idx:
        err = f"pos err {pe[i]:.1e} m" + ("" if robot.position_only else f", rot err {re[i]:.1e} rad")
        labels.append(f"{robot_name} | {name} | trajectory trial {trial_index} | frame {i}/{len(qs) - 1}\n{err}")
    return gif_bytes(render_frames(robot, qs[idx], targets, labels))


def worst_flip(run):
    """(robot, solver, suite, trial) of the sim episode with the most flips in the run (ties: the largest
    demanded joint speed); RunError when no sim episode flipped."""
    t = run.trials
    t = t[t["suite"].isin(("sim-path", "sim-singular"))].copy()
    if t.empty:
        raise RunError("no sim-path or sim-singular episodes in the run; the flip animation needs one")
    t["flips_n"] = pd.to_numeric(t["flips"], errors="coerce").fillna(0)
    t["demand"] = pd.to_numeric(t["qd_demand_peak"], errors="coerce").fillna(0)
    t = t.sort_values(["flips_n", "demand"], ascending=False, kind="stable")
    row = t.iloc[0]
    if row["flips_n"] <= 0:
        raise RunError("no sim episode of the run flipped; nothing to animate")
    return str(row["robot"]), str(row["solver"]), str(row["suite"]), int(row["trial"])


def flip_gif(run) -> bytes:
    """A GIF of the sim episode with the most flips, replayed with the run's seed, mode and solver."""
    from ..task.env import ReachEnv
    from ..task.episode import Servo, run_episode

    robot_name, solver_name, suite, index = worst_flip(run)
    robot = run_robot(run, robot_name)
    meta = run.meta
    start = str(meta.arg("start", "random"))
    collision = None if meta.arg("allow_collisions", True) else suites.collision_model(suite, robot)
    trial = suites.trial(suite, robot, index, int(meta.arg("seed", 0)), start if start in suites.STARTS else "random",
                         collision)  # the run's draw
    spec = run_solvers(run).get(solver_name, SolverSpec(solver_name, solver_name))
    solver = spec.make()
    tol_pos = float(meta.arg("tol_pos", DEFAULT_TOL[0]))
    tol_rot = float(meta.arg("tol_rot", DEFAULT_TOL[1]))
    env = ReachEnv(robot, suite, mode=str(meta.arg("sim", "dynamic")), tol_pos=tol_pos, tol_rot=tol_rot,
                   max_steps=None, control_hz=suites.control_hz(suite, float(meta.arg("control_hz", 20.0))))
    servo = Servo(solver, env.kin, tol_pos, tol_rot, int(meta.arg("max_iters", DEFAULT_MAX_ITERS)), seed=trial.seed)
    ep = run_episode(env, solver, options={"trial": trial}, servo=servo, detail=True)
    qs = np.asarray(ep.qs, float)
    idx = np.unique(np.linspace(0, len(qs) - 1, min(len(qs), MAX_FRAMES)).round().astype(int))
    timed = suites.is_timed_path(suite) and len(trial.targets) > 1
    targets = [env.task.reference(int(i)) if timed else trial.targets[min(i, len(trial.targets) - 1)] for i in idx]
    flip = ep.flip_periods()
    labels = []
    for i in idx:
        k = max(0, i - 1)
        demand = ep.qd_demand[k] if ep.qd_demand else 0.0
        err = ep.track_pos[k] if ep.track_pos else 0.0
        flips = sum(1 for j in range(min(i, len(flip))) if flip[j] and (j == 0 or not flip[j - 1]))
        labels.append(f"{robot_name} | {solver_name} | {suite} episode {index} ({trial.kind}) | t {i * env.dt:.2f} s\n"
                      f"speed asked {demand:.3g} x limit, tracking error {err:.1e} m, flips so far {flips}")
    return gif_bytes(render_frames(robot, qs[idx], targets, labels))
