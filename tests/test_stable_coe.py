"""The stabilised COE targets: the γ-bounded critic, in-sample subgoals, max / expectile compositions
(each a config switch), checked by hand and on a tiny run; the paper's form stays the default."""

import numpy as np
import pytest
import torch
from tqdm import tqdm

from agents.her import in_sample_subgoals, relabel
from agents.targets import combine_targets, composed_rows, expectile_weights
from coe_base.errors import ConfigError
from coe_mj.training.config import apply_overrides, preset_config
from coe_mj.training.trainer import Trainer
from coe_mj.training.variants import VARIANTS

G = 0.9


def t(*x):
    return torch.tensor(x, dtype=torch.float32)


def test_combine_targets_by_hand():
    term = torch.tensor([False, False, False, True])
    bell = t(0.5, 0.5, 0.5, 0.9)
    gen = t(0.4, 0.7, 0.2, 0.1)
    ins, rows = t(0.6, 0.0, 0.3, 0.8), torch.tensor([True, False, True, True])
    # the paper's form: the Generator's composed value on every row
    y = combine_targets(term, None, [(gen, None)], "replace", G)
    assert torch.allclose(y, t(0.4, 0.7, 0.2, G))
    assert composed_rows(term, None).tolist() == [True, True, True, False]
    # in-sample rows compose, the others keep the Bellman target
    y = combine_targets(term, bell, [(ins, rows)], "replace", G)
    assert torch.allclose(y, t(0.6, 0.5, 0.3, G))
    assert composed_rows(term, rows).tolist() == [True, False, True, False]
    # max: never below Bellman
    y = combine_targets(term, bell, [(gen, None), (ins, rows)], "max", G)
    assert torch.allclose(y, t(0.6, 0.7, 0.5, G))


def test_expectile_weights():
    q, y = t(0.5, 0.5), t(0.6, 0.4)
    assert torch.allclose(expectile_weights(q, y, 0.7), t(1.4, 0.6))
    assert torch.allclose(expectile_weights(q, y, 0.5), t(1.0, 1.0))


def _filled(tmp_path, steps=3000, **kw):
    cfg = preset_config("smoke", algo="coe-ddpg", her="future", updates_per_epoch=100, steps_per_epoch=500,
                        **kw)
    tr = Trainer(cfg, tmp_path)
    tr._bar = tqdm(disable=True)
    tr.collect(steps, epoch=0, learn=False)
    return tr


def test_in_sample_subgoals_lie_between_the_transition_and_its_goal(tmp_path):
    tr = _filled(tmp_path, replay_capacity=1200, batch_size=128)  # the ring has wrapped
    b = tr.buffer
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(b), size=4000)
    chosen, mask = relabel(idx, b, b.episodes, "future", 4, rng)
    k = in_sample_subgoals(idx, chosen, b, b.episodes, rng)
    has = k >= 0
    assert not has[~mask].any()  # only relabelled rows
    i, j, kk = idx[has], chosen[has], k[has]
    assert np.array_equal(b.episode[kk], b.episode[i])
    assert np.all(b.step[kk] >= b.step[i]) and np.all(b.step[kk] < b.step[j])
    assert np.any(b.step[kk] > b.step[i])  # not only the Bellman subgoal s'
    # rows whose relabelled goal is their own next state get none
    assert not has[mask & (chosen == idx)].any()


def test_batch_carries_the_in_sample_subgoal_and_its_stored_state(tmp_path):
    tr = _filled(tmp_path, env="coe_mj/PointMassGrid-v0", subgoals="in-sample")
    batch = tr.sample()
    rows = batch["has_subgoal"].numpy()
    assert rows.any()
    m, ms = batch["subgoal"].numpy()[rows], batch["subgoal_state"].numpy()[rows]
    np.testing.assert_array_equal(m, ms[:, :2])  # m is the achieved goal of the stored state s'_k
    assert np.abs(ms[:, 2:]).max() > 0  # with its velocity, not goal_to_state's zeros
    assert not (rows & batch["terminal"].numpy()).any()


def test_gamma_bounded_critic_stays_under_gamma(tmp_path):
    tr = _filled(tmp_path, critic_bound="gamma", subgoals="in-sample", composition="max")
    for _ in range(30):
        tr.update()
    b = tr.sample()
    q = tr.agent.q(b["state"], b["action"], b["goal"])
    assert float(q.detach().max()) < tr.cfg.gamma


def test_in_sample_needs_relabelling():
    with pytest.raises(ConfigError, match="needs hindsight relabelling"):
        preset_config("smoke", algo="coe-ddpg", subgoals="in-sample").validate()


def test_defaults_are_the_paper_form():
    cfg = preset_config("fast")
    assert (cfg.coe.subgoals, cfg.coe.composition, cfg.net.critic_bound, cfg.target_cap) == \
        ("generator", "replace", "one", "none")


def test_expectile_weights_the_composed_rows_and_writes_nothing_into_the_batch(tmp_path):
    tr = _filled(tmp_path, subgoals="in-sample", composition="expectile")
    tr.agent.prepare(tr.sample)
    ag, b = tr.agent, tr.sample()
    keys = set(b)
    y = ag.critic_target(b)
    assert set(b) == keys
    with torch.no_grad():
        q = ag.q_fit(b["state"], b["action"], b["goal"])
        rows = b["has_subgoal"] & ~b["terminal"]
        assert rows.any() and not rows.all()
        w = torch.where(rows, expectile_weights(q, y, tr.cfg.coe.expectile), torch.ones_like(q))
        assert torch.allclose(ag.critic_loss(q, y, b), (w * (q - y) ** 2).mean())
        assert not torch.allclose(ag.critic_loss(q, y, b), ((q - y) ** 2).mean())
    ag.update(b)  # the weighted loss runs


def test_a_tiny_insample_run_learns_with_k4(tmp_path):
    """The named variant ``coe-ddpg-insample`` (HER k = 4) on the small square, seed 0 (where
    DDPG+HER learns too; at this budget both fail on some seeds)."""
    algo, overrides = VARIANTS["coe-ddpg-insample"]
    cfg = preset_config("smoke", algo=algo, her="future", env_kwargs={"half_size": 4.0}, eval_episodes=50)
    cfg = apply_overrides(cfg, overrides)
    tr = Trainer(cfg, tmp_path)
    before = tr.evaluate()
    tr.run()
    best = max(m["eval_success_rate"] for m in tr.state.metrics)
    assert best >= before + 0.25, (before, [m["eval_success_rate"] for m in tr.state.metrics])


@pytest.mark.parametrize("variant", ["coe-dqn-insample", "coe-dqn-bounded"])
def test_dqn_variants_train(tmp_path, variant):
    algo, overrides = VARIANTS[variant]
    cfg = preset_config("smoke", env="coe_mj/ContinuousGridDiscrete-v0", algo=algo, her="future", epochs=1,
                        updates_per_epoch=50, steps_per_epoch=500)
    tr = Trainer(apply_overrides(cfg, overrides), tmp_path)
    tr.run()
    row = tr.state.metrics[-1]
    assert np.isfinite(row["critic_loss"]) and len(row["values"]) == 5
    if cfg.net.critic_bound == "gamma" or "critic_bound=gamma" in overrides:
        b = tr.sample()
        assert float(tr.agent.critic(b["state"], b["goal"]).detach().max()) < cfg.gamma


def test_fused_adam_is_the_default_and_old_configs_keep_the_loop():
    from coe_mj.training.config import TrainConfig

    cfg = preset_config("smoke")
    assert cfg.net.fused_adam
    old = {k: v for k, v in cfg.to_dict().items() if k != "fused_adam"}
    assert TrainConfig.from_dict(old).net.fused_adam is False


@pytest.mark.parametrize("env", ["coe_mj/ContinuousGrid-v0", "PointMaze_UMaze-v3"])
def test_speed_cap_bounds_every_target_and_never_cuts_the_truth(tmp_path, env):
    """``target_cap=speed``: y ≤ γ^(1 + max(0, L(s', g) − slack)), and L never exceeds the true steps
    (so the optimal value γ^(1 + d(s', g)) is under the cap)."""
    from envs.adapter import make_adapter

    a = make_adapter(env)
    rng = np.random.default_rng(0)
    pos, goal = a.sample_positions(rng, 300), a.sample_positions(rng, 300)
    lb, truth = a.reach_steps(pos, goal), a.true_steps(pos, goal)
    ok = truth >= 0
    assert np.all(lb[ok] <= truth[ok]) and np.all(lb >= 0)
    assert np.any(lb[ok] < truth[ok])  # a speed limit, looser than the truth (walls, ramp, diagonals)
    tr = _filled(tmp_path, env_kwargs={"half_size": 4.0}, target_cap="speed", target_cap_slack=0) \
        if env.startswith("coe_mj") else None
    if tr is None:
        return
    tr.agent.prepare(tr.sample)
    b = tr.sample()
    y = tr.agent.capped(torch.ones(len(b["goal"])), b)
    steps = tr.adapter.reach_steps(b["next_achieved"].numpy(), b["goal"].numpy())
    np.testing.assert_allclose(y.numpy(), tr.cfg.gamma ** (1.0 + steps), rtol=1e-6)
    uncapped = tr.agent.critic_target(b)
    assert torch.all(tr.agent.capped(uncapped, b) <= uncapped)
    tr.agent.update(b)


def test_anchored_variant_validates():
    algo, overrides = VARIANTS["coe-ddpg-anchored"]
    cfg = apply_overrides(preset_config("smoke", algo=algo), overrides).validate()
    assert (cfg.target_cap, cfg.coe.composition) == ("speed", "max")
    with pytest.raises(ConfigError, match="unknown target_cap 'x'"):
        apply_overrides(preset_config("smoke"), ["target_cap=x"]).validate()


# ---- clipped double critics (critics=2) ---------------------------------------------------------------
def _twin(tmp_path):
    tr = _filled(tmp_path, critics=2, subgoals="in-sample", composition="max")
    tr.agent.prepare(tr.sample)
    return tr


def test_twin_critic_reads_the_smaller_estimate_everywhere(tmp_path):
    """Every value read (online, target, both COE factors) is ``min(Q_1, Q_2)``; the Bellman target
    is ``γ·min`` of the two target critics' values of ``s'``."""
    from agents.targets import bellman_target

    tr = _twin(tmp_path)
    ag = tr.agent
    with torch.no_grad():  # make the two target critics disagree
        for p in ag.critic_t.members[1].parameters():
            p.add_(0.3 * torch.randn_like(p))
    b = tr.sample()
    s, a, g = b["state"], b["action"], b["goal"]
    each = ag.critic_t.each(s, a, g)
    assert each.shape == (2, len(g)) and (each[0] != each[1]).any()
    torch.testing.assert_close(ag.q_t(s, a, g), each.min(dim=0).values)
    torch.testing.assert_close(ag.q(s, a, g), ag.critic.each(s, a, g).min(dim=0).values)
    with torch.no_grad():
        a_next = ag.actor_t(b["next_state"], g)
        v_next = ag.critic_t.each(b["next_state"], a_next, g).min(dim=0).values
        to_m, from_m, _ = ag.factors(s, a, b["subgoal"], g, b["subgoal_state"])
        torch.testing.assert_close(to_m, ag.critic_t.each(s, a, b["subgoal"]).min(dim=0).values)
        am = ag.actor_t(b["subgoal_state"], g)
        torch.testing.assert_close(from_m, ag.critic_t.each(b["subgoal_state"], am, g).min(dim=0).values)
        bell = bellman_target(b["terminal"], v_next, tr.cfg.gamma)
        y = ag.critic_target(b)
    assert torch.all(y >= bell - 1e-7)  # composition=max: never below the (pessimistic) Bellman target
    single = bellman_target(b["terminal"], ag.critic_t.members[0](b["next_state"], a_next, g), tr.cfg.gamma)
    assert torch.all(bell <= single + 1e-7)  # pessimism: never above one critic's own target


def test_both_twin_critics_fit_the_target(tmp_path):
    """One update moves both critics, and the loss is the sum of their squared errors."""
    from agents.base import squared_error

    tr = _twin(tmp_path)
    ag = tr.agent
    b = tr.sample()
    with torch.no_grad():
        y = ag.capped(ag.critic_target(b), b)
        q = ag.critic.each(b["state"], b["action"], b["goal"])
    expected = sum(float(((q[i] - y) ** 2).mean()) for i in range(2))
    assert float(squared_error(q, y)) == pytest.approx(expected, rel=1e-5)
    before = [[p.detach().clone() for p in c.parameters()] for c in ag.critic.members]
    losses = ag.update(b)
    assert losses["critic_loss"] == pytest.approx(expected, rel=1e-5)
    for c, old in zip(ag.critic.members, before, strict=True):
        assert any(not torch.equal(p, o) for p, o in zip(c.parameters(), old, strict=True))


def test_twin_critic_checkpoint_round_trip(tmp_path):
    tr = _twin(tmp_path)
    for _ in range(5):
        tr.update()
    b = tr.sample()
    fresh = Trainer(tr.cfg, tmp_path / "other").agent
    fresh.load_state_dict(tr.agent.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(fresh.v(b["state"], b["goal"]), tr.agent.v(b["state"], b["goal"]))
        torch.testing.assert_close(fresh.v_t(b["state"], b["goal"]), tr.agent.v_t(b["state"], b["goal"]))


def test_critics_is_checked():
    with pytest.raises(ConfigError, match="critics must be 1 or 2, got 3"):
        apply_overrides(preset_config("smoke"), ["critics=3"]).validate()
    with pytest.raises(ConfigError, match="critics=2 .* algo 'coe-dqn'"):
        preset_config("smoke", env="coe_mj/ContinuousGridDiscrete-v0", algo="coe-dqn", critics=2).validate()
    assert preset_config("fast").net.critics == 1  # the paper's one critic by default


@pytest.mark.parametrize("variant", ["coe-ddpg-insample-twin", "ddpg-twin"])
def test_twin_variants_train(tmp_path, variant):
    algo, overrides = VARIANTS[variant]
    cfg = preset_config("smoke", algo=algo, her="future", epochs=1, updates_per_epoch=50, steps_per_epoch=500)
    tr = Trainer(apply_overrides(cfg, overrides), tmp_path)
    tr.run()
    row = tr.state.metrics[-1]
    assert tr.cfg.net.critics == 2 and np.isfinite(row["critic_loss"]) and len(row["values"]) == 5


# ---- the junction cost (junction=radius) ---------------------------------------------------------------
@pytest.mark.parametrize("env", ["coe_mj/ContinuousGrid-v0", "PointMaze_UMaze-v3"])
def test_the_true_distance_to_a_region_has_a_junction_gap_of_at_most_c(env):
    """Composing the ground truth itself through a subgoal m (second leg from m) undercuts it: the
    junction skips up to the success radius, at least ``c = junction_steps`` steps at top speed (what
    ``junction=radius`` pays) and at most the steps to cover the radius from rest (PointMaze's ramp)."""
    from envs.adapter import make_adapter

    a = make_adapter(env)
    rng = np.random.default_rng(0)
    s, g = a.sample_positions(rng, 3000), a.sample_positions(rng, 3000)
    m = s + rng.uniform(0, 1, (3000, 1)) * (g - s)  # subgoals on the segment (all free on the grid)
    free = a.true_steps(m, g) >= 0
    gap = (a.true_steps(s, g) - a.true_steps(s, m) - a.true_steps(m, g))[free]
    c = a.junction_steps
    if env.startswith("PointMaze"):
        assert c == pytest.approx(a.success_radius / a.step_length) and c > 6
        from_rest = int(a.path_steps(np.array([a.success_radius]))[0])
        assert gap.max() <= from_rest + 1 and from_rest > c
        assert np.mean(gap > 1) > 0.2 and gap.max() > c  # a free junction skips steps here
    else:
        assert c == pytest.approx(a.success_radius / (np.sqrt(2) * a.step_length)) and c < 0.5
        assert gap.max() <= 1  # under a step of rounding on the grid


def test_junction_radius_discounts_every_composed_value(tmp_path):
    from agents.targets import bellman_target

    tr = _filled(tmp_path, subgoals="in-sample", composition="max", junction="radius")
    tr.agent.prepare(tr.sample)
    ag, b = tr.agent, tr.sample()
    assert ag.join == pytest.approx(tr.cfg.gamma ** tr.adapter.junction_steps) and ag.join < 1
    with torch.no_grad():
        to_m, from_m, _ = ag.factors(b["state"], b["action"], b["subgoal"], b["goal"], b["subgoal_state"])
        bell = bellman_target(b["terminal"], ag.v_t(b["next_state"], b["goal"]), tr.cfg.gamma)
        rows = b["has_subgoal"] & ~b["terminal"]
        want = torch.where(rows, torch.maximum(bell, ag.join * to_m * from_m), bell)
        torch.testing.assert_close(ag.critic_target(b), want)
    with pytest.raises(ConfigError, match="unknown junction 'x'"):
        apply_overrides(preset_config("smoke"), ["junction=x"]).validate()


def test_stored_second_factor_reads_the_action_the_episode_took_next(tmp_path):
    from agents.her import following
    from agents.targets import bellman_target

    tr = _filled(tmp_path, env="coe_mj/PointMassGrid-v0", subgoals="in-sample", composition="max",
                 second_factor="stored")
    b = tr.buffer
    idx = np.arange(len(b))
    nxt = following(idx, b, b.episodes)
    ok = nxt >= 0
    assert ok.any() and not ok.all()  # every episode's last stored step has none
    # the next transition of the same episode: one step on, and it starts where this one ended
    assert np.array_equal(b.episode[nxt[ok]], b.episode[idx[ok]])
    assert np.array_equal(b.step[nxt[ok]], b.step[idx[ok]] + 1)
    np.testing.assert_array_equal(b.data["state"][nxt[ok]], b.data["next_state"][idx[ok]])
    assert np.array_equal(following(np.array([-1]), b, b.episodes), [-1])

    tr.agent.prepare(tr.sample)
    ag, batch = tr.agent, tr.sample()
    rows = batch["has_subgoal"]
    assert rows.any() and "subgoal_action" in batch
    with torch.no_grad():
        bell = bellman_target(batch["terminal"], ag.v_t(batch["next_state"], batch["goal"]), tr.cfg.gamma)
        to_m = ag.q_t(batch["state"], batch["action"], batch["subgoal"])
        from_m = ag.q_t(batch["subgoal_state"], batch["subgoal_action"], batch["goal"])  # not μ_t(s'_k, g)
        want = torch.where(rows, torch.maximum(bell, to_m * from_m), bell)
        torch.testing.assert_close(ag.critic_target(batch), want)
        policy = ag.v_t(batch["subgoal_state"], batch["goal"])
        assert not torch.allclose(from_m[rows], policy[rows])  # the two second factors differ
    with pytest.raises(ConfigError, match="needs subgoals='in-sample' or 'mixed'"):
        preset_config("smoke", algo="coe-ddpg", second_factor="stored").validate()
    with pytest.raises(ConfigError, match="unknown second_factor 'x'"):
        apply_overrides(preset_config("smoke"), ["second_factor=x"]).validate()
    assert "second_factor=stored" in VARIANTS["coe-ddpg-insample-stored-junction"][1]


def test_stored_variant_trains_and_resumes_from_its_checkpoint(tmp_path):
    from coe_mj.training.trainer import train

    algo, overrides = VARIANTS["coe-ddpg-insample-stored-junction"]
    cfg = apply_overrides(preset_config("smoke", algo=algo, her="future", epochs=2, updates_per_epoch=50,
                                        steps_per_epoch=500, tensorboard=False), overrides)
    assert cfg.coe.second_factor == "stored" and cfg.coe.junction == "radius" and cfg.net.critics == 1
    train(cfg, tmp_path, stop_after=1)
    s = train(cfg, tmp_path, resume=True)
    assert s["epochs_run"] == 2 and s["updates"] == 100


def _trained(tmp_path, name, **kw):
    cfg = apply_overrides(preset_config("smoke", algo="coe-ddpg", her="future", updates_per_epoch=60,
                                        generator_init_steps=20),
                          ["subgoals=in-sample", "composition=max", "critics=2"]).validate()
    cfg = apply_overrides(cfg, [f"{k}={v}" for k, v in kw.items()]).validate()
    tr = Trainer(cfg, tmp_path / name)
    tr._bar = tqdm(disable=True)
    tr.collect(cfg.exploration_steps, epoch=0, learn=False)
    tr.collect(cfg.steps_per_epoch, epoch=1, learn=True)
    return tr


def test_an_unused_generator_is_not_trained_and_nothing_else_changes(tmp_path):
    """In-sample subgoals: ``generator_training=auto`` skips the Generator's ascent, and every critic
    and actor weight is bit for bit that of ``always`` (the Bellman initialisation still runs, so the
    random draws are the same); ``always`` trains it."""
    auto, always = _trained(tmp_path, "auto"), _trained(tmp_path, "always", generator_training="always")
    assert auto.state.updates == always.state.updates > 0
    for name in ("actor", "critic", "actor_t", "critic_t"):
        a, b = auto.agent.modules()[name].state_dict(), always.agent.modules()[name].state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    g_auto, g_always = auto.agent.generator.state_dict(), always.agent.generator.state_dict()
    assert not all(torch.equal(g_auto[k], g_always[k]) for k in g_auto)
    # auto: the Generator is as its Bellman initialisation left it, and its target equals it
    assert all(torch.equal(g_auto[k], auto.agent.generator_t.state_dict()[k]) for k in g_auto)
    assert "generator_loss" not in auto.update() and "generator_loss" in always.update()


def test_generator_training_is_free_for_reuse_and_old_configs_train_it():
    from coe_mj.training.config import TrainConfig, config_differences

    cfg = preset_config("smoke", algo="coe-ddpg")
    assert cfg.coe.generator_training == "auto"
    old = {k: v for k, v in cfg.to_dict().items() if k != "generator_training"}
    assert TrainConfig.from_dict(old).coe.generator_training == "always"
    assert config_differences(TrainConfig.from_dict(old).to_dict(), cfg.to_dict()) == []
    with pytest.raises(ConfigError, match="generator_training"):
        preset_config("smoke", generator_training="never").validate()


@pytest.mark.parametrize("extra", [[], ["second_factor=stored"], ["critics=1", "composition=replace"]])
def test_the_one_pass_composition_is_the_plain_one_bit_for_bit(tmp_path, extra):
    """COE-DDPG's batched factors (one target-actor and one target-critic pass) against the mixin's
    separate calls, on the recommended variant and its kin: in-sample with and without the Bellman value,
    and through the Generator's subgoal (a state at rest)."""
    from agents.coe import COEMixin

    algo, sets = VARIANTS["coe-ddpg-insample-twin-junction"]
    cfg = apply_overrides(preset_config("smoke", algo=algo, her="future"), [*sets, *extra]).validate()
    tr = Trainer(cfg, tmp_path)
    tr._bar = tqdm(disable=True)
    tr.collect(2000, epoch=0, learn=False)
    ag = tr.agent
    for _ in range(5):
        b = tr.sample()
        s, a, g = b["state"], b["action"], b["goal"]
        m = ag.generator_t(s, ag.features(a), g)
        calls = [(s, a, b["subgoal"], g, b["subgoal_state"], b.get("subgoal_action"), b["next_state"]),
                 (s, a, b["subgoal"], g, b["subgoal_state"], b.get("subgoal_action"), None),
                 (s, a, m, g, None, None, None), (b["next_state"], a, m, g, None, None, b["next_state"])]
        with torch.no_grad():
            for args in calls:
                fused, plain = ag.factors(*args), COEMixin.factors(ag, *args)
                for x, y in zip(fused, plain, strict=True):
                    assert (x is None and y is None) or torch.equal(x, y)
            y = ag.critic_target(b)
        assert y.shape == (cfg.batch_size,) and torch.all((y > 0) & (y <= cfg.gamma))


# ---- the layer-normalised critic (critic_layer_norm) ----------------------------------------------------
def test_layer_normalised_critic_normalises_every_hidden_layer_of_both_twins(tmp_path):
    tr = _filled(tmp_path, critics=2, subgoals="in-sample", composition="max", critic_layer_norm=True)
    b = tr.sample()
    x = torch.cat([b["state"], b["action"], b["goal"]], -1)
    for critic in tr.agent.critic.members:
        norms = [m for m in critic.net if isinstance(m, torch.nn.LayerNorm)]
        assert len(norms) == tr.cfg.net.critic_layers  # one after each hidden layer's ReLU
        h = x
        for m in critic.net[:-1]:  # the layers before the output: each LayerNorm's output is unit-scaled
            h = m(h)
            if isinstance(m, torch.nn.LayerNorm):  # gain 1, bias 0 at initialisation
                torch.testing.assert_close(h.mean(-1), torch.zeros(len(h)), atol=1e-5, rtol=0)
                torch.testing.assert_close(h.var(-1, unbiased=False), torch.ones(len(h)), atol=1e-3, rtol=0)
    plain = _filled(tmp_path / "plain", critics=2, subgoals="in-sample", composition="max")
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in plain.agent.critic.modules())  # the default
    for _ in range(5):  # it trains, both twins and the target copy, and stays inside (0, 1) (smoke's bound)
        tr.update()
    q = tr.agent.critic.each(b["state"], b["action"], b["goal"])
    assert torch.isfinite(q).all() and (q > 0).all() and (q < 1).all()
    assert any(isinstance(m, torch.nn.LayerNorm) for m in tr.agent.critic_t.modules())


def test_critic_layer_norm_is_checked():
    assert preset_config("fast").net.critic_layer_norm is False  # the paper's network by default
    with pytest.raises(ConfigError, match="for the dense critic .* critic_arch 'mrn'"):
        preset_config("smoke", critic_layer_norm=True, critic_arch="mrn").validate()
    with pytest.raises(ConfigError, match="critic_layer_norm=true .* algo 'qrl'"):
        preset_config("smoke", algo="qrl", critic_layer_norm=True).validate()
    with pytest.raises(ConfigError, match="critic_layer_norm must be true or false, got 'yes'"):
        preset_config("smoke", critic_layer_norm="yes").validate()
    cfg = apply_overrides(preset_config("smoke"), ["critic_layer_norm=true"])
    assert cfg.net.critic_layer_norm is True
