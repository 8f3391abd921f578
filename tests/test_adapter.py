"""The shared state-goal adapter on the families whose state starts with the goal (the grids, PointMaze);
the robot families have their own tests (tests/test_robots.py)."""

import numpy as np
import pytest
import torch

from coe_base.errors import ConfigError
from envs.adapter import SUPPORTED_IDS, make_adapter
from envs.robots import ROBOT_IDS

GOAL_IS_STATE = [i for i in SUPPORTED_IDS if i not in ROBOT_IDS]


@pytest.fixture(scope="module", params=GOAL_IS_STATE)
def adapter_env(request):
    adapter = make_adapter(request.param)
    env = adapter.make_env()
    yield adapter, env
    env.close()


def test_round_trips(adapter_env):
    adapter, env = adapter_env
    obs, _ = env.reset(seed=0)
    s, g, ag = adapter.state(obs), adapter.goal(obs), adapter.achieved(obs)
    assert s.shape == (adapter.state_dim,) and g.shape == ag.shape == (adapter.goal_dim,)
    # the achieved goal is the position part of the state
    np.testing.assert_array_equal(s[: adapter.goal_dim], ag)
    np.testing.assert_array_equal(adapter.state_to_goal(s), ag)
    np.testing.assert_array_equal(adapter.state_to_goal(np.stack([s, s])), np.stack([ag, ag]))
    # goal -> state: position = goal, velocity = 0; and back
    gs = adapter.goal_to_state(g)
    assert gs.shape == (adapter.state_dim,)
    np.testing.assert_array_equal(gs[: adapter.goal_dim], g)
    np.testing.assert_array_equal(adapter.state_to_goal(gs), g)
    assert np.all(gs[adapter.goal_dim:] == 0)
    batch = np.stack([g, ag])
    assert adapter.goal_to_state(batch).shape == (2, adapter.state_dim)
    t = torch.as_tensor(batch, dtype=torch.float32)
    assert torch.equal(adapter.goal_to_state(t)[:, :2], t)


def test_bounds_contain_goals_and_radius_matches_the_env(adapter_env):
    adapter, env = adapter_env
    assert np.all(adapter.goal_low < adapter.goal_high)
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        g = adapter.goal(obs)
        assert np.all(g >= adapter.goal_low) and np.all(g <= adapter.goal_high)
        ag = adapter.achieved(obs)
        assert np.all(ag >= adapter.goal_low - 0.01) and np.all(ag <= adapter.goal_high + 0.01)
    r = adapter.success_radius
    g = np.zeros(2)
    env_reward = env.unwrapped.compute_reward
    for dist in (r - 1e-6, r, r + 1e-6, 3 * r):
        ag = np.array([dist, 0.0])
        assert adapter.reward(ag, g) == env_reward(ag, g, {}), (adapter.env_id, dist)


def test_pointmaze_specifics():
    adapter = make_adapter("PointMaze_UMaze-v3")
    assert adapter.success_radius == 0.45 and adapter.inclusive
    assert adapter.state_dim == 4 and adapter.velocity_dims == 2
    env = adapter.make_env()
    assert env.unwrapped.continuing_task is False
    obs, _ = env.reset(seed=0)
    # reaching the goal terminates (continuing_task=False)
    env.unwrapped.data.qpos[:2] = obs["desired_goal"]
    env.unwrapped.data.qvel[:] = 0
    _, r, term, _, _ = env.step(np.zeros(2))
    assert r == 1.0 and term


@pytest.mark.parametrize("env_id", SUPPORTED_IDS)
def test_batches_step_all_families(env_id):
    adapter = make_adapter(env_id)
    batch = adapter.make_batch(3)
    obs = batch.reset(seed=0)
    assert adapter.state(obs).shape == (3, adapter.state_dim)
    obs, r, term, trunc, info = batch.step(np.zeros((3, adapter.action_dim)))
    assert r.shape == term.shape == trunc.shape == (3,)
    assert info["final_observation"]["achieved_goal"].shape == (3, adapter.goal_dim)


def test_unknown_env_id():
    with pytest.raises(ConfigError, match="unknown env 'Nope-v0'; allowed: coe_mj/ContinuousGrid-v0"):
        make_adapter("Nope-v0")
