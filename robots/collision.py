"""Collision models: which geoms of a robot (and of a scene around it) may touch, and whether they do.

A :class:`CollisionModel` is a compiled MuJoCo model of the robot's collision geometry, with the scene's
obstacles (:class:`Scene`) added to its world body, and one MjData of its own. What counts:

- **Collision geoms.** A geom whose ``contype`` or ``conaffinity`` is nonzero (MuJoCo's own rule, so an
  MJCF's visual geoms with ``contype="0" conaffinity="0"`` are left out). A URDF's ``<collision>``
  elements are its collision geoms (:meth:`robots.Robot.collision_spec` compiles them, its ``<visual>``
  dropped); a mesh collides as its convex hull, as everywhere in MuJoCo.
- **Self pairs**: two collision geoms of the robot on different links that are not adjacent (one link the
  parent of the other, the world counted as a link: a base and the first link always touch at their
  joint), whose ``contype``/``conaffinity`` match, and whose links are not excluded. Exclusions are an
  MJCF's ``<contact><exclude body1 body2/>``, an SRDF's ``<disable_collisions link1 link2/>``
  (:func:`read_srdf`), and, for a user's model without an SRDF, the pairs already in collision at its
  home configuration (MoveIt's setup assistant disables those too, as "Default"). The built-in arms' MJCF
  files carry their exclusions, found by :func:`sample_pairs` as an SRDF's are: adjacent links, and links
  that never meet (or always do) in 20,000 configurations drawn inside the limits.
- **Environment pairs**: every collision geom of a moving link against every obstacle of the scene (the
  links welded to the world stand on the table by construction).

The query is MuJoCo's own ``mj_geomDistance`` on the non-excluded pairs alone, after ``mj_kinematics``:
no contact forces. A pair whose bounding spheres (``geom_rbound``) are apart cannot penetrate, and its
distance is at least theirs, so the exact query runs only on the pairs whose spheres overlap, then on
the others in the order of their spheres' distance while that is below the closest found. A
configuration is in collision when some pair's signed distance is negative (penetration);
``min_distance`` is the signed distance of the closest pair (bounded above by ``DISTMAX``).

The model is separate from ``robot.model`` (the kinematics and the physics), so that checking
collisions changes nothing the solvers or the simulation compute.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .errors import ModelError

DISTMAX = 10.0  # [m] distances are computed up to this; a larger one is reported as DISTMAX
SCENE_PREFIX = "scene/"  # the names of a scene's geoms in a collision model
SAMPLES = 20_000  # configurations :func:`sample_pairs` draws to find the pairs that never (or always) meet
SPHERES_FROM = 12  # pairs from which the bounding spheres filter them (below, numpy costs more than it saves)


@dataclass(frozen=True)
class Contact:
    """The collision check of one configuration.

    Attributes:
        self_collision: two links of the robot penetrate each other.
        env_collision: a link penetrates an obstacle of the scene.
        min_distance: the signed distance of the closest pair that is checked [m] (negative: the depth
            of a penetration); ``DISTMAX`` when every pair is farther.
        depth: the deepest penetration over the pairs [m] (0 when none).
        closest: the names of the closest pair's geoms (or their links' where unnamed).
    """

    self_collision: bool
    env_collision: bool
    min_distance: float
    depth: float
    closest: tuple[str, str] = ("", "")

    @property
    def ok(self) -> bool:
        """No penetration, of itself or of the scene."""
        return not (self.self_collision or self.env_collision)


@dataclass(frozen=True)
class SceneGeom:
    """An obstacle: a MuJoCo primitive in the world frame. size as MuJoCo's (a box's half sizes) [m]."""

    name: str
    type: str  # "box", "capsule", "cylinder", "sphere"
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.6, 0.5, 0.4, 1.0)


@dataclass(frozen=True)
class Scene:
    """Obstacles around a robot (see :mod:`harness.task.scenes`), and what the suites aim at in it.

    Attributes:
        name: "table", "shelf", ...
        geoms: the obstacles.
        bins: (k, 2, 3) the inner boxes (low corner, high corner) [m] of the scene's bins, for targets
            placed inside them; empty without bins.
        approach: (3,) the direction into the bins (a target's tool axis points along it).
    """

    name: str
    geoms: tuple[SceneGeom, ...]
    bins: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)), compare=False)
    approach: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]), compare=False)

    def mjcf(self) -> str:
        """The scene as an MJCF document (its obstacles in the world body)."""
        lines = [f'<mujoco model="scene-{self.name}">', "  <worldbody>"]
        for g in self.geoms:
            f = " ".join(repr(float(x)) for x in g.size)
            lines.append(f'    <geom name="{g.name}" type="{g.type}" size="{f}" '
                         f'pos="{" ".join(repr(float(x)) for x in g.pos)}" '
                         f'quat="{" ".join(repr(float(x)) for x in g.quat)}" '
                         f'rgba="{" ".join(repr(float(x)) for x in g.rgba)}"/>')
        lines += ["  </worldbody>", "</mujoco>"]
        return "\n".join(lines) + "\n"


_GEOM_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
               "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}


def add_scene(spec: mujoco.MjSpec, scene: Scene, collide: bool = True) -> None:
    """Add the scene's obstacles to ``spec``'s world body, named ``scene/<name>`` (``collide=False``: as
    visual geoms, contype and conaffinity 0, which is how the simulated arm sees them)."""
    for g in scene.geoms:
        spec.worldbody.add_geom(name=SCENE_PREFIX + g.name, type=_GEOM_TYPES[g.type], size=list(g.size) + [0.0] * (3 - len(g.size)),
                                pos=list(g.pos), quat=list(g.quat), rgba=list(g.rgba),
                                contype=1 if collide else 0, conaffinity=1 if collide else 0, mass=0.0, group=1)


def read_srdf(path) -> list[tuple[str, str]]:
    """The link pairs an SRDF file disables (``<disable_collisions link1=... link2=.../>``), in file order.

    Raises:
        ModelError: the file is missing or not XML.
    """
    p = Path(path)
    try:
        root = ET.fromstring(p.read_text())
    except OSError as e:
        raise ModelError(f"SRDF {p}: cannot read it ({e.strerror or e})") from None
    except ET.ParseError as e:
        raise ModelError(f"SRDF {p}: not XML ({e})") from None
    out = []
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a and b:
            out.append((a, b))
    return out


def _adjacent(m: mujoco.MjModel, b1: int, b2: int) -> bool:
    """The two bodies are the same link or neighbours: one's weld is the weld of the other's weld's parent
    (the world is a link, so a base link and the first moving link are neighbours)."""
    w1, w2 = int(m.body_weldid[b1]), int(m.body_weldid[b2])
    if w1 == w2:
        return True
    p1 = int(m.body_weldid[m.body_parentid[w1]])
    p2 = int(m.body_weldid[m.body_parentid[w2]])
    return p1 == w2 or p2 == w1


def _body_name(m: mujoco.MjModel, b: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"


def _geom_name(m: mujoco.MjModel, g: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or _body_name(m, int(m.geom_bodyid[g]))


def _link_body(m: mujoco.MjModel, name: str, parents: dict[str, str]) -> int:
    """The body of a link name: the body itself, or for a URDF link MuJoCo fused into its parent (a link
    on a fixed joint), the nearest ancestor that is a body (the world for the URDF's root link); -1 when
    neither."""
    seen = set()
    roots = set(parents.values()) - set(parents)
    while name and name not in seen:
        seen.add(name)
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        if b >= 0:
            return int(m.body_weldid[b])
        if name in roots:  # a URDF's root link is MuJoCo's world body
            return 0
        name = parents.get(name, "")
    return -1


def urdf_parents(path) -> dict[str, str]:
    """child link -> parent link of a URDF file (empty for any other file)."""
    p = Path(path)
    if p.suffix.lower() != ".urdf":
        return {}
    try:
        root = ET.fromstring(p.read_text())
    except (OSError, ET.ParseError):
        return {}
    out = {}
    for j in root.iter("joint"):
        c, par = j.find("child"), j.find("parent")
        if c is not None and par is not None and c.get("link") and par.get("link"):
            out[c.get("link")] = par.get("link")
    return out


class CollisionModel:
    """The collision geometry of one robot (and a scene), with the pairs that are checked.

    Args:
        robot: a :class:`robots.Robot`.
        spec: the ``mujoco.MjSpec`` holding the robot's collision geoms (``robot.collision_spec()``), or
            None for a robot without any (then nothing is checked: :attr:`active` is False).
        scene: obstacles to add, or None.
        srdf: an SRDF file whose disabled pairs are excluded.
        notes: what building the spec noted (kept in :attr:`notes`).
        exclude_home: exclude the pairs in collision at ``robot.home`` (a user's model without an SRDF).

    Attributes:
        active: the robot has collision geoms: its configurations are checked.
        self_pairs, env_pairs: (k, 2) geom ids of the pairs checked.
        excluded: why pairs of links are not checked: reason -> sorted list of "link-link".
        notes: one sentence each: what the model is made of and what it leaves out.
    """

    def __init__(self, robot, spec: mujoco.MjSpec | None, scene: Scene | None = None, srdf=None,
                 notes=(), exclude_home: bool = False):
        self.robot = robot
        self.scene = scene
        self.srdf = None if srdf is None else str(srdf)
        self.notes = list(notes)
        self.excluded: dict[str, list[str]] = {}
        spec = mujoco.MjSpec() if spec is None else spec.copy()
        if scene is not None:
            add_scene(spec, scene)
        try:
            self.model = spec.compile()
        except Exception as e:
            raise ModelError(f"cannot compile the collision model of {robot.name}: {' '.join(str(e).split())}") from None
        m = self.model
        self.data = mujoco.MjData(m)
        self.qpos_adr = np.asarray(robot.qpos_adr) if m.nq else np.zeros(0, dtype=int)
        if m.nq and m.nq != robot.model.nq:
            raise ModelError(f"the collision model of {robot.name} has {m.nq} joint coordinates, the robot "
                             f"{robot.model.nq}")
        names = [_geom_name(m, g) for g in range(m.ngeom)]
        is_scene = np.array([n.startswith(SCENE_PREFIX) for n in names], dtype=bool)
        collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        robot_geoms = [g for g in range(m.ngeom) if collides[g] and not is_scene[g]]
        self.robot_geoms = np.array(robot_geoms, dtype=int)
        self.scene_geoms = np.array([g for g in range(m.ngeom) if is_scene[g]], dtype=int)
        self.active = bool(robot_geoms)
        excluded_sig = set()
        for s in m.exclude_signature[:m.nexclude]:
            b1, b2 = int(s) >> 16, int(s) & 0xFFFF
            excluded_sig.add((min(b1, b2), max(b1, b2)))
        srdf_pairs = set()
        if srdf is not None:
            parents = urdf_parents(robot.path)
            missing = []
            for a, b in read_srdf(srdf):
                ba, bb = _link_body(m, a, parents), _link_body(m, b, parents)
                if ba < 0 or bb < 0:
                    missing.append(a if ba < 0 else b)
                    continue
                srdf_pairs.add((min(ba, bb), max(ba, bb)))
            if missing:
                uniq = sorted(set(missing))
                self.notes.append(f"SRDF {Path(srdf).name}: {len(uniq)} link(s) not in the model, their pairs "
                                  f"ignored: {', '.join(uniq[:6])}{' ...' if len(uniq) > 6 else ''}")
        pairs, why = [], {}
        for i, g1 in enumerate(robot_geoms):
            for g2 in robot_geoms[i + 1:]:
                b1, b2 = int(m.body_weldid[m.geom_bodyid[g1]]), int(m.body_weldid[m.geom_bodyid[g2]])
                key = (min(b1, b2), max(b1, b2))
                if b1 == b2:
                    continue
                if not (m.geom_contype[g1] & m.geom_conaffinity[g2] or m.geom_contype[g2] & m.geom_conaffinity[g1]):
                    reason = "contype/conaffinity"
                elif _adjacent(m, b1, b2):
                    reason = "adjacent"
                elif key in excluded_sig:
                    reason = "excluded in the model"
                elif key in srdf_pairs:
                    reason = "SRDF"
                else:
                    pairs.append((g1, g2))
                    continue
                why.setdefault(reason, set()).add(key)
        self.self_pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        moving = [g for g in robot_geoms if int(m.body_weldid[m.geom_bodyid[g]]) != 0]
        self.env_pairs = np.array([(g, s) for g in moving for s in self.scene_geoms], dtype=int).reshape(-1, 2)
        if exclude_home and self.active and len(self.self_pairs):
            d = self._distances(robot.home, self.self_pairs, 0.0)
            hit = d < 0
            if np.any(hit):
                for g1, g2 in self.self_pairs[hit]:
                    b1, b2 = int(m.body_weldid[m.geom_bodyid[g1]]), int(m.body_weldid[m.geom_bodyid[g2]])
                    why.setdefault("in collision at home", set()).add((min(b1, b2), max(b1, b2)))
                self.self_pairs = self.self_pairs[~hit]
                pairs_txt = sorted({"-".join(_body_name(m, b) for b in k) for k in why["in collision at home"]})
                self.notes.append(f"{len(pairs_txt)} link pair(s) in collision at home not checked (as MoveIt's setup "
                                  f"assistant does; an SRDF overrides this): {', '.join(pairs_txt[:6])}"
                                  f"{' ...' if len(pairs_txt) > 6 else ''}")
        self.excluded = {r: sorted("-".join(_body_name(m, b) for b in k) for k in v) for r, v in why.items()}
        self.self_pairs.setflags(write=False)
        self.env_pairs.setflags(write=False)
        self._pairs = np.concatenate((self.self_pairs, self.env_pairs)).astype(int)
        self._is_env = np.arange(len(self._pairs)) >= len(self.self_pairs)
        self._rsum = m.geom_rbound[self._pairs[:, 0]] + m.geom_rbound[self._pairs[:, 1]]
        self._p0, self._p1 = self._pairs[:, 0].copy(), self._pairs[:, 1].copy()
        self._pair_list = [(int(a), int(b), bool(e)) for (a, b), e in zip(self._pairs, self._is_env)]
        self._fromto = np.zeros(6)
        self._names = names

    # --- queries ---------------------------------------------------------------------------------

    def copy(self) -> "CollisionModel":
        """The same model with an MjData of its own (a solver's, beside the harness's)."""
        new = object.__new__(CollisionModel)
        new.__dict__.update(self.__dict__)
        new.data = mujoco.MjData(self.model)
        new._fromto = np.zeros(6)
        return new

    def _set(self, q) -> None:
        d = self.data
        d.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, d)

    def _distances(self, q, pairs, distmax: float) -> np.ndarray:
        self._set(q)
        m, d = self.model, self.data
        return np.array([mujoco.mj_geomDistance(m, d, int(a), int(b), distmax, None) for a, b in pairs])

    def _sphere_gaps(self) -> np.ndarray:
        """Per pair, the distance of the bounding spheres (a lower bound of the pair's distance)."""
        x = self.data.geom_xpos
        diff = x[self._p0] - x[self._p1]
        return np.sqrt((diff * diff).sum(axis=1)) - self._rsum

    def collides(self, q) -> bool:
        """Whether q penetrates itself or the scene (cheaper than :meth:`check`: it stops at the first pair)."""
        if not self.active:
            return False
        self._set(q)
        m, d = self.model, self.data
        geom_distance = mujoco.mj_geomDistance
        order = (range(len(self._pair_list)) if len(self._pair_list) < SPHERES_FROM
                 else np.flatnonzero(self._sphere_gaps() < 0.0))
        for k in order:
            a, b, _ = self._pair_list[k]
            if geom_distance(m, d, a, b, 0.0, None) < 0.0:
                return True
        return False

    def check(self, q) -> Contact | None:
        """The :class:`Contact` of q (None for a robot without collision geometry)."""
        if not self.active:
            return None
        self._set(q)
        m, d = self.model, self.data
        geom_distance = mujoco.mj_geomDistance
        pairs, plist = self._pairs, self._pair_list
        best, closest = DISTMAX, -1
        self_hit = env_hit = False
        if len(plist) < SPHERES_FROM:
            order, gaps = range(len(plist)), None
        else:
            gaps = self._sphere_gaps()
            order = np.argsort(gaps, kind="stable").tolist()
        for k in order:
            if gaps is not None and gaps[k] >= best:
                break  # no later pair can come closer
            a, b, is_env = plist[k]
            dist = geom_distance(m, d, a, b, DISTMAX, None)
            if dist < best:
                best, closest = dist, k
            if dist < 0.0:
                if is_env:
                    env_hit = True
                else:
                    self_hit = True
        names = ("", "") if closest < 0 else (self._names[pairs[closest, 0]], self._names[pairs[closest, 1]])
        return Contact(self_hit, env_hit, float(best), float(max(0.0, -best)), names)

    def scene_distance(self, q) -> float:
        """The signed distance of the robot to the scene's nearest obstacle [m] (DISTMAX without a scene)."""
        return self.nearest_obstacle(q)[1]

    def nearest_obstacle(self, q) -> tuple[str, float]:
        """(the name of the scene's obstacle nearest the robot, without ``scene/``; its signed distance [m]);
        ("", DISTMAX) without a scene."""
        if not (self.active and len(self.env_pairs)):
            return "", DISTMAX
        d = self._distances(q, self.env_pairs, DISTMAX)
        k = int(np.argmin(d))
        return self._names[self.env_pairs[k, 1]].removeprefix(SCENE_PREFIX), float(d[k])

    def constraints(self, q, detect: float, margin: float):
        """Linearised distance constraints of the pairs nearer than ``detect`` [m] at q, for a velocity QP.

        Returns (A (k, dof), d (k,)): for each such pair with signed distance d_i and unit normal n_i from
        its first geom's witness point to its second's, the row A_i = n_i^T (J_2 - J_1) of the witness
        points' Jacobians, so that d_i + A_i dq is the distance after a joint step dq to first order. A QP
        keeps d_i + A_i dq >= margin (or, in collision, A_i dq >= 0: never deeper).
        """
        dof = len(self.qpos_adr)
        if not self.active:
            return np.zeros((0, dof)), np.zeros(0)
        self._set(q)
        m, d = self.model, self.data
        mujoco.mj_comPos(m, d)
        rows, dists = [], []
        fromto = self._fromto
        jac1 = np.zeros((3, m.nv))
        jac2 = np.zeros((3, m.nv))
        dadr = np.asarray(self.robot.dof_adr)
        for pairs in (self.self_pairs, self.env_pairs):
            for a, b in pairs:
                dist = mujoco.mj_geomDistance(m, d, int(a), int(b), detect, fromto)
                if dist >= detect:
                    continue
                n = fromto[3:] - fromto[:3]
                ln = float(np.linalg.norm(n))
                if ln < 1e-12:  # touching or deep: the geoms' centres give the direction
                    n = d.geom_xpos[b] - d.geom_xpos[a]
                    ln = float(np.linalg.norm(n)) or 1.0
                n = n / ln
                if dist < 0:  # the witness segment points from geom 2 into geom 1 when they penetrate
                    n = -n
                mujoco.mj_jac(m, d, jac1, None, fromto[:3], int(m.geom_bodyid[a]))
                mujoco.mj_jac(m, d, jac2, None, fromto[3:], int(m.geom_bodyid[b]))
                rows.append(n @ (jac2 - jac1)[:, dadr])
                dists.append(dist)
        if not rows:
            return np.zeros((0, dof)), np.zeros(0)
        return np.array(rows), np.array(dists)

    def pair_names(self) -> list[tuple[str, str]]:
        """The checked pairs by geom (or link) name: self pairs, then environment pairs."""
        return [(self._names[a], self._names[b]) for a, b in np.concatenate((self.self_pairs, self.env_pairs))]

    def summary(self) -> dict:
        """What run.json records of the model."""
        m = self.model
        return {"geoms": int(len(self.robot_geoms)), "self_pairs": int(len(self.self_pairs)),
                "env_pairs": int(len(self.env_pairs)), "srdf": self.srdf,
                "excluded": {k: v for k, v in self.excluded.items() if k != "contype/conaffinity"},
                "links": sorted({_body_name(m, int(m.body_weldid[m.geom_bodyid[g]])) for g in self.robot_geoms}),
                "notes": list(self.notes)}


def sample_pairs(robot, n: int = SAMPLES, seed: int = 0, always: float = 0.98) -> dict[str, list[tuple[str, str]]]:
    """The link pairs of a robot's collision model that never meet, or almost always do, over ``n``
    configurations drawn uniformly inside the limits, as MoveIt's setup assistant finds an SRDF's
    disabled collisions ("Never", "Always"); "checked" are the others. Pairs by body name.

    The built-in arms' ``<contact><exclude>`` elements were written from this with its defaults (the
    adjacent links are left out already).
    """
    cm = CollisionModel(robot, robot.collision_spec()[0])
    m = cm.model
    rng = np.random.default_rng(seed)
    links = {}
    for g1, g2 in cm.self_pairs:
        b1, b2 = int(m.body_weldid[m.geom_bodyid[g1]]), int(m.body_weldid[m.geom_bodyid[g2]])
        links.setdefault((min(b1, b2), max(b1, b2)), []).append((g1, g2))
    hits = {k: 0 for k in links}
    for _ in range(n):
        cm._set(robot.random_q(rng))
        for k, gp in links.items():
            if any(mujoco.mj_geomDistance(m, cm.data, int(a), int(b), 0.0, None) < 0 for a, b in gp):
                hits[k] += 1
    name = lambda k: (_body_name(m, k[0]), _body_name(m, k[1]))  # noqa: E731
    return {"never": sorted(name(k) for k, h in hits.items() if h == 0),
            "always": sorted(name(k) for k, h in hits.items() if h >= always * n),
            "checked": sorted(name(k) for k, h in hits.items() if 0 < h < always * n)}


def fit_capsule(points, axis=None, percentile: float = 100.0) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule (end a (3,), end b (3,), radius r [m]) around ``points`` (k, 3): its axis the points'
    principal direction (or ``axis``), through the middle of their extent across it; r the ``percentile``
    of their distances from the axis (100: every point inside); the ends where the hemispherical caps
    reach the farthest points along the axis, so with percentile 100 every point lies inside.
    """
    P = np.asarray(points, dtype=float)
    c = P.mean(axis=0)
    if axis is None:
        _, _, vt = np.linalg.svd(P - c, full_matrices=False)
        axis = vt[0]
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    X = P - c
    perp = X - np.outer(X @ a, a)
    c = c + 0.5 * (perp.max(axis=0) + perp.min(axis=0))
    X = P - c
    t = X @ a
    rho = np.linalg.norm(X - np.outer(t, a), axis=1)
    r = float(np.percentile(rho, percentile))
    h = np.sqrt(np.maximum(r * r - np.minimum(rho, r) ** 2, 0.0))
    t1, t0 = float(np.max(t - h)), float(np.min(t + h))
    if t0 > t1:
        t0 = t1 = 0.5 * (t0 + t1)
    return c + t0 * a, c + t1 * a, r


def capsule_contains(a, b, r, points) -> np.ndarray:
    """(k,) whether each point lies inside the capsule of ends a, b and radius r."""
    a, b, P = np.asarray(a, float), np.asarray(b, float), np.asarray(points, float)
    ab = b - a
    L2 = float(ab @ ab)
    t = np.clip(((P - a) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(P))
    return np.linalg.norm(P - (a + np.outer(t, ab)), axis=1) <= r * (1 + 1e-12) + 1e-15
