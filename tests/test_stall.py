"""Stall escapes (#24, ``stall_escape_steps``): uniform actions exactly where a collecting episode's
achieved goal has stayed put over the window, for the given number of steps, and nowhere else."""

import numpy as np
import pytest
from tqdm import tqdm

from coe_base.errors import ConfigError
from coe_mj.training.config import preset_config
from coe_mj.training.stall import StallEscape
from coe_mj.training.trainer import Trainer


def test_a_stall_is_seen_after_the_window_and_escaped_for_the_given_steps():
    esc = StallEscape(n=2, goal_dim=2, action_dim=2, window=5, distance=0.1, steps=3)
    rest, masks = np.zeros(2), []
    for t in range(14):
        # episode 0: at rest for 9 steps, then moving 1 a step (as an escape would move it); episode 1: moving
        pos0 = rest if t < 9 else np.array([t - 7.0, 0.0])
        masks.append(esc.escaping(np.stack([pos0, np.array([t, 0.05 * t])]))[0])
    masks = np.array(masks)
    # episode 0: no judgement before 5 positions; stalled at step 5 -> uniform at 5, 6, 7; at step 8
    # the stall is seen again (its last 5 positions are all at rest) -> 8, 9, 10; then it has moved
    assert masks[:, 0].tolist() == [False] * 5 + [True] * 6 + [False] * 3
    assert not masks[:, 1].any()  # always moving: never stalled
    esc.restart(np.array([True, False]))  # a new episode: no history, no escape left
    assert not esc.escaping(np.zeros((2, 2)))[0].any()
    # within the distance is still a stall; a step of the distance itself is not
    near = StallEscape(n=2, goal_dim=2, action_dim=2, window=2, distance=0.1, steps=1)
    for t in range(3):
        out, _ = near.escaping(np.array([[0.09 * (t % 2), 0.0], [0.1 * (t % 2), 0.0]]))
    assert out.tolist() == [True, False]


@pytest.mark.parametrize("kind", ["held", "uniform"])
def test_collected_escapes_are_random_and_counted(tmp_path, kind):
    """The untrained deterministic policy heads one way and comes to rest (the smoke grid's episodes
    are 50 steps, so a short window): with escapes on, the actions that leave the policy's own are
    exactly the counted escapes, uniform on the action box, one draw per escape when ``held`` and per
    step when ``uniform``; with them off, every action is the policy's (``test_her`` checks that)."""
    cfg = preset_config("smoke", exploration_noise=0.0, stall_escape_steps=10, stall_window=5,
                        stall_distance=0.5, stall_escape_action=kind)
    tr = Trainer(cfg, tmp_path)
    tr._bar = tqdm(disable=True)
    stats = tr.collect(3000, epoch=0, learn=False)
    rows = slice(tr.buffer.size)
    taken = tr.buffer.data["action"][rows]
    own = tr.agent.act(tr.buffer.data["state"][rows], tr.buffer.data["goal"][rows])
    left = np.abs(taken - own).max(-1) > 1e-6
    assert 0 < stats["behaviour"]["stall_escape_fraction"] < 1
    assert left.sum() == round(stats["behaviour"]["stall_escape_fraction"] * 3000)
    assert np.all(np.abs(taken[left]) <= 1.0) and taken[left].std() > 0.4  # uniform on [-1, 1]: 0.58
    draws = len(np.unique(taken[left], axis=0))
    if kind == "uniform":
        assert draws == left.sum()
    else:  # escapes of at most 10 steps (an episode's end cuts one short), one action each
        assert left.sum() / 10 <= draws < left.sum() / 2


def test_bad_stall_settings_are_named():
    with pytest.raises(ConfigError, match="stall_window >= 1"):
        preset_config("smoke", stall_escape_steps=5, stall_window=0).validate()
    with pytest.raises(ConfigError, match="stall_distance > 0"):
        preset_config("smoke", stall_distance=-0.1).validate()
    with pytest.raises(ConfigError, match="stall_escape_action"):
        preset_config("smoke", stall_escape_action="gaussian").validate()
    with pytest.raises(ConfigError, match="stall_escape_steps is for continuous actions"):
        preset_config("smoke", algo="dqn", env="coe_mj/ContinuousGridDiscrete-v0",
                      stall_escape_steps=5).validate()


def test_escaping_policy_holds_a_random_heading_only_where_the_ball_rests():
    """At act time (``escaping_policy``): the policy's own action until the window shows a stall, then
    ``steps`` copies of one uniform heading inside the action box, then the policy again or, still at
    rest, a fresh heading; a moving slot keeps its policy; the same seed gives the same escapes."""
    from coe_mj.training.stall import escaping_policy
    from envs.adapter import make_adapter

    a = make_adapter("coe_mj/ContinuousGrid-v0")

    def pushing(states, goals):
        return np.full((len(states), a.action_dim), 0.25)

    def run(seed):
        act = escaping_policy(pushing, a, 2, steps=4, rng=np.random.default_rng(seed), window=3)
        out = []
        for t in range(11):  # slot 0 at rest, slot 1 moving a cell a step
            states = np.array([[1.0, 1.0], [1.0 + t, 1.0]])
            out.append(act(states, np.zeros((2, 2))))
        return np.array(out)

    acts = run(0)
    assert (acts[:3] == 0.25).all() and (acts[:, 1] == 0.25).all()
    held = acts[3:7, 0]
    assert (held == held[0]).all() and not np.allclose(held[0], 0.25)
    assert (held[0] >= a.action_low).all() and (held[0] <= a.action_high).all()
    assert (acts[7:, 0] != held[0]).all()  # still at rest after the escape: a new heading at once
    assert np.array_equal(acts, run(0)) and not np.array_equal(acts, run(1))
    act = escaping_policy(pushing, a, 2, steps=1, rng=np.random.default_rng(0), window=3)
    for t in range(6):
        act(np.array([[1.0, 1.0], [1.0 + t, 1.0]]), np.zeros((2, 2)))
    assert act.escapes_begun.tolist() == [3, 0]  # at rest from the third step on: one escape a step
    with pytest.raises(ValueError, match="kind"):
        escaping_policy(pushing, a, 2, steps=4, rng=np.random.default_rng(0), kind="sideways")


def test_evaluation_escapes_log_their_own_numbers_and_leave_training_as_it_is(tmp_path):
    """``eval_stall_escape_steps``: every evaluation also scores the fixed set with act-time escapes
    (``eval_escape_*``, a rate in [0, 1], escapes counted per episode), drawn from their own generator:
    two epochs on the continuous gridworld give the same losses, evaluations and weights with and
    without them; the config check treats the field as logging only."""
    import torch

    from coe_mj.training.config import config_differences

    def train(folder, **kw):
        cfg = preset_config("smoke", epochs=2, steps_per_epoch=300, updates_per_epoch=50,
                            exploration_noise=0.0, tensorboard=False, **kw)
        tr = Trainer(cfg, tmp_path / folder)
        tr.run()
        return tr

    plain, escaped = train("plain"), train("escaped", eval_stall_escape_steps=10, stall_window=5,
                                         stall_distance=0.5)
    assert plain.cfg.experimental.eval_stall_escape_steps == 0
    for a, b in zip(plain.state.metrics, escaped.state.metrics, strict=True):
        same = {k for k in a if k not in ("wall_seconds", "steps_per_second", "updates_per_second")}
        assert {k: a[k] for k in same} == {k: b[k] for k in same}
        assert 0.0 <= b["eval_escape_success_rate"] <= 1.0 and b["eval_escapes_per_episode"] >= 0.0
        assert not any(k.startswith("eval_escape") for k in a)
    assert any(r["eval_escapes_per_episode"] > 0 for r in escaped.state.metrics)  # escapes did happen
    for x, y in zip(plain.agent.state_dict()["actor"].values(), escaped.agent.state_dict()["actor"].values(),
                    strict=True):
        assert torch.equal(x, y)
    saved = plain.cfg.to_dict()
    assert config_differences(saved, {**saved, "eval_stall_escape_steps": 40}) == []
    with pytest.raises(ConfigError, match="eval_stall_escape_steps must be an integer >= 0"):
        preset_config("smoke", eval_stall_escape_steps=-1).validate()
    with pytest.raises(ConfigError, match="eval_stall_escape_steps is for continuous actions"):
        preset_config("smoke", algo="dqn", env="coe_mj/ContinuousGridDiscrete-v0",
                      eval_stall_escape_steps=5).validate()


def test_across_turns_the_push_a_quarter_turn_to_the_edge_of_the_box():
    """``across``: each row's push turned ±90° (perpendicular to it), scaled to the box's edge, both
    sides drawn; no push: a uniform draw; actions of more than 2 dimensions are refused, and so is the
    setting on a robot env."""
    from coe_mj.training.stall import across

    low, high = -np.ones(2), np.ones(2)
    push = np.array([[1.0, 1.0], [0.3, -1.0], [-1.0, 0.0]] * 20)
    out = across(push, low, high, np.random.default_rng(0))
    np.testing.assert_allclose((out * push).sum(-1), 0.0, atol=1e-12)  # perpendicular
    np.testing.assert_allclose(np.abs(out).max(-1), 1.0)  # at the edge of the box
    first = out[::3, 0]
    assert (first > 0).any() and (first < 0).any()  # both sides
    still = across(np.zeros((4, 2)), low, high, np.random.default_rng(0))
    assert np.all(np.abs(still) <= 1.0) and len(np.unique(still, axis=0)) == 4
    box = across(np.array([[3.0, 2.0]]), np.array([0.0, 0.0]), np.array([4.0, 2.0]), np.random.default_rng(1))
    assert np.isclose(abs(box[0, 0] - 2.0) / 2.0, 1.0) or np.isclose(abs(box[0, 1] - 1.0), 1.0)
    with pytest.raises(ValueError, match="2-D"):
        across(np.ones((1, 4)), -np.ones(4), np.ones(4), np.random.default_rng(0))
    with pytest.raises(ConfigError, match="across"):
        preset_config("smoke", env="FetchReach-v4", stall_escape_action="across").validate()
