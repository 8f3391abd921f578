"""The batched PointMaze (:mod:`envs.maze_batch`) against the gymnasium envs it stands for: the same
observations, rewards, terminations, truncations, successes and final observations, bit for bit, for
the same seeds and actions, through resets, wall contacts, successes and time limits."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from envs.adapter import POINTMAZE_IDS, SerialBatch, make_adapter
from envs.maze_batch import PointMazeBatch


def assert_same(a, b, where):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k}]")
    else:
        assert np.asarray(a).dtype == np.asarray(b).dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)


@pytest.mark.parametrize("env_id", POINTMAZE_IDS)
def test_the_batch_steps_exactly_as_the_gymnasium_envs(env_id):
    adapter = make_adapter(env_id)
    n, steps = 6, adapter.max_episode_steps + 100
    serial = SerialBatch([gym.make(env_id, **adapter.make_kwargs) for _ in range(n)])
    batch = adapter.make_batch(n)
    assert isinstance(batch, PointMazeBatch)
    rng = np.random.default_rng(7)
    obs = serial.reset(seed=123)
    assert_same(obs, batch.reset(seed=123), "reset")
    events = {"terminated": 0, "truncated": 0, "clipped": 0}
    for t in range(steps):
        # half the slots push straight at the goal (successes), the rest act at random, beyond the box too
        straight = np.clip(2.0 * (obs["desired_goal"] - obs["achieved_goal"]), -1, 1)
        actions = np.where(np.arange(n)[:, None] % 2 == 0, straight, rng.uniform(-1.5, 1.5, size=(n, 2)))
        a, b = serial.step(actions), batch.step(actions)
        for k, name in enumerate(("obs", "reward", "terminated", "truncated", "info")):
            assert_same(a[k], b[k], f"step {t} {name}")
        obs = a[0]
        events["terminated"] += int(a[2].sum())
        events["truncated"] += int(a[3].sum())
        events["clipped"] += int((np.abs(a[4]["final_observation"]["observation"][:, 2:]) >= 4.99).sum())
    assert min(events.values()) > 0, events  # every branch was taken: successes, time limits, top speed


def test_a_later_reset_with_a_seed_restarts_every_slot_as_the_envs_do():
    env_id = POINTMAZE_IDS[0]
    adapter = make_adapter(env_id)
    serial = SerialBatch([gym.make(env_id, **adapter.make_kwargs) for _ in range(3)])
    batch = adapter.make_batch(3)
    for seed in (5, 9, 5):
        assert_same(serial.reset(seed=seed), batch.reset(seed=seed), f"reset {seed}")
        for t in range(20):
            acts = np.full((3, 2), 0.7)
            assert_same(serial.step(acts)[0], batch.step(acts)[0], f"seed {seed} step {t}")


def test_other_tasks_fall_back_to_the_gymnasium_envs():
    from envs.adapter import pointmaze_batch

    batch = pointmaze_batch(POINTMAZE_IDS[0], 2, {"continuing_task": True})
    assert isinstance(batch, SerialBatch)
    with pytest.raises(ValueError, match="continuing_task"):
        PointMazeBatch(POINTMAZE_IDS[0], 2, continuing_task=True)
