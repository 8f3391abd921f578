"""``scripts/replay_coverage.py``: what a replay buffer holds (the relabelled pairs HER draws from it),
and the buffer's rows in insertion order (``agents.replay.ring_order``, which the script reads them by)."""

from __future__ import annotations

import numpy as np

from agents.replay import ReplayBuffer, ring_order


def test_future_pairs_stay_in_their_episode_and_look_forward(load_script):
    cov = load_script("replay_coverage")
    # three interleaved episodes of 40 steps, a step of each per add as the trainer stores them, in a ring
    # of 100 rows that has overwritten the first 20 rows (the first steps of every episode)
    buffer = ReplayBuffer(100, 1, 1, 1, track_episodes=True)
    for t in range(40):
        buffer.add(*(np.zeros((3, 1), np.float32),) * 5, np.zeros(3, bool), np.array([7, 3, 5]), t)
    cov_buffer = cov.load_buffer(buffer.state_dict(), 100)  # as read back from a checkpoint
    order = ring_order(cov_buffer.size, cov_buffer.ptr, cov_buffer.capacity)
    rows = order[30:]  # the newest 70 rows: a window that starts mid-episode
    s_rows, g_rows = cov.future_pairs(rows, cov_buffer, 5000, np.random.default_rng(0))
    episode, step = cov_buffer.episode, cov_buffer.step
    assert np.isin(s_rows, rows).all() and np.isin(g_rows, rows).all()
    assert (episode[s_rows] == episode[g_rows]).all()
    assert (step[g_rows] >= step[s_rows]).all()
    # uniform over the later steps: from step 20 the future step is uniform on 20..39, mean 29.5
    at20 = step[s_rows] == 20
    assert at20.sum() > 100 and abs(step[g_rows][at20].mean() - 29.5) < 1.5
    late = step[s_rows] == 39
    assert late.any() and (g_rows[late] == s_rows[late]).all()  # the last step can only pair with itself


def test_ring_order_starts_at_the_write_pointer_once_full():
    assert ring_order(5, 5, 10).tolist() == [0, 1, 2, 3, 4]
    assert ring_order(10, 3, 10).tolist() == [3, 4, 5, 6, 7, 8, 9, 0, 1, 2]
