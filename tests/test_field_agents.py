"""The field's composition-aware agents (QRL, MRN, CRL, TRL): each loss against a value computed by hand
from its paper's equation on tiny tensors, the quasimetric's properties, the batches they declare, and
a short training run of each through the shared trainer."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.crl import infonce_loss, norm_energy, pairwise_norm_energy
from agents.quasimetric import interval_union_length, iqe, mrn_distance
from agents.trl import trl_loss, trl_target

# ---- the quasimetric heads ------------------------------------------------------------------------


def test_interval_union_length_by_hand():
    # intervals [x_j, max(x_j, y_j)]: [0, 1] and [2, 3] are apart (2); [0, 2] and [1, 3] overlap (3);
    # [0, 3] holds [1, 2] (3); x > y gives an empty interval (0)
    x = torch.tensor([[0.0, 2.0], [0.0, 1.0], [0.0, 1.0], [5.0, 0.0]])
    y = torch.tensor([[1.0, 3.0], [2.0, 3.0], [3.0, 2.0], [1.0, 0.0]])
    assert interval_union_length(x, y).tolist() == [2.0, 3.0, 3.0, 0.0]


def test_iqe_combines_components_by_max_and_mean():
    # two components of two: lengths 2 and 3 -> α·3 + (1 − α)·2.5
    x = torch.tensor([[0.0, 2.0, 0.0, 1.0]])
    y = torch.tensor([[1.0, 3.0, 2.0, 3.0]])
    assert iqe(x, y, 2, 0.25).item() == pytest.approx(0.25 * 3 + 0.75 * 2.5)


latents = st.lists(st.floats(-3, 3, allow_nan=False, width=32), min_size=8, max_size=8)


@settings(max_examples=200, deadline=None)
@given(latents, latents, latents, st.floats(0, 1))
def test_iqe_is_a_quasimetric(a, b, c, alpha):
    x, y, z = (torch.tensor([v], dtype=torch.float64) for v in (a, b, c))
    d = lambda p, q: iqe(p, q, 2, alpha).item()  # noqa: E731
    assert d(x, x) == 0.0
    assert d(x, y) >= 0.0
    assert d(x, z) <= d(x, y) + d(y, z) + 1e-9


@settings(max_examples=200, deadline=None)
@given(latents, latents, latents)
def test_mrn_distance_obeys_the_triangle_inequality(a, b, c):
    x, y, z = (torch.tensor([v], dtype=torch.float64) for v in (a, b, c))
    d = lambda p, q: mrn_distance(p[:, :4], q[:, :4], p[:, 4:], q[:, 4:]).item()  # noqa: E731
    assert d(x, x) == 0.0
    assert d(x, z) <= d(x, y) + d(y, z) + 1e-9


def test_mrn_distance_by_hand():
    # symmetric part: sqrt(mean([3², 4²])) = sqrt(12.5); asymmetric: max(relu([1 − 0, 0 − 2])) = 1
    sx, sy = torch.tensor([[3.0, 4.0]]), torch.tensor([[0.0, 0.0]])
    ax, ay = torch.tensor([[1.0, 0.0]]), torch.tensor([[0.0, 2.0]])
    assert mrn_distance(sx, sy, ax, ay).item() == pytest.approx(math.sqrt(12.5) + 1.0)


# ---- the losses, by hand --------------------------------------------------------------------------


def test_crl_infonce_by_hand():
    logits = torch.tensor([[0.0, -1.0], [-2.0, -0.5]])
    lse = [math.log(1 + math.exp(-1.0)), math.log(math.exp(-2.0) + math.exp(-0.5))]
    want = -((0.0 - lse[0]) + (-0.5 - lse[1])) / 2 + 0.1 * (lse[0] ** 2 + lse[1] ** 2) / 2
    loss, got_lse = infonce_loss(logits, 0.1)
    assert loss.item() == pytest.approx(want)
    assert got_lse.tolist() == pytest.approx(lse)


def test_crl_pairwise_energy_is_the_broadcast_norm():
    g = torch.Generator().manual_seed(0)
    x, y = torch.randn(7, 5, generator=g), torch.randn(7, 5, generator=g)
    want = norm_energy(x[:, None, :], y[None, :, :])
    assert torch.allclose(pairwise_norm_energy(x, y), want, atol=1e-5)
    far = norm_energy(torch.zeros(1, 2), torch.tensor([[3.0, 4.0]])).item()
    assert far == pytest.approx(-math.sqrt(25 + 1e-6))


def test_trl_target_uses_exact_values_at_offsets_of_one():
    gamma = 0.9
    first, second = torch.tensor([0.5, 0.5, 0.5]), torch.tensor([0.4, 0.4, 0.4])
    sub = torch.tensor([1.0, 3.0, 2.0])   # steps from s to the subgoal's state
    goal = torch.tensor([5.0, 4.0, 6.0])  # steps from s to the goal
    y = trl_target(first, second, sub, goal, gamma)
    # row 0: first exact γ, second learned; row 1: second offset 1 -> γ; row 2: both learned
    assert y.tolist() == pytest.approx([gamma * 0.4, 0.5 * gamma, 0.5 * 0.4])


def test_trl_loss_by_hand():
    q, y = torch.tensor([0.6, 0.3]), torch.tensor([0.8, 0.2])
    rows = torch.tensor([True, False])
    bce = [-(0.8 * math.log(0.6) + 0.2 * math.log(0.4)), -(0.2 * math.log(0.3) + 0.8 * math.log(0.7))]
    # row 0 is composed and under-estimates (y ≥ q): weight 2τ; row 1 is not composed: weight 1
    want = (2 * 0.7 * bce[0] + bce[1]) / 2
    assert trl_loss(q, y, rows, 0.7, 0.0, 0.99).item() == pytest.approx(want, rel=1e-5)


def test_qrl_critic_loss_is_the_papers_three_terms():
    from agents.networks import InputScales
    from agents.qrl import Config, Lagrange, QuasimetricCritic, critic_losses
    from envs.adapter import make_adapter

    torch.manual_seed(0)
    adapter = make_adapter("coe_mj/PointMassGrid-v0")
    c = Config(latent=16, iqe_dim=16, iqe_component=8)
    critic = QuasimetricCritic(InputScales(adapter), adapter.action_dim, 32, c)
    n = 6
    s, s2 = torch.randn(n, adapter.state_dim), torch.randn(n, adapter.state_dim)
    a = torch.randn(n, adapter.action_dim)
    gs, fs = torch.randn(n, adapter.state_dim), torch.randn(n, adapter.state_dim)
    lam = Lagrange(0.5)()
    loss, lam_loss, info, _ = critic_losses(critic, lam, c, s, a, s2, gs, fs)
    enc, d = critic.encoder, lambda u, v: critic.distance(u, v)  # noqa: E731
    z, z2, zg = enc(s), enc(s2), enc(gs)
    push = torch.nn.functional.softplus(15.0 - d(z, torch.roll(z2, 1, 0)), beta=0.1).mean()
    steps = torch.cat([d(z, z2), d(z, zg)])
    violation = torch.relu(steps - 1.0).square().mean() - 0.25 ** 2
    zp = critic.next_latent(z, a)
    dyn = (d(zp, z2).square().mean() + d(z2, zp).square().mean()) / 2
    assert loss.item() == pytest.approx((push + 0.5 * violation + 0.1 * dyn).item(), rel=1e-5)
    assert lam_loss.item() == pytest.approx(-0.5 * violation.item(), rel=1e-5)
    assert info["global_push"] == pytest.approx(push.item(), rel=1e-5)


# ---- batches and training ------------------------------------------------------------------------


def fill(buffer_steps: int = 40, slots: int = 2):
    from agents.replay import ReplayBuffer

    b = ReplayBuffer(1000, 4, 2, 2, track_episodes=True)
    for t in range(buffer_steps):
        x = np.full((slots, 4), float(t))
        b.add(x, np.zeros((slots, 2)), x + 1, np.full((slots, 2), 99.0), (x + 1)[:, :2],
              np.zeros(slots, bool), np.arange(slots), np.full(slots, t))
    return b


def test_future_goals_are_later_states_of_the_same_episode_geometric_in_the_offset():
    from agents.samplers import future_rows_geometric

    b = fill(buffer_steps=200, slots=1)
    rng = np.random.default_rng(0)
    idx = np.zeros(20000, dtype=np.int64)  # step 0 of episode 0
    rows = future_rows_geometric(idx, b, b.episodes, 0.9, rng)
    delta = b.step[rows]
    assert delta.min() >= 0 and delta.max() <= 199
    # P(Δ = 0) = (1 − γ) / (1 − γ^200) for a geometric law cut at 200 steps
    assert np.mean(delta == 0) == pytest.approx(0.1 / (1 - 0.9 ** 200), abs=0.01)
    assert np.mean(delta) == pytest.approx(0.9 / 0.1, rel=0.05)


def test_offsets_count_the_steps_to_the_subgoal_and_the_goal():
    from agents.samplers import sample

    b = fill()
    batch = sample(b, ("subgoals", "subgoal_action", "offsets"), 512, "future", 4, 0.99,
                   np.random.default_rng(1), lambda a, d: np.zeros(len(a), bool), torch.device("cpu"))
    has = batch["has_subgoal"].numpy()
    s0 = batch["state"][:, 0].numpy()  # the state's value is its step
    sub = batch["subgoal_state"][:, 0].numpy()
    goal = batch["goal"][:, 0].numpy()  # a relabelled goal is the achieved goal of s'_u, u + 1
    assert has.any()
    assert np.array_equal(batch["subgoal_steps"].numpy()[has], (sub - s0)[has])
    assert np.array_equal(batch["goal_steps"].numpy()[has], (goal - s0)[has])
    assert (batch["goal_steps"].numpy()[has] > batch["subgoal_steps"].numpy()[has]).all()


def test_a_user_agent_that_declares_in_sample_subgoals_gets_them(tmp_path):
    from agents.protocol import AgentBase
    from coe_mj.training.config import preset_config
    from coe_mj.training.trainer import Trainer

    seen = []

    class Declares(AgentBase):
        name = "declares"
        batch_parts = ("subgoals", "future")

        def act(self, state, goal, noise_std=0.0, rng=None):
            return np.zeros((len(state), 2))

        def update(self, b):
            seen.append(set(b))
            return {}

        def modules(self):
            return {}

    import sys
    import types

    mod = types.ModuleType("declares_agent")
    mod.Declares = Declares
    sys.modules["declares_agent"] = mod
    try:
        cfg = preset_config("smoke", env="PointMaze_UMaze-v3", algo="declares_agent:Declares", epochs=1,
                            value_diagnostics=False, tensorboard=False, detour_set_pairs=0)
        Trainer(cfg, tmp_path / "r").run()
    finally:
        del sys.modules["declares_agent"]
    assert seen and {"subgoal", "subgoal_state", "has_subgoal", "future_state", "future_goal"} <= seen[0]


@pytest.mark.parametrize("variant", ["qrl", "crl", "trl", "ddpg-mrn", "coe-ddpg-insample-twin-junction-mrn"])
def test_each_agent_trains_resumes_and_reports_values(tmp_path, variant):
    """Two epochs through the trainer on the U-maze, then a resume to a third: every agent logs its
    losses, the value diagnostics and the around-the-wall set, and its checkpoint restores."""
    from coe_mj.training.config import apply_overrides, preset_config
    from coe_mj.training.trainer import train
    from coe_mj.training.variants import variant as named

    algo, overrides = named(variant)
    cfg = apply_overrides(preset_config("smoke", env="PointMaze_UMaze-v3", algo=algo),
                          [*overrides, "epochs=2", "detour_set_pairs=8", "tensorboard=false"])
    run = tmp_path / variant
    train(cfg, run)
    train(apply_overrides(cfg, ["epochs=3"]), run, resume=True)
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2, 3]
    last = rows[-1]
    assert np.isfinite(last["critic_loss"]) and np.isfinite(last["actor_loss"])
    assert 0.0 <= last["eval_detour_set_success_rate"] <= 1.0
    assert last["values"] and all(np.isfinite(b["mean_abs_error_steps"]) for b in last["values"]
                                  if b.get("mean_abs_error_steps") is not None)


def test_agent_kwargs_are_checked_against_the_agents_config(capsys):
    from coe_base.errors import ConfigError
    from coe_mj.training.config import preset_config

    with pytest.raises(ConfigError, match="unknown to qrl"):
        preset_config("smoke", env="PointMaze_UMaze-v3", algo="qrl", agent_kwargs={"latnt": 3}).validate()
    with pytest.raises(ConfigError, match="multiple of iqe_component"):
        preset_config("smoke", env="PointMaze_UMaze-v3", algo="qrl", agent_kwargs={"iqe_dim": 12}).validate()
    with pytest.raises(ConfigError, match="no agent_kwargs"):
        preset_config("smoke", algo="ddpg", agent_kwargs={"x": 1}).validate()
    with pytest.raises(ConfigError, match="critic_arch"):
        preset_config("smoke", env="coe_mj/ContinuousGridDiscrete-v0", algo="dqn",
                      critic_arch="mrn").validate()


def test_every_named_continuous_variant_is_a_comparison_variant():
    """One registry: a variant added to coe_mj/training/variants.py is in `coe-mj compare` with HER."""
    from agents import BUILTIN, CONTINUOUS_ALGOS
    from coe_mj.experiments.compare import DEFAULT_VARIANTS, our_variants
    from coe_mj.training.config import ALGOS
    from coe_mj.training.variants import VARIANTS

    assert set(ALGOS) == set(BUILTIN)
    continuous = {f"{v}+her" for v, (algo, _) in VARIANTS.items() if algo in CONTINUOUS_ALGOS}
    assert continuous == set(our_variants())
    assert {"qrl+her", "crl+her", "trl+her", "ddpg-mrn+her"} <= set(DEFAULT_VARIANTS)


def test_an_unknown_batch_part_is_a_one_line_config_error():
    from agents.samplers import parts_of
    from coe_base.errors import ConfigError

    class Odd:
        batch_parts = ("subgoals", "tomorrow")

    class Orphan:
        batch_parts = ("offsets",)

    with pytest.raises(ConfigError, match="unknown part.*tomorrow"):
        parts_of(Odd())
    with pytest.raises(ConfigError, match="come with subgoals"):
        parts_of(Orphan())


def test_a_named_variant_is_one_edit(monkeypatch):
    """Adding a named variant is one entry in ``coe_mj/training/variants.py``'s ``VARIANTS``: it is then a
    ``--variant`` (train, table2), a sweep's algo, a ``coe-mj compare`` variant with HER and a case of the
    golden guard (whose record ``python -m tests.golden`` then rewrites)."""
    from coe_mj.experiments.compare import ours
    from coe_mj.experiments.sweep import parse_grid
    from coe_mj.training import variants
    from tests.golden import cases

    monkeypatch.setitem(variants.VARIANTS, "coe-ddpg-insample-new", ("coe-ddpg", ["junction=radius"]))
    assert variants.variant("coe-ddpg-insample-new") == ("coe-ddpg", ["junction=radius"])
    assert ours("coe-ddpg-insample-new+her") == ("coe-ddpg", ["junction=radius"])
    assert ("coe-ddpg-insample-new", "PointMaze_UMaze-v3") in cases()
    (v,) = parse_grid("PointMaze_UMaze-v3", "coe-ddpg-insample-new", seeds=1).variants
    assert (v.algo, v.overrides) == ("coe-ddpg", ["junction=radius"])
