"""COE-DQN and DQN (paper appendix A, Algorithm 2) on the discrete-action gridworlds."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import envs
from agents import make_agent
from coe_base.errors import ConfigError
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import Trainer
from envs.adapter import make_adapter
from envs.discrete import MOVES

DISCRETE = "coe_mj/ContinuousGridDiscrete-v0"


@pytest.mark.parametrize("env_id", envs.DISCRETE_IDS)
def test_discrete_envs(env_id):
    env = gym.make(env_id)
    assert env.action_space.n == 9 and env.spec.max_episode_steps == 50
    assert len({tuple(m) for m in MOVES}) == 9 and tuple(MOVES[8]) == (0.0, 0.0)
    obs, _ = env.reset(seed=0, options={"start": (0.0, 0.0), "goal": (10.0, 10.0)})
    steps = []
    for a in range(9):
        before = obs["achieved_goal"]
        obs, *_ = env.step(a)
        steps.append(obs["achieved_goal"] - before)
    if env_id == DISCRETE:  # the numpy grid moves by the move plus N(0, 0.1^2) noise
        np.testing.assert_allclose(np.array(steps), MOVES, atol=0.5)
    assert env.unwrapped.compute_reward(np.zeros(2), np.array([0.4, 0.0]), {}) == 1.0


@pytest.mark.parametrize("env_id", envs.DISCRETE_IDS)
def test_check_env_discrete(env_id):
    check_env(gym.make(env_id).env.env, skip_render_check=True)  # below TimeLimit and the checker


def tiny(algo):
    cfg = preset_config("smoke", algo=algo, env=DISCRETE, gamma=0.9, hidden=4).validate()
    return make_agent(cfg, make_adapter(DISCRETE))


def constant(net, value):
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.net[-1].bias.copy_(torch.logit(torch.as_tensor(value)))


def batch(n=6):
    g = torch.Generator().manual_seed(0)
    return {"state": torch.rand(n, 2, generator=g) * 10,
            "action": torch.randint(0, 9, (n, 1), generator=g).float(),
            "next_state": torch.rand(n, 2, generator=g) * 10, "goal": torch.rand(n, 2, generator=g) * 10,
            "next_achieved": torch.rand(n, 2, generator=g) * 10, "terminal": torch.tensor([True, False] * 3)}


def test_dqn_and_coe_dqn_targets_by_hand():
    dqn, coe = tiny("dqn"), tiny("coe-dqn")
    values = torch.tensor([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85])
    for agent in (dqn, coe):
        constant(agent.critic_t, values)
    b = batch()
    term = b["terminal"].numpy()
    # DQN: gamma * max_a' Q_t = 0.9 * 0.85
    np.testing.assert_allclose(dqn.critic_target(b).numpy(), np.where(term, 0.9, 0.9 * 0.85), rtol=1e-6)
    # COE-DQN: Q_t(s, a, m) * max_a' Q_t(m, a', g) = values[a] * 0.85
    a = b["action"].long().reshape(-1).numpy()
    np.testing.assert_allclose(coe.critic_target(b).numpy(), np.where(term, 0.9, values.numpy()[a] * 0.85),
                               rtol=1e-6)


def test_coe_dqn_target_composes_through_the_generator_subgoal():
    coe = tiny("coe-dqn")
    b = batch()
    y = coe.critic_target(b)
    for i in np.flatnonzero(~b["terminal"].numpy()):
        s, a, g = b["state"][i:i + 1], b["action"][i:i + 1], b["goal"][i:i + 1]
        with torch.no_grad():
            onehot = torch.nn.functional.one_hot(a.long().reshape(-1), 9).float()
            m = coe.generator_t(s, onehot, g)
            want = coe.critic_t(s, m)[0, a.long().item()] * coe.critic_t(m, g).max()
        assert y[i].item() == pytest.approx(want.item(), rel=1e-5)


def test_epsilon_greedy_exploration():
    dqn = tiny("dqn")
    s, g = np.zeros((4000, 2)), np.ones((4000, 2))
    greedy = dqn.act(s, g)
    assert greedy.shape == (4000, 1) and len(np.unique(greedy)) == 1
    explored = dqn.act(s, g, 0.2, np.random.default_rng(0))
    changed = (explored != greedy).mean()
    assert abs(changed - 0.2 * 8 / 9) < 0.02


def test_discrete_algos_need_discrete_envs():
    with pytest.raises(ConfigError, match="needs a discrete-action env"):
        preset_config("smoke", algo="dqn").validate()
    with pytest.raises(ConfigError, match="needs a continuous-action env"):
        preset_config("smoke", algo="ddpg", env=DISCRETE).validate()


@pytest.mark.parametrize("algo", ["dqn", pytest.param("coe-dqn", marks=pytest.mark.slow)])  # coe-dqn: ~18 s
def test_smoke_preset_learns_on_an_easy_discrete_grid(tmp_path, algo):
    cfg = preset_config("smoke", algo=algo, env=DISCRETE, env_kwargs={"half_size": 4.0}, eval_episodes=50)
    tr = Trainer(cfg, tmp_path)
    before = tr.evaluate()
    tr.run()
    best = max(m["eval_success_rate"] for m in tr.state.metrics)
    assert best >= before + 0.25, (before, [m["eval_success_rate"] for m in tr.state.metrics])
