"""``scripts/replay_coverage.py``: what a replay buffer holds (the relabelled pairs HER draws from it),
and the buffer's rows in insertion order (``agents.replay.ring_order``, which the script reads them by)."""

from __future__ import annotations

import numpy as np

from agents.replay import ring_order


def test_future_pairs_stay_in_their_episode_and_look_forward(load_script):
    cov = load_script("replay_coverage")
    # three interleaved episodes of 40 steps, stored a step of each at a time, as the trainer stores them
    episode = np.tile(np.array([7, 3, 5]), 40)
    step = np.repeat(np.arange(40), 3)
    replay = {"episode": episode, "step": step}
    rows = np.arange(len(episode))[20:]  # a window that starts mid-episode
    s_rows, g_rows = cov.future_pairs(rows, replay, 5000, np.random.default_rng(0))
    assert np.isin(s_rows, rows).all() and np.isin(g_rows, rows).all()
    assert (episode[s_rows] == episode[g_rows]).all()
    assert (step[g_rows] >= step[s_rows]).all()
    # uniform over the later steps: from step 10 the future step is uniform on 10..39, mean 24.5
    at10 = step[s_rows] == 10
    assert at10.sum() > 100 and abs(step[g_rows][at10].mean() - 24.5) < 2.5
    late = step[s_rows] == 39
    assert (g_rows[late] == s_rows[late]).all()  # the last step can only pair with itself


def test_ring_order_starts_at_the_write_pointer_once_full():
    assert ring_order(5, 5, 10).tolist() == [0, 1, 2, 3, 4]
    assert ring_order(10, 3, 10).tolist() == [3, 4, 5, 6, 7, 8, 9, 0, 1, 2]
