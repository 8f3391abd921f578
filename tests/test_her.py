"""Hindsight relabelling: rewards from compute_reward, 'future' stays in the episode and ahead of the
transition, a tiny HER run learns; and stable-baselines3's HerReplayBuffer takes our envs unchanged."""

import numpy as np
import pytest
from tqdm import tqdm

from agents.her import following, in_sample_subgoals, relabel
from coe_base.errors import ConfigError
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import Trainer

QUICK = {"updates_per_epoch": 100, "steps_per_epoch": 500}


def filled(tmp_path, her, steps=3000, **kw):
    cfg = preset_config("smoke", her=her, **{**QUICK, **kw})
    tr = Trainer(cfg, tmp_path)
    tr._bar = tqdm(disable=True)
    tr.collect(steps, epoch=0, learn=False)
    return tr


@pytest.mark.parametrize("env", ["coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0"])
def test_relabelled_rewards_equal_compute_reward(tmp_path, env):
    tr = filled(tmp_path, "future", env=env, env_kwargs={"half_size": 3.0})
    env_obj = tr.adapter.make_env().unwrapped
    relabelled_successes = 0
    for _ in range(20):
        b = tr.sample()
        reward = env_obj.compute_reward(b["next_achieved"].numpy(), b["goal"].numpy(), {})
        assert np.array_equal(b["terminal"].numpy(), reward > 0)
        relabelled_successes += int(b["terminal"].sum())
    assert relabelled_successes > 0  # 'future' includes the transition's own next state


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
def test_relabelling_stays_in_the_episode(tmp_path, strategy):
    # capacity below the steps collected: the ring has overwritten the oldest episodes
    tr = filled(tmp_path, strategy, steps=3000, replay_capacity=1200, batch_size=128)
    b = tr.buffer
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(b), size=4000)
    chosen, mask = relabel(idx, b, b.episodes, strategy, 4, rng)
    assert 0.75 < mask.mean() < 0.85  # k / (k + 1) = 0.8
    i, j = idx[mask], chosen[mask]
    assert np.array_equal(b.episode[i], b.episode[j])
    if strategy == "future":
        assert np.all(b.step[j] >= b.step[i])
    if strategy == "final":
        last = {e: max(b.episodes.rows(e), key=lambda x: b.step[x]) for e in b.episodes.episode_ids()}
        assert all(jj == last[b.episode[ii]] for ii, jj in zip(i, j, strict=True))
    if strategy == "episode":
        assert np.any(b.step[j] < b.step[i])


def test_episode_index_survives_a_checkpoint(tmp_path):
    tr = filled(tmp_path, "future", steps=3000, replay_capacity=1200, batch_size=128)
    state = tr.buffer.state_dict()
    tr2 = Trainer(tr.cfg, tmp_path / "2")
    tr2.buffer.load_state_dict(state)
    t1, t2 = tr.buffer.episodes, tr2.buffer.episodes
    assert np.array_equal(t2.episode_ids(), t1.episode_ids()) and t2.stride == t1.stride == tr.cfg.num_envs
    assert all(t2.rows(e) == t1.rows(e) for e in t1.episode_ids())


@pytest.mark.parametrize("algo, extra", [
    ("ddpg", {}),
    # COE-DDPG+HER did not learn within this budget with k = 4 (eval 0.02 -> 0.12, either Generator
    # objective); with k = 1 it reaches 1.0. Recorded in docs/findings.md.
    pytest.param("coe-ddpg", {"her_k": 1, "generator_objective": "consistent"},
                 marks=pytest.mark.slow),  # ~17 s; the in-sample COE's learning check stays in CI
])
def test_a_tiny_her_run_learns_on_an_easy_grid(tmp_path, algo, extra):
    cfg = preset_config("smoke", algo=algo, her="future", env_kwargs={"half_size": 4.0}, eval_episodes=50,
                        **extra)
    tr = Trainer(cfg, tmp_path)
    before = tr.evaluate()
    tr.run()
    best = max(m["eval_success_rate"] for m in tr.state.metrics)
    assert best >= before + 0.25, (before, [m["eval_success_rate"] for m in tr.state.metrics])


@pytest.mark.parametrize("env_id", ["coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0"])
def test_sb3_her_replay_buffer_takes_our_envs_unchanged(env_id):
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    import envs  # noqa: F401

    env = gym.make(env_id)
    model = sb3.DDPG("MultiInputPolicy", env, replay_buffer_class=sb3.HerReplayBuffer,
                     replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
                     learning_starts=100, batch_size=32, policy_kwargs={"net_arch": [16]}, seed=0)
    model.learn(total_timesteps=300)
    batch = model.replay_buffer.sample(64)
    reward = env.unwrapped.compute_reward(batch.next_observations["achieved_goal"].numpy(),
                                          batch.observations["desired_goal"].numpy(), {})
    np.testing.assert_array_equal(batch.rewards.numpy().reshape(-1), reward)


def test_random_actions_replace_the_policy_s_at_the_given_rate(tmp_path):
    """HER's ε-random exploration: with ``random_action_prob = 1`` and no Gaussian noise, every
    collected action is uniform on the action box (mean 0, std 1/√3 per axis); with 0.3 about 30% of
    them leave the deterministic policy's action; 0 draws nothing and collects the policy's own."""
    def actions(tr):
        return tr.buffer.data["action"][: tr.buffer.size]

    def policy(tr):  # the deterministic policy's own actions at the collected states (no updates ran)
        rows = slice(tr.buffer.size)
        return tr.agent.act(tr.buffer.data["state"][rows], tr.buffer.data["goal"][rows])

    uniform = filled(tmp_path / "u", "future", steps=3000, exploration_noise=0.0, random_action_prob=1.0)
    a = actions(uniform)
    assert len(a) == 3000 and np.all(np.abs(a) <= 1.0)
    np.testing.assert_allclose(a.mean(0), 0.0, atol=0.05)
    np.testing.assert_allclose(a.std(0), 1 / np.sqrt(3), atol=0.03)
    some = filled(tmp_path / "s", "future", steps=3000, exploration_noise=0.0, random_action_prob=0.3)
    own = filled(tmp_path / "o", "future", steps=3000, exploration_noise=0.0)
    np.testing.assert_allclose(actions(own), policy(own), atol=1e-6)  # off: the policy's own, nothing drawn
    assert 0.25 < np.mean(np.abs(actions(some) - policy(some)).max(-1) > 1e-6) < 0.35
    with pytest.raises(ConfigError, match="random_action_prob must be in"):
        preset_config("smoke", random_action_prob=1.5).validate()
    with pytest.raises(ConfigError, match="ε-greedy"):
        preset_config("smoke", algo="dqn", env="coe_mj/ContinuousGridDiscrete-v0",
                      random_action_prob=0.1).validate()


# ---- the array picks against the per-row loop over per-episode deques they replaced -----------------

class DequeIndex:
    """The per-row reference: every episode's buffer rows in step order, kept by replaying the adds."""

    def __init__(self, buffer):
        from collections import deque

        self.q = {}
        n = len(buffer)
        order = np.arange(n) if n < buffer.capacity else (buffer.ptr + np.arange(n)) % buffer.capacity
        for i in order:
            self.q.setdefault(int(buffer.episode[i]), deque()).append(int(i))

    def relabel(self, idx, b, strategy, k, rng):
        chosen = np.full(len(idx), -1, dtype=np.int64)
        for r in np.flatnonzero(rng.random(len(idx)) < k / (k + 1)):
            i = int(idx[r])
            q = self.q[int(b.episode[i])]
            if strategy == "final":
                chosen[r] = q[-1]
            elif strategy == "episode":
                chosen[r] = q[int(rng.integers(len(q)))]
            else:
                pos = int(b.step[i] - b.step[q[0]])
                chosen[r] = q[pos + int(rng.integers(len(q) - pos))]
        return chosen

    def in_sample(self, idx, chosen, b, rng):
        out = np.full(len(idx), -1, dtype=np.int64)
        for r in np.flatnonzero(chosen >= 0):
            i, j = int(idx[r]), int(chosen[r])
            span = int(b.step[j] - b.step[i])
            if span > 0:
                q = self.q[int(b.episode[i])]
                out[r] = q[int(b.step[i] - b.step[q[0]]) + int(rng.integers(span))]
        return out

    def following(self, idx, b):
        out = np.full(len(idx), -1, dtype=np.int64)
        for r in np.flatnonzero(idx >= 0):
            q = self.q[int(b.episode[idx[r]])]
            pos = int(b.step[idx[r]] - b.step[q[0]]) + 1
            if pos < len(q):
                out[r] = q[pos]
        return out


@pytest.mark.parametrize("strategy", ["future", "final", "episode"])
@pytest.mark.parametrize("capacity", [1200, 1205, 50_000])  # wrapped (a multiple of the stride or not), not
def test_the_array_picks_are_the_per_row_loop_bit_for_bit(tmp_path, strategy, capacity):
    tr = filled(tmp_path, strategy, steps=3000, replay_capacity=capacity, batch_size=128)
    b, ref = tr.buffer, DequeIndex(tr.buffer)
    assert {e: list(q) for e, q in ref.q.items()} == \
        {int(e): b.episodes.rows(e) for e in b.episodes.episode_ids()}
    for seed in range(3):
        idx = np.random.default_rng(seed).integers(0, len(b), size=2000)
        r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
        chosen, mask = relabel(idx, b, b.episodes, strategy, 4, r1)
        assert np.array_equal(chosen, ref.relabel(idx, b, strategy, 4, r2))
        k = in_sample_subgoals(idx, chosen, b, b.episodes, r1)
        assert np.array_equal(k, ref.in_sample(idx, chosen, b, r2))
        assert r1.random() == r2.random()  # the same draws, the same number of them
        assert np.array_equal(following(idx, b, b.episodes), ref.following(idx, b))
        assert np.array_equal(following(np.full(3, -1), b, b.episodes), [-1, -1, -1])


def test_adds_that_break_the_slot_layout_are_refused():
    from agents.replay import ReplayBuffer

    b = ReplayBuffer(100, 2, 2, 2, track_episodes=True)
    z = np.zeros((3, 2))
    b.add(z, z, z, z, z, np.zeros(3, bool), np.array([0, 1, 2]), np.zeros(3))
    with pytest.raises(ValueError, match="one transition per env slot"):
        b.add(z[:2], z[:2], z[:2], z[:2], z[:2], np.zeros(2, bool), np.array([0, 1]), np.ones(2))
    with pytest.raises(ValueError, match="its own slot"):  # episodes swapped slots
        b.add(z, z, z, z, z, np.zeros(3, bool), np.array([1, 0, 2]), np.ones(3))
