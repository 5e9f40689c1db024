"""The scenes of the scene suites: obstacles placed around any arm, scaled to its reach.

A scene is a set of boxes in the world frame (:class:`robots.collision.Scene`, an MJCF document by
``scene.mjcf()``), sized from the arm's reach r and shoulder point c (:func:`harness.task.suites.constants`)
and standing on the plane of its base (the lowest point of the geometry fixed to the world or turning on it,
else the base frame's origin):

- ``table``: a table top under the arm (3 r across, its top 1 mm below the base) and a wall beside it, at
  0.5 r from the shoulder along +y, 2 r high;
- ``shelf``: the table and, in front of the arm along +x, a shelf of bins open toward the arm: 2 x 2 bins
  (0.3 r wide, 0.24 r high, 0.3 r deep) from 0.45 r in front of the shoulder, centred on its height; a
  planar arm gets one row of three bins in its plane.

The same scene object goes into the collision model (:meth:`robots.Robot.collision_model`), the reach
environment (drawn, and measured against each period) and the suites' targets.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.collision import Scene, SceneGeom
from robots.errors import UnknownNameError

SCENES = ("table", "shelf")
GAP = 1e-3  # [m] between the base and the table top
TABLE_THICKNESS = 0.04  # [m]
WALL_OFFSET = 0.75  # reaches from the shoulder to the wall, along +y (clear of the built-in arms at home)
SHELF_OFFSET = 0.45  # reaches from the shoulder to the shelf's open front, along +x
BIN = (0.3, 0.3, 0.24)  # a bin's inner depth (x), width (y), height (z) [reaches]
WOOD = (0.62, 0.48, 0.33, 1.0)
WALL = (0.75, 0.75, 0.72, 1.0)


def base_height(robot) -> float:
    """The lowest point [m] at home of the robot's collision geometry fixed to the world or on the first
    link (which turns on the base), else the z of the base frame (0)."""
    spec, _ = robot.collision_spec()
    if spec is None:
        return 0.0
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[list(robot.qpos_adr)] = robot.home
    mujoco.mj_kinematics(m, d)
    zs = []
    for g in range(m.ngeom):
        w = int(m.body_weldid[m.geom_bodyid[g]])
        if int(m.body_weldid[m.body_parentid[w]]) != 0 or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        R = d.geom_xmat[g].reshape(3, 3)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
        zs.append(float(np.min(corners @ R.T[:, 2] + d.geom_xpos[g, 2])))
    return min(zs) if zs else 0.0


def _box(name, lo, hi, rgba) -> SceneGeom:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return SceneGeom(name, "box", tuple(0.5 * (hi - lo)), tuple(0.5 * (hi + lo)), rgba=rgba)


def make_scene(name: str, robot) -> Scene:
    """The scene ``name`` (one of ``SCENES``) around ``robot``, scaled to its reach."""
    from .suites import constants

    if name not in SCENES:
        raise UnknownNameError("scene", name, SCENES)
    consts = constants(robot)
    c, r = np.asarray(consts["center"], float), float(consts["reach"])
    zt = base_height(robot) - GAP
    half = 1.5 * r
    geoms = [_box("table", (c[0] - half, c[1] - half, zt - TABLE_THICKNESS), (c[0] + half, c[1] + half, zt), WOOD)]
    if name == "table":
        y = c[1] + WALL_OFFSET * r
        geoms.append(_box("wall", (c[0] - half, y, zt), (c[0] + half, y + 0.02, zt + 2.0 * r), WALL))
        return Scene(name, tuple(geoms))
    planar = tuple(robot.task_rows) == (0, 1)
    t = max(0.01, 0.02 * r)  # board thickness
    depth, width, height = (f * r for f in BIN)
    rows, cols = (1, 3) if planar else (2, 2)
    x0 = c[0] + SHELF_OFFSET * r
    x1 = x0 + depth
    y_lo = c[1] - 0.5 * (cols * width + (cols + 1) * t)
    z_lo = c[2] - 0.5 * (rows * height + (rows + 1) * t)
    y_hi = y_lo + cols * width + (cols + 1) * t
    z_hi = z_lo + rows * height + (rows + 1) * t
    geoms.append(_box("shelf_back", (x1, y_lo, min(zt, z_lo)), (x1 + t, y_hi, z_hi), WOOD))
    for k in range(cols + 1):  # side and middle panels, down to the table
        y = y_lo + k * (width + t)
        geoms.append(_box(f"shelf_side{k}", (x0, y, min(zt, z_lo)), (x1, y + t, z_hi), WOOD))
    for k in range(rows + 1):  # boards
        z = z_lo + k * (height + t)
        geoms.append(_box(f"shelf_board{k}", (x0, y_lo, z), (x1, y_hi, z + t), WOOD))
    bins = []
    for i in range(rows):
        for j in range(cols):
            lo = np.array([x0, y_lo + t + j * (width + t), z_lo + t + i * (height + t)])
            bins.append((lo, lo + np.array([depth, width, height])))
    return Scene(name, tuple(geoms), np.array(bins), np.array([1.0, 0.0, 0.0]))


def scene(name: str, robot) -> Scene:
    """:func:`make_scene`, made once per robot object."""
    cache = getattr(robot, "_ikbench_scenes", None)
    if cache is None:
        cache = {}
        try:
            robot._ikbench_scenes = cache
        except AttributeError:
            pass
    if name not in cache:
        cache[name] = make_scene(name, robot)
    return cache[name]
