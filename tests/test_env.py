"""The reach task: Gymnasium contract, both modes, rendering, and solvers driving it."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import harness  # noqa: E402
import robots  # noqa: E402
import solvers  # noqa: E402
from harness.task.env import CONTROL_DT, ReachEnv  # noqa: E402
from robots.errors import InputError, UnknownNameError  # noqa: E402


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
@pytest.mark.parametrize("robot", robots.names())
def test_check_env_passes_for_every_robot_and_mode(robot, mode):
    """gymnasium's env checker passes, with no warning, for every robot in both modes."""
    env = gymnasium.make("ikbench/Reach-v0", robot=robot, mode=mode)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_observation_layout_and_action_bounds():
    """The flat observation holds q, ee pose, target pose and errors; actions are bounded by velocity x dt."""
    env = ReachEnv("panda")
    obs, info = env.reset(seed=0)
    dof = 7
    assert obs.shape == (dof + 3 + 4 + 3 + 4 + 2,)
    np.testing.assert_array_equal(obs[:dof], env.q)
    p, R = env.kin.fk(env.q)
    np.testing.assert_allclose(obs[dof:dof + 3], p)
    np.testing.assert_allclose(obs[dof + 7:dof + 10], env.target.p)
    assert obs[-2] == pytest.approx(np.linalg.norm(env.target.p - p))
    assert obs[-2] == info["pos_err"] and obs[-1] == info["rot_err"]
    np.testing.assert_allclose(env.action_space.high, env.robot.velocity_limits * CONTROL_DT)


def test_reset_draws_the_suite_trial_of_its_seed():
    """reset(seed) is reproducible, and different seeds give different targets."""
    env = ReachEnv("ur5e", suite="near-singular")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_kinematic_step_integrates_the_joint_step_exactly_and_rewards_minus_the_error():
    """Kinematic mode: q <- q + dq; reward = -(pos_err + w rot_err); info carries the diagnostics."""
    env = ReachEnv("iiwa7", rot_weight=0.1)
    env.reset(seed=1)
    q = env.q.copy()
    dq = 0.5 * env.action_space.high * np.sign(np.arange(7) - 3.0)
    obs, reward, term, trunc, info = env.step(dq)
    np.testing.assert_allclose(env.q, np.clip(q + dq, env._lo, env._hi), atol=1e-15)
    assert reward == pytest.approx(-(info["pos_err"] + 0.1 * info["rot_err"]))
    J = env.kin.jacobian(env.q)
    assert info["manipulability"] == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)))
    assert info["sigma_min"] == pytest.approx(np.linalg.svd(J, compute_uv=False)[-1])
    assert info["limit_margin"] == pytest.approx(np.min(np.minimum(env.q - env._lo, env._hi - env.q)))


def test_episode_terminates_inside_the_tolerance_and_truncates_at_max_steps():
    """A target at the current pose terminates at once; an unreachable one truncates at max_steps."""
    env = ReachEnv("planar2", max_steps=7)
    env.reset(seed=0)
    p, R = env.kin.fk(env.q)
    env.reset(seed=0, options={"target": robots.Pose(p, R), "q0": env.q.copy()})
    _, _, term, trunc, info = env.step(np.zeros(2))
    assert term and not trunc and info["success"]
    env = ReachEnv("planar2", suite="unreachable", max_steps=7)
    env.reset(seed=0)
    for k in range(7):
        _, _, term, trunc, _ = env.step(env.action_space.high)
        assert not term
    assert trunc


def test_dynamic_mode_dls_reaches_reachable_targets_on_panda_within_max_steps():
    """In dynamic mode (mj_step, gravity, position actuators), dls drives the simulated panda onto the target."""
    env = gymnasium.make("ikbench/Reach-v0", robot="panda", mode="dynamic", start="home", max_steps=400)
    results = [harness.run_episode(env, solvers.make("dls"), seed=s) for s in range(4)]
    assert sum(r["success"] for r in results) >= 3, results
    for r in results:
        if r["success"]:
            assert r["steps"] < 400
            assert r["sim_time"] == pytest.approx(r["steps"] * CONTROL_DT)


def test_dynamic_mode_is_physically_simulated_not_integrated():
    """Dynamic mode lags the command (inertia, actuator dynamics); kinematic mode follows it exactly."""
    dq = None
    q_after = {}
    for mode in ("kinematic", "dynamic"):
        env = ReachEnv("ur5e", mode=mode, start="home")
        env.reset(seed=0)
        q0 = env.q.copy()
        dq = env.action_space.high.copy()
        env.step(dq)
        q_after[mode] = env.q - q0
    np.testing.assert_allclose(q_after["kinematic"], dq)
    assert not np.allclose(q_after["dynamic"], dq, atol=1e-4)
    assert np.all(np.sign(q_after["dynamic"]) == np.sign(dq))


class _TargetOnly:
    """An iterative solver seen through solve() only (no step): run_episode solves each period from the
    measured q and drives toward its answer."""

    def __init__(self):
        self.inner = solvers.make("dls")
        self.calls = 0

    def solve(self, kin, target, q0, tol_pos=1e-4, tol_rot=1e-3):
        self.calls += 1
        return self.inner.solve(kin, target, q0, tol_pos, tol_rot, max_iters=500)


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_run_episode_drives_to_the_joint_target_of_a_non_differential_solver(mode):
    """A solver without step solves once per control period, warm-started at the measured q; the
    command, rate-limited by the velocity limits, takes the arm to the target."""
    env = ReachEnv("planar2", mode=mode, start="home")
    s = _TargetOnly()
    out = harness.run_episode(env, s, seed=2)
    assert out["success"], out
    assert s.calls == out["steps"] > 1


def test_run_episode_tracks_every_frame_of_a_trajectory():
    """In the trajectory suite the target advances frame by frame; success means the last frame was reached."""
    env = ReachEnv("planar3", suite="trajectory", max_steps=2000, start="home")
    out = harness.run_episode(env, solvers.make("dls"), seed=0)
    assert out["success"], out
    assert out["frames"] == len(env.targets) == 31


def test_make_vec_sync_steps_several_envs():
    """gymnasium.make_vec with the sync vectorizer resets and steps a batch of reach envs."""
    envs = gymnasium.make_vec("ikbench/Reach-v0", num_envs=3, vectorization_mode="sync", robot="panda")
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3, 7 + 16)
    assert len({tuple(o) for o in obs}) == 3  # each env its own trial
    obs, rew, term, trunc, info = envs.step(np.zeros((3, 7)))
    assert rew.shape == (3,) and np.all(rew < 0)
    envs.close()


def test_rgb_array_render_draws_the_arm_and_the_target():
    """render() returns an RGB image with the green target sphere; moving the target moves its pixels."""
    env = ReachEnv("planar2", render_mode="rgb_array", width=320, height=240)
    env.reset(seed=0)

    def green(img):
        return (img[..., 1].astype(int) - img[..., 0] > 60) & (img[..., 1].astype(int) - img[..., 2] > 60)

    img = env.render()
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    assert img.max() > 50  # the arm is drawn
    g1 = green(img)
    assert g1.sum() > 5
    p, R = env.kin.fk(env.q)
    env.reset(seed=0, options={"target": robots.Pose(-np.asarray(env.target.p), R)})
    g2 = green(env.render())
    assert g2.sum() > 5
    c1 = np.argwhere(g1).mean(axis=0)
    c2 = np.argwhere(g2).mean(axis=0)
    assert np.linalg.norm(c1 - c2) > 10  # [px]
    env.close()


def test_bad_env_arguments_raise_project_errors():
    """Unknown mode, suite or robot, and bad tolerances, raise with the valid choices."""
    with pytest.raises(UnknownNameError) as e:
        ReachEnv("panda", mode="dynamik")
    assert str(e.value) == "unknown mode 'dynamik'; known: dynamic, kinematic; did you mean 'dynamic'?"
    with pytest.raises(UnknownNameError):
        ReachEnv("panda", suite="nope")
    with pytest.raises(InputError) as e:
        ReachEnv("panda", tol_pos=float("nan"))
    assert str(e.value) == "tol_pos must be a positive finite number, got nan"
    with pytest.raises(InputError) as e:
        ReachEnv("panda", max_steps=0)
    assert str(e.value) == "max_steps must be a positive integer, got 0"


def test_readme_gymnasium_example_runs(capsys):
    """The README's Gymnasium example runs as written and tracks its path."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = text.split("The environment by itself:", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "'success': True" in out


def test_gymnasium_timelimit_truncates_at_the_registered_horizon():
    """Registered with max_episode_steps: make() wraps the env in TimeLimit, which truncates an
    unreachable episode at that step even when the env itself would not (max_steps=None)."""
    env = gymnasium.make("ikbench/Reach-v0", robot="planar2", suite="unreachable", max_steps=None,
                         max_episode_steps=5)
    assert env.spec.max_episode_steps == 5
    assert gymnasium.make("ikbench/Reach-v0").spec.max_episode_steps == 400
    env.reset(seed=0)
    for k in range(1, 6):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
        assert not terminated and truncated == (k == 5)


@pytest.mark.parametrize("action,message", [
    ([np.inf, 0.0], "action must be finite, got [inf, 0.0]"),
    ([-np.inf, 0.0], "action must be finite, got [-inf, 0.0]"),
    ([np.nan, 0.0], "action must be finite, got [nan, 0.0]"),
    ([1j, 0.0], "action must be 2 real numbers, got complex128 values"),
    (["a", "b"], "action must be 2 real numbers, got <U1 values"),
    ([0.0, 0.0, 0.0], "action must be 2 numbers (one per joint), got shape (3,)"),
])
def test_a_step_that_is_not_real_finite_numbers_is_refused_and_changes_nothing(action, message):
    """An infinite step is refused as NaN is (not clipped silently into the box), and so are complex numbers,
    text and the wrong number of joints; the arm stays where it was."""
    env = ReachEnv("planar2", mode="kinematic")
    env.reset(seed=0)
    q = env.q.copy()
    with pytest.raises(InputError) as e:
        env.step(np.array(action))
    assert str(e.value).startswith(message), str(e.value)
    np.testing.assert_array_equal(env.q, q)


def test_reset_options_are_checked():
    """A non-dict, an unknown key and values of the wrong type are InputErrors naming what is valid."""
    env = ReachEnv("planar2")
    for options, message in ((5, "reset options must be a dict (keys: trial, index, target, q0), got 5"),
                             ({"q_0": [0, 0]}, "unknown reset option 'q_0'; known: index, q0, target, trial; did "
                                               "you mean 'q0'?"),
                             ({"index": -1}, "reset option index must be an integer >= 0, got -1"),
                             ({"index": "2"}, "reset option index must be an integer >= 0, got '2'"),
                             ({"target": (0, 0, 0)}, "reset option target must be a robots.Pose, got (0, 0, 0)"),
                             ({"trial": 3}, "reset option trial must be a harness.task.suites.Trial, got 3"),
                             ({"q0": "ab"}, "reset option q0 must be numbers (one per joint), got 'ab'")):
        with pytest.raises(InputError) as e:
            env.reset(seed=0, options=options)
        assert str(e.value) == message
    env.reset(seed=0, options={"index": 1, "q0": [0.1, 0.2]})
    np.testing.assert_allclose(env.q, [0.1, 0.2])


def test_sim_time_counts_control_periods_in_kinematic_mode_too():
    """Each step stands for one control period in either mode: sim_time = steps x CONTROL_DT."""
    env = ReachEnv("planar2", mode="kinematic")
    env.reset(seed=0)
    for k in range(1, 6):
        _, _, _, _, info = env.step(np.zeros(2))
        assert env.sim_time == pytest.approx(k * CONTROL_DT) and info["sim_time"] == pytest.approx(k * CONTROL_DT)


@pytest.mark.slow
def test_making_and_closing_envs_does_not_grow_memory():
    """make, reset, close 300 times after a warm-up: the resident memory stays flat (a robot the env loaded is
    freed with it, not kept in a reference cycle holding MuJoCo's buffers until a late garbage collection)."""
    def rss_mib() -> float:
        return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

    def cycle(i):
        env = gymnasium.make("ikbench/Reach-v0", robot="panda")
        env.reset(seed=i)
        env.close()

    for i in range(60):
        cycle(i)
    before = rss_mib()
    for i in range(300):
        cycle(i)
    assert rss_mib() - before < 4.0, (before, rss_mib())
