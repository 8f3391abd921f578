"""The goal-reaching envs: Gymnasium conformance, determinism, noise, radius, bounds, batches."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from coe_base.errors import ConfigError
from envs.continuous_grid import ContinuousGridBatch, ContinuousGridEnv
from envs.point_mass import PointMassGridBatch, PointMassGridEnv

GRID, MJ = envs.ENV_IDS


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_check_env(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 50


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_same_seed_same_actions_same_transitions(env_id):
    def rollout(seed):
        env = gym.make(env_id)
        acts = np.random.default_rng(1).uniform(-1, 1, size=(120, 2))
        out = [env.reset(seed=seed)[0]["observation"]]
        for a in acts:
            obs, r, term, trunc, _ = env.step(a)
            out.append(np.r_[obs["observation"], obs["desired_goal"], r, term, trunc])
            if term or trunc:
                out.append(env.reset()[0]["observation"])
        return np.concatenate(out)

    assert np.array_equal(rollout(3), rollout(3))
    assert not np.array_equal(rollout(3), rollout(4))


def test_grid_noise_sigma_is_0_1():
    env = ContinuousGridEnv()
    env.reset(seed=0, options={"start": (0, 0), "goal": (19, 19)})
    steps = []
    for _ in range(4000):
        before = env.position.copy()
        env.step(np.zeros(2))
        steps.append(env.position - before)
        if np.abs(env.position).max() > 15:
            env.reset(options={"start": (0, 0), "goal": (19, 19)})
    steps = np.array(steps)
    assert abs(steps.std() - 0.1) < 0.005
    assert abs(steps.mean()) < 0.005


def test_point_mass_noise_is_added_before_the_action_is_applied():
    env = PointMassGridEnv()
    env.reset(seed=0)
    targets = []
    for _ in range(3000):
        env.step(np.zeros(2))
        targets.append(env._ctrl / 10.0)  # target velocity / SPEED = action + noise
    assert abs(np.std(targets) - 0.1) < 0.005


def test_point_mass_moves_one_unit_per_step_with_inertia():
    env = PointMassGridEnv(noise_std=0.0)
    env.reset(seed=0, options={"start": (0.0, 0.0), "goal": (15.0, 15.0)})
    xs = [0.0]
    for _ in range(5):
        obs, *_ = env.step(np.array([1.0, 0.0]))
        xs.append(obs["observation"][0])
    dx = np.diff(xs)
    assert 0.6 < dx[0] < 0.95  # starts from rest
    np.testing.assert_allclose(dx[2:], 1.0, atol=0.01)
    assert obs["observation"][2] == pytest.approx(10.0, rel=0.01)  # vx in units/s


@pytest.mark.parametrize("cls", [ContinuousGridEnv, PointMassGridEnv])
def test_goal_radius_is_0_5_and_success_terminates(cls):
    env = cls(noise_std=0.0)
    env.reset(seed=0, options={"start": (0.0, 0.0), "goal": (0.0, 0.0)})
    assert env.compute_reward(np.array([0.49, 0.0]), np.zeros(2), {}) == 1.0
    assert env.compute_reward(np.array([0.5, 0.0]), np.zeros(2), {}) == 0.0
    batch = env.compute_reward(np.array([[0.1, 0.0], [3.0, 0.0]]), np.zeros((2, 2)), {})
    assert list(batch) == [1.0, 0.0]
    env.reset(options={"start": (0.0, 0.0), "goal": (2.0, 0.0)})
    done, t = False, 0
    while not done and t < 10:
        obs, r, done, trunc, info = env.step(np.array([0.5, 0.0]))
        t += 1
    assert done and r == 1.0 and info["success"]
    assert np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]) < 0.5


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_bounds_hold_and_reset_samples_the_square(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    obs, _ = env.reset(options={"start": (19.5, -19.5), "goal": (0.0, 0.0)})
    for _ in range(30):
        obs, *_ = env.step(np.array([1.0, -1.0]))
    pos = obs["achieved_goal"]
    assert np.all(np.abs(pos) <= (20.0 if env_id == GRID else 20.5))  # MuJoCo: soft contact margin
    assert pos[0] > 19.5 and pos[1] < -19.5  # pressed into the corner, not through it
    obs, _ = env.reset(options={"start": (0.0, 0.0), "goal": (5.0, 5.0)})
    for _ in range(60):
        obs, *_ = env.step(np.array([1.0, 0.0]))
    assert 19.5 < obs["achieved_goal"][0] <= 20.0  # at rest against the wall
    starts, goals = [], []
    for _ in range(300):
        o, _ = env.reset()
        starts.append(o["achieved_goal"])
        goals.append(o["desired_goal"])
    starts, goals = np.array(starts), np.array(goals)
    assert np.all(np.abs(starts) <= 20) and np.all(np.abs(goals) <= 20)
    assert starts.min() < -18 and starts.max() > 18
    assert np.all(np.linalg.norm(starts - goals, axis=1) >= 0.5)


@pytest.mark.parametrize("cls", [ContinuousGridEnv, PointMassGridEnv])
@pytest.mark.parametrize("options, words", [
    ({"start": (25.0, 0.0)}, "inside"), ({"goal": (0.0,)}, "pair"), ({"goal": "ab"}, "pair"),
    ({"begin": (0, 0)}, "unknown reset option"),
])
def test_bad_reset_options(cls, options, words):
    with pytest.raises(ConfigError, match=words):
        cls().reset(seed=0, options=options)


@pytest.mark.parametrize("single_cls, batch_cls", [(ContinuousGridEnv, ContinuousGridBatch),
                                                   (PointMassGridEnv, PointMassGridBatch)])
def test_batch_slot_i_equals_a_single_env_seeded_s_plus_i(single_cls, batch_cls):
    n, seed, steps = 3, 10, 150  # > 64 steps: crosses a noise chunk, and several autoresets
    acts = np.random.default_rng(0).uniform(-1, 1, size=(steps, n, 2))
    batch = batch_cls(n)
    obs_b = [batch.reset(seed=seed)]
    rew_b, done_b, final_b = [], [], []
    for a in acts:
        o, r, te, tr, info = batch.step(a)
        obs_b.append(o)
        rew_b.append(r)
        done_b.append(te | tr)
        final_b.append(info["final_observation"]["observation"])
    for i in range(n):
        env = gym.wrappers.TimeLimit(single_cls(), 50)
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_allclose(o["observation"], obs_b[0]["observation"][i], rtol=0, atol=1e-12)
        for t, a in enumerate(acts[:, i]):
            o, r, te, tr, _ = env.step(a)
            np.testing.assert_allclose(o["observation"], final_b[t][i], rtol=0, atol=1e-9)
            assert r == rew_b[t][i] and (te or tr) == done_b[t][i]
            if te or tr:
                o, _ = env.reset()
            np.testing.assert_allclose(o["desired_goal"], obs_b[t + 1]["desired_goal"][i], atol=1e-12)
    assert np.concatenate(done_b).any()


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_rendered_frame_is_a_non_constant_rgb_image(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.unwrapped.set_subgoal((5.0, 5.0))
    for _ in range(3):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 1.0
    env.unwrapped.set_subgoal(None)
    assert not np.array_equal(env.render(), frame)
    env.close()


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_no_render_mode_renders_nothing(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    assert env.unwrapped.render() is None


def test_importing_coe_mj_registers_the_envs():
    import subprocess
    import sys

    code = "import coe_mj, gymnasium as gym; gym.make('coe_mj/PointMassGrid-v0'); print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
