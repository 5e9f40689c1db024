"""lm-fast on robots with joints that do not move the end effector: gripper fingers after the site's
body and a joint on a side branch have zero Jacobian columns. The kernels must give the same answer
in every process, compiled or interpreted, from a cold numba compile or from its cache."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from unittest import mock

import numpy as np
import pytest

import robots
import solvers
from solvers import fast

ROOT = Path(__file__).resolve().parents[1]
N = 20
TOL_POS, TOL_ROT = 1e-4, 1e-3  # the solver's defaults, as is the iteration budget

# A Panda-like 7-DoF arm (Franka's DH parameters) with three joints that never move site "ee":
# a slide on a side branch from link3 (so a zero column sits between the arm's columns) and two
# prismatic fingers in bodies below the hand, after the end effector.
FINGERED_ARM = """<mujoco model="fingered">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <default>
    <joint type="hinge" axis="0 0 1"/>
    <geom type="capsule" size="0.04" contype="0" conaffinity="0" mass="0.1"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0.333">
      <joint name="joint1" range="-2.8973 2.8973"/>
      <geom fromto="0 0 -0.13 0 0 0"/>
      <body name="link2" euler="-1.5707963267948966 0 0">
        <joint name="joint2" range="-1.7628 1.7628"/>
        <geom fromto="0 0 0 0 -0.316 0"/>
        <body name="link3" pos="0 -0.316 0" euler="1.5707963267948966 0 0">
          <joint name="joint3" range="-2.8973 2.8973"/>
          <geom fromto="0 0 0 0.0825 0 0"/>
          <body name="cable">
            <joint name="cable" type="slide" axis="1 0 0" range="0 0.05"/>
            <geom type="sphere" size="0.02"/>
          </body>
          <body name="link4" pos="0.0825 0 0" euler="1.5707963267948966 0 0">
            <joint name="joint4" range="-3.0718 -0.0698"/>
            <geom fromto="0 0 0 -0.0825 0.384 0"/>
            <body name="link5" pos="-0.0825 0.384 0" euler="-1.5707963267948966 0 0">
              <joint name="joint5" range="-2.8973 2.8973"/>
              <geom fromto="0 0 -0.2 0 0 0"/>
              <body name="link6" euler="1.5707963267948966 0 0">
                <joint name="joint6" range="-0.0175 3.7525"/>
                <geom fromto="0 0 0 0.088 0 0"/>
                <body name="hand" pos="0.088 0 0" euler="1.5707963267948966 0 0">
                  <joint name="joint7" range="-2.8973 2.8973"/>
                  <geom fromto="0 0 0 0 0 0.107"/>
                  <site name="ee" pos="0 0 0.107"/>
                  <body name="finger_left" pos="0 0 0.1654">
                    <joint name="finger_left" type="slide" axis="0 1 0" range="0 0.04"/>
                    <geom type="box" size="0.01 0.01 0.02"/>
                  </body>
                  <body name="finger_right" pos="0 0 0.1654">
                    <joint name="finger_right" type="slide" axis="0 -1 0" range="0 0.04"/>
                    <geom type="box" size="0.01 0.01 0.02"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="home" qpos="0 -0.785398 0 0.02 -2.356194 0 1.570796 0.785398 0.02 0.02"/>
  </keyframe>
</mujoco>
"""
ZERO_COLUMNS = (3, 8, 9)  # qpos order: cable after joint3, the fingers after joint7

# In a fresh process: load each (path or built-in name, ee_site) of argv[1] (JSON), solve N seeded
# targets from home with the default budget, and print per robot the statuses, iterations and q as hex
# floats (bit for bit), and the compiled kernels' numba cache hits and misses (the LM kernel's and the
# closed form's that starts it on the built-in arms).
SOLVE_SCRIPT = r"""
import json, sys
import numpy as np
import robots, solvers
from solvers import analytic_common, fast
out = []
for path, ee in json.loads(sys.argv[1]):
    robot = robots.load(path, ee_site=ee)
    kin = robot.kinematics()
    rng = np.random.default_rng(7)
    targets = [robots.Pose(*kin.fk(q)) for q in robot.random_q(rng, %(n)d)]
    solver = solvers.make("lm-fast")
    res = [solver.solve(kin, t, robot.home, seed=i) for i, t in enumerate(targets)]
    out.append({"status": [r.status for r in res], "iterations": [r.iterations for r in res],
                "q": [[float(x).hex() for x in r.q] for r in res]})
K = fast.kernels()
AK = analytic_common.kernels()
hits = misses = 0
if not K.PURE:
    for fn in (K.solve_single, AK.nearest):
        hits += sum(fn.stats.cache_hits.values())
        misses += sum(fn.stats.cache_misses.values())
print(json.dumps({"compiled": not K.PURE, "hits": hits, "misses": misses, "robots": out}))
""" % {"n": N}


def _strip_meshes(urdf: str) -> str:
    """The URDF without its <visual> and <collision> elements (MuJoCo cannot resolve package:// meshes)."""
    return re.sub(r"<(visual|collision)\b.*?</\1>", "", urdf, flags=re.S)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """[(path, ee_site)]: the fingered MJCF, and pybullet_data's panda with its fingers when installed."""
    d = tmp_path_factory.mktemp("fingered")
    arm = d / "fingered.xml"
    arm.write_text(FINGERED_ARM)
    out = [(str(arm), "ee")]
    try:
        import pybullet_data
    except ImportError:
        return out
    src = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    if src.is_file():
        panda = d / "panda_fingers.urdf"
        panda.write_text(_strip_meshes(src.read_text()))
        out.append((str(panda), "panda_hand"))
    return out


# the arms whose solves start at the closed form's nearest solution
CLOSED_FORM_ARMS = [("ur5e", "ee"), ("panda", "ee"), ("iiwa7", "ee")]


@pytest.fixture(scope="module")
def solve_models(models):
    return models + CLOSED_FORM_ARMS


def run_solves(models, **env) -> dict:
    e = dict(os.environ, PYTHONPATH=str(ROOT), **env)
    out = subprocess.run([sys.executable, "-c", SOLVE_SCRIPT, json.dumps(models)], env=e,
                         capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "RuntimeWarning" not in out.stderr, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def assert_all_converged(result, models):
    assert len(result["robots"]) == len(models)
    for (path, _), r in zip(models, result["robots"]):
        assert r["status"] == ["converged"] * N, (path, r["status"])


def _unlocked(path, ee="ee"):
    """The robot with every joint of the file kept: robots.load locks joints off the base-to-site chain,
    which would hide the zero Jacobian columns these tests are about."""
    with mock.patch("robots.loading._lock_off_chain", lambda *a, **k: {}):
        return robots.load(path, ee_site=ee)


def test_the_loader_locks_the_joints_off_the_chain(models):
    """robots.load itself keeps such joints out of the solvers' way: the fingered arm loads with 7 joints."""
    robot = robots.load(models[0][0])
    assert robot.dof == 7 and len(robot.locked) == 3 and robot.notes


def test_fingered_arm_has_zero_jacobian_columns(models):
    """The test robot is what it claims: 10 joints, and joints 3, 8, 9 never move the site (MuJoCo)."""
    robot = _unlocked(models[0][0])
    kin = robot.kinematics()
    assert robot.dof == 10 and robot.task_rows == (0, 1, 2, 3, 4, 5)
    for q in robot.random_q(np.random.default_rng(0), 5):
        J = kin.jacobian(q)
        assert np.all(J[:, list(ZERO_COLUMNS)] == 0.0)
        assert np.all(np.abs(J[:, [0, 1, 2, 4, 5, 6, 7]]).sum(axis=0) > 0.0)


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_kernel_jacobian_zeroes_columns_of_joints_off_the_chain(models, backend):
    """fk_jac writes every column, whatever the buffer held: off-chain joints get exact zeros, the rest
    equal robots.Chain."""
    robot = _unlocked(models[0][0])
    kin = robot.kinematics()
    K = fast.kernels(backend)
    pk = fast.packed_for(kin)
    chain = robot.chain()
    Q = robot.random_q(np.random.default_rng(2), 8)
    J_ref = chain.jacobian_batch(Q)
    P, RS = np.empty((8, 3)), np.empty((8, 3, 3))
    JS = np.full((8, 6, robot.dof), np.nan)
    K.fk_jac_many(pk.MF, pk.MI, Q, P, RS, JS)
    assert np.all(JS[:, :, list(ZERO_COLUMNS)] == 0.0)
    assert np.abs(JS - J_ref).max() <= 1e-12


def test_compiled_and_interpreted_agree_in_process(models):
    """Compiled and interpreted kernels solve the same targets alike: same status and iterations, q to 1e-9,
    and the joints that do not move the site keep their start values; a compiled batch equals its single
    solves bit for bit."""
    compiled = solvers.make("lm-fast")
    interp = solvers.make("lm-fast", backend="python")
    for path, ee in models:
        robot = _unlocked(path, ee)
        kin = robot.kinematics()
        rng = np.random.default_rng(7)
        targets = [robots.Pose(*kin.fk(q)) for q in robot.random_q(rng, 5)]
        for i, t in enumerate(targets):
            a = compiled.solve(kin, t, robot.home, seed=i)
            b = interp.solve(kin, t, robot.home, seed=i)
            assert a.success and b.success, (path, a.status, b.status)
            assert (a.status, a.iterations, a.restarts) == (b.status, b.iterations, b.restarts)
            assert np.abs(a.q - b.q).max() <= 1e-9
            if a.restarts == 0:
                off = [j for j in range(robot.dof) if not np.any(kin.jacobian(a.q)[:, j])]
                assert off and np.array_equal(a.q[off], robot.home[off])
        batch = compiled.solve_batch(kin, targets, np.tile(robot.home, (len(targets), 1)), seed=0)
        singles = [compiled.solve(kin, t, robot.home, seed=i) for i, t in enumerate(targets)]
        assert np.array_equal(batch.q, np.array([r.q for r in singles]))


def test_compiled_solves_are_identical_across_processes(solve_models):
    """Two fresh processes with the compiled kernels: every target converges, with identical q bit for bit."""
    first = run_solves(solve_models)
    second = run_solves(solve_models)
    assert first["compiled"] and second["compiled"]
    assert_all_converged(first, solve_models)
    assert first["robots"] == second["robots"]


def test_interpreted_fallback_is_identical_across_processes_and_solves(solve_models):
    """IKBENCH_NO_NUMBA=1 in two fresh processes: 20 of 20 converge at the default tolerances and budget,
    without overflow warnings, with identical q bit for bit, and the same statuses and iterations as the
    compiled kernels."""
    first = run_solves(solve_models, IKBENCH_NO_NUMBA="1")
    second = run_solves(solve_models, IKBENCH_NO_NUMBA="1")
    assert not first["compiled"] and not second["compiled"]
    assert_all_converged(first, solve_models)
    assert first["robots"] == second["robots"]
    compiled = run_solves(solve_models)
    for a, b in zip(compiled["robots"], first["robots"]):
        assert (a["status"], a["iterations"]) == (b["status"], b["iterations"])
        qa = np.array([[float.fromhex(x) for x in q] for q in a["q"]])
        qb = np.array([[float.fromhex(x) for x in q] for q in b["q"]])
        assert np.abs(qa - qb).max() <= 1e-9


@pytest.mark.slow
def test_cold_numba_compile_gives_the_same_answers_as_the_cache(solve_models, tmp_path):
    """With NUMBA_CACHE_DIR at an empty directory the first process compiles the kernels (cache misses,
    no hits), the second loads them from that cache; both give the answers of the usual cache bit for bit."""
    cache = tmp_path / "numba_cache"
    cache.mkdir()
    cold = run_solves(solve_models, NUMBA_CACHE_DIR=str(cache))
    warm = run_solves(solve_models, NUMBA_CACHE_DIR=str(cache))
    usual = run_solves(solve_models)
    assert cold["compiled"] and cold["misses"] > 0 and cold["hits"] == 0
    assert warm["hits"] > 0 and warm["misses"] == 0
    assert_all_converged(cold, solve_models)
    assert cold["robots"] == warm["robots"] == usual["robots"]
