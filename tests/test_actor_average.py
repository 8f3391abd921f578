"""The averaged actor of the evaluations (``eval_actor_average_updates``,
:mod:`coe_mj.training.actor_average`): an exponential moving average of the actor's weights that
training never reads."""

import numpy as np
import pytest
import torch

from coe_base.errors import ConfigError
from coe_mj.training.actor_average import AVERAGE_CHECKPOINT, ActorAverage
from coe_mj.training.config import config_differences, preset_config
from coe_mj.training.trainer import Trainer

TIMINGS = ("wall_seconds", "steps_per_second", "updates_per_second")


def train(folder, epochs=2, **kw) -> Trainer:
    cfg = preset_config("smoke", algo="coe-ddpg", epochs=epochs, steps_per_epoch=300, updates_per_epoch=50,
                        tensorboard=False, **kw)
    tr = Trainer(cfg, folder)
    tr.run()
    return tr


def test_the_average_is_the_moving_average_of_the_iterates():
    """After updates that set the actor's weights to θ_1, θ_2, θ_3, the average is
    θ̄_k = (1 − τ) θ̄_{k−1} + τ θ_k from θ̄_0 = θ_0, with τ = 1/n: computed by hand for n = 4."""
    class Holder:
        actor = torch.nn.Linear(1, 1, bias=False)

    holder = Holder()
    with torch.no_grad():
        holder.actor.weight.fill_(2.0)
    avg = ActorAverage(holder, updates=4)
    seen = []
    for theta in (6.0, -2.0, 10.0):
        with torch.no_grad():
            holder.actor.weight.fill_(theta)
        avg.update()
        seen.append(avg.actor.weight.item())
    # 0.75·2 + 0.25·6 = 3; 0.75·3 − 0.25·2 = 1.75; 0.75·1.75 + 0.25·10 = 3.8125
    assert seen == pytest.approx([3.0, 1.75, 3.8125], abs=1e-6)
    assert not avg.actor.weight.requires_grad


def test_training_is_the_same_with_the_average_and_it_is_logged_and_kept(tmp_path):
    """Two epochs of COE-DDPG give the same losses, evaluations and weights with and without the
    average; the average's own numbers are rates; its policy checkpoint scores as ``coe-mj evaluate``
    scores a run, and reproduces the last evaluation's number."""
    from coe_mj.experiments.evaluate import resolve_policy
    from coe_mj.training.trainer import evaluate_fixed_set

    plain, averaged = train(tmp_path / "plain"), train(tmp_path / "avg", eval_actor_average_updates=20)
    for a, b in zip(plain.state.metrics, averaged.state.metrics, strict=True):
        assert {k: v for k, v in a.items() if k not in TIMINGS} == \
            {k: v for k, v in b.items() if k not in TIMINGS and not k.startswith("eval_average_")}
        assert 0.0 <= b["eval_average_success_rate"] <= 1.0
    for name in ("actor", "critic", "generator"):
        for x, y in zip(getattr(plain.agent, name).parameters(), getattr(averaged.agent, name).parameters(),
                        strict=True):
            assert torch.equal(x, y)
    # after 100 updates over a horizon of 20 the average is not the actor
    moved = [not torch.equal(p, q) for p, q in zip(averaged.average.actor.parameters(),
                                                     averaged.agent.actor.parameters(), strict=True)]
    assert any(moved)
    file = tmp_path / "avg" / AVERAGE_CHECKPOINT
    assert file.is_file() and not (tmp_path / "plain" / AVERAGE_CHECKPOINT).exists()
    act, kind, _ = resolve_policy(str(file), averaged.adapter)
    rate = evaluate_fixed_set(averaged.adapter, averaged.eval_envs, act)
    assert rate == averaged.state.metrics[-1]["eval_average_success_rate"]
    s = np.zeros((3, averaged.adapter.state_dim), dtype=np.float32)
    g = np.ones((3, averaged.adapter.goal_dim), dtype=np.float32)
    np.testing.assert_array_equal(act(s, g), averaged.average.act(s, g))
    saved = plain.cfg.to_dict()
    assert config_differences(saved, {**saved, "eval_actor_average_updates": 4000}) == []


def test_a_resumed_run_keeps_its_average(tmp_path):
    """One epoch, a resume, one more: the same average and evaluations as two epochs straight."""
    straight = train(tmp_path / "straight", eval_actor_average_updates=20)
    cfg = straight.cfg
    first = Trainer(cfg, tmp_path / "split")
    first.run(stop_after=1)
    second = Trainer(cfg, tmp_path / "split")
    second.restore()
    second.run()
    for p, q in zip(straight.average.actor.parameters(), second.average.actor.parameters(), strict=True):
        assert torch.equal(p, q)
    assert [r["eval_average_success_rate"] for r in straight.state.metrics] == \
        [r["eval_average_success_rate"] for r in second.state.metrics]


def test_bad_horizons_and_agents_without_an_actor_are_refused():
    for bad in (-1, 2.5, True):
        with pytest.raises(ConfigError, match="eval_actor_average_updates must be an integer >= 0"):
            preset_config("smoke", eval_actor_average_updates=bad).validate()
    with pytest.raises(ConfigError, match="averages a deterministic actor .* dqn has none"):
        preset_config("smoke", algo="dqn", env="coe_mj/ContinuousGridDiscrete-v0",
                      eval_actor_average_updates=10).validate()
