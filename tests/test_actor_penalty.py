"""The actor's penalties: HER's ``action_l2`` and the tanh-input ``preact_l2`` (#24), and the
``actor_saturation`` the policy step reports."""

import pytest
import torch

from agents import make_agent
from agents.ddpg import SATURATED
from coe_base.errors import ConfigError
from coe_mj.training.config import preset_config
from envs.adapter import make_adapter

ENV = "coe_mj/ContinuousGrid-v0"


def agent(algo="ddpg", **kw):
    cfg = preset_config("smoke", algo=algo, env=ENV, hidden=16, lr_actor=1e-2, **kw).validate()
    torch.manual_seed(0)
    return make_agent(cfg, make_adapter(ENV))


def states(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"state": torch.rand(n, 2, generator=g) * 10 - 5, "goal": torch.rand(n, 2, generator=g) * 10 - 5}


def saturate(actor, scale=50.0):
    """Scale the actor's last layer so that nearly every action sits on the box's boundary."""
    with torch.no_grad():
        actor.net[-1].weight.mul_(scale)
        actor.net[-1].bias.mul_(scale)


@pytest.mark.parametrize("algo", ["ddpg", "coe-ddpg"])
@pytest.mark.parametrize("action_l2,preact_l2", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.01), (0.5, 0.01)])
def test_the_actor_loss_is_the_critic_value_plus_the_penalties(algo, action_l2, preact_l2):
    a = agent(algo, action_l2=action_l2, preact_l2=preact_l2)
    b = states()
    with torch.no_grad():
        x = a.actor.preactivation(b["state"], b["goal"])
        act = a.actor(b["state"], b["goal"])
        unit = (act - a.actor.head.center) / a.actor.head.halfwidth
        want = (-a.critic(b["state"], act, b["goal"]).mean() + action_l2 * unit.square().mean()
                + preact_l2 * x.square().mean()).item()
        saturation = (x.abs() > SATURATED).any(-1).float().mean().item()
    out = a.policy_step(b)
    assert out["actor_loss"] == pytest.approx(want, rel=1e-5, abs=1e-7)
    assert out["actor_saturation"] == pytest.approx(saturation)


def test_action_l2_pulls_actions_inward_and_cannot_free_a_saturated_head():
    """The penalty on the action acts through tanh's slope: it shrinks actions from an unsaturated
    start, and leaves a saturated head where it is."""
    free, pinned = agent(action_l2=10.0), agent(action_l2=10.0)
    saturate(pinned.actor)
    b = states()
    first = [m.policy_step(b) for m in (free, pinned)]
    for _ in range(200):
        last = [m.policy_step(b) for m in (free, pinned)]
    with torch.no_grad():
        size = free.actor(b["state"], b["goal"]).abs().mean().item()
    assert size < 0.05
    assert first[1]["actor_saturation"] > 0.9 and last[1]["actor_saturation"] > 0.9


def test_preact_l2_brings_a_saturated_head_back():
    a = agent(preact_l2=1.0)
    saturate(a.actor)
    b = states()
    first = a.policy_step(b)["actor_saturation"]
    for _ in range(200):
        last = a.policy_step(b)["actor_saturation"]
    assert first > 0.9 and last == 0.0


@pytest.mark.parametrize("name", ["action_l2", "preact_l2"])
def test_bad_penalties_are_named(name):
    with pytest.raises(ConfigError, match=f"{name} must be >= 0, got -0.1"):
        preset_config("smoke", **{name: -0.1}).validate()
    with pytest.raises(ConfigError, match=f"{name} penalises a continuous actor; dqn has none"):
        preset_config("smoke", algo="dqn", env="coe_mj/ContinuousGridDiscrete-v0", **{name: 0.1}).validate()


def test_the_audit_reads_the_actor_head_input():
    from coe_mj.experiments.audit_policy import actor_head_input

    a = agent()
    s, g = states(8)["state"].numpy(), states(8)["goal"].numpy()
    with torch.no_grad():
        want = a.actor.preactivation(*a.tensors(s, g)).abs().amax(-1).numpy()
    assert actor_head_input(a)(s, g) == pytest.approx(want)
    assert actor_head_input(object()) is None
