"""Property-based tests (hypothesis): env invariants for every env id, the adapter's goal<->state round
trip, HER relabelling invariants, and a fuzz of the CLI (exit 0 or 2, never a traceback).

Budgets are set for this 2-core machine: a few dozen examples per property, no deadline (MuJoCo steps
and env construction vary in time)."""

from __future__ import annotations

import os
import shlex

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envs.adapter import POINTMAZE_IDS, POINTMAZE_RADIUS, SUPPORTED_IDS, make_adapter
from envs.robots import ROBOT_IDS

#: the families whose state starts with the goal (the robots': tests/test_robots.py)
GOAL_IS_STATE = [i for i in SUPPORTED_IDS if i not in ROBOT_IDS]

# derandomize: the same examples on every run, so CI is never red by chance (set COE_MJ_FUZZ_EXAMPLES
# high to search further by hand)
FAST = settings(max_examples=12, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
SEEDS = st.integers(min_value=0, max_value=2**31 - 1)
_ENVS: dict[str, object] = {}


def env_of(env_id):
    """One env per id for the whole module: ``reset(seed=...)`` must make its history irrelevant."""
    if env_id not in _ENVS:
        _ENVS[env_id] = (make_adapter(env_id), make_adapter(env_id).make_env())
    return _ENVS[env_id]


def radius(env_id):
    return POINTMAZE_RADIUS if env_id in POINTMAZE_IDS else 0.5


def rollout(env, seed, action_seed, steps):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(action_seed)
    out = [obs]
    for _ in range(steps):
        a = env.action_space.sample()
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", GOAL_IS_STATE)
@FAST
@given(seed=SEEDS, action_seed=SEEDS)
def test_env_invariants(env_id, seed, action_seed):
    _, env = env_of(env_id)
    first, *steps = rollout(env, seed, action_seed, 15)
    space = env.observation_space
    for obs in [first] + [s[0] for s in steps]:
        for key in ("observation", "achieved_goal", "desired_goal"):
            assert space[key].contains(obs[key].astype(space[key].dtype)), (key, obs[key])
    for obs, r, term, _, info in steps:
        ach, des = obs["achieved_goal"], obs["desired_goal"]
        assert r == env.unwrapped.compute_reward(ach, des, info)
        dist = float(np.linalg.norm(ach - des))
        success = dist <= radius(env_id) if env_id in POINTMAZE_IDS else dist < radius(env_id)
        assert bool(info.get("is_success", info.get("success", term))) == success == (r == 1.0)
        assert term == success  # episodic goals: reaching the goal ends the episode
    # the same seeds give the same trajectory, whatever the env did before
    again = rollout(env, seed, action_seed, 15)
    np.testing.assert_array_equal(first["observation"], again[0]["observation"])
    assert len(again) == len(steps) + 1
    for a, b in zip(steps, again[1:], strict=True):
        np.testing.assert_array_equal(a[0]["observation"], b[0]["observation"])
        assert a[1:4] == b[1:4]


@pytest.mark.parametrize("env_id", [i for i in GOAL_IS_STATE if i not in POINTMAZE_IDS])
@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4), action_seed=SEEDS)
def test_a_batch_slot_equals_the_single_env(env_id, seed, n, action_seed):
    adapter, env = env_of(env_id)
    batch = adapter.make_batch(n)
    bobs = batch.reset(seed=seed)
    slot = int(np.random.default_rng(action_seed).integers(n))
    obs, _ = env.reset(seed=seed + slot)
    np.testing.assert_allclose(bobs["observation"][slot], obs["observation"], rtol=0, atol=1e-12)
    env.action_space.seed(action_seed)
    for _ in range(10):
        a = env.action_space.sample()
        actions = np.stack([a] * n)
        bobs, br, bterm, btrunc, _ = batch.step(actions)
        obs, r, term, trunc, _ = env.step(a)
        np.testing.assert_allclose(bobs["observation"][slot] if not (term or trunc) else obs["observation"],
                                   obs["observation"], rtol=0, atol=1e-9)
        assert (br[slot], bterm[slot], btrunc[slot]) == (r, term, trunc)
        if term or trunc:
            break


@pytest.mark.parametrize("env_id", GOAL_IS_STATE)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(data=st.data())
def test_goal_to_state_round_trip(env_id, data):
    adapter, _ = env_of(env_id)
    u = np.array(data.draw(st.lists(st.floats(0, 1), min_size=adapter.goal_dim, max_size=adapter.goal_dim)))
    goal = adapter.goal_low + u * (adapter.goal_high - adapter.goal_low)
    state = adapter.goal_to_state(goal[None])
    assert state.shape == (1, adapter.state_dim)
    np.testing.assert_array_equal(adapter.state_to_goal(state)[0], goal)
    assert np.all(state[0, adapter.goal_dim:] == 0)  # the subgoal's state is at rest


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=SEEDS, lengths=st.lists(st.integers(1, 12), min_size=1, max_size=8),
       capacity=st.integers(8, 60), strategy=st.sampled_from(["future", "final", "episode"]))
def test_her_relabelling_invariants(seed, lengths, capacity, strategy):

    from agents.her import apply_relabel, relabel
    from agents.replay import ReplayBuffer

    adapter, env = env_of("coe_mj/ContinuousGrid-v0")
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(capacity, adapter.state_dim, adapter.action_dim, adapter.goal_dim, track_episodes=True)
    last_step = {}
    for ep, n in enumerate(lengths):  # episodes one after another, overwriting the oldest in the ring
        for t in range(n):
            s = rng.uniform(-5, 5, (1, 2))
            s2 = s + rng.uniform(-1, 1, (1, 2))
            g = rng.uniform(-5, 5, (1, 2))
            a = rng.uniform(-1, 1, (1, 2))
            buf.add(s, a, s2, g, s2, adapter.success(s2, g), np.array([ep]), np.array([t]))
            last_step[ep] = t
    idx = rng.integers(0, len(buf), 64)
    chosen, mask = relabel(idx, buf, buf.episodes, strategy, 4, rng)
    assert np.array_equal(mask, chosen >= 0)
    for i, j in zip(idx[mask], chosen[mask], strict=True):
        assert buf.episode[j] == buf.episode[i]  # the goal comes from the same episode
        if strategy == "future":
            assert buf.step[j] >= buf.step[i]
        if strategy == "final":
            assert buf.step[j] == last_step[int(buf.episode[i])]
    batch = apply_relabel(buf.arrays(idx), buf, chosen, mask, adapter.success)
    goal = batch["goal"]
    np.testing.assert_array_equal(goal[mask], buf.data["next_achieved"][chosen[mask]])
    reward = env.unwrapped.compute_reward(batch["next_achieved"], goal, None)
    terminal = batch["terminal"]
    assert np.array_equal(terminal[mask], reward[mask] == 1.0)  # a relabelled row's reward: compute_reward
    assert np.array_equal(terminal[~mask], buf.terminal[idx[~mask]])  # the others keep what was stored
    assert batch["terminal"].dtype == np.bool_


# ---- CLI fuzz -------------------------------------------------------------------------------------
class _Reached(Exception):
    """The arguments passed validation and the command's work would start here (stubbed out)."""


VALUES = ["0", "1", "2", "3", "-1", "7", "100000", "0.5", "1.5", "-0.1", "nan", "inf", "1e9", "abc", "",
          "x=1", "hidden=0", "epochs=-1", "nope=2", "her=future", "{", "[1,2]", "2,x", "1,2", "/no/such",
          "coe_mj/ContinuousGrid-v0", "PointMaze_UMaze-v3", "Nope-v0", "ddpg", "coe-ddpg", "coe-dqn",
          "smoke", "random", "serpentine", "cpu", "cuda", "zero", "grounded", "ddpg,coe-ddpg", "-5",
          'env_kwargs={"half_size": -1}', "env_kwargs=3", "seed=1.5", "noise_std=abc", "1,1", "0,0,0",
          "localhost:1", "spec.toml", "--", "-x"]


def _subcommands():
    from coe_mj.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    out = {}
    for name, p in sub.choices.items():
        inner = [a for a in p._actions if a.__class__.__name__ == "_SubParsersAction"]
        for kind, q in (inner[0].choices.items() if inner else [(None, p)]):  # coe-mj audit KIND
            opts = [s for a in q._actions for s in a.option_strings if s not in ("-h", "--help")]
            positional = any(not a.option_strings for a in q._actions)
            out[name if kind is None else f"{name} {kind}"] = (sorted(opts), positional)
    return out


SUBCOMMANDS = _subcommands()


@pytest.fixture
def stubbed(monkeypatch, tmp_path):
    """The commands' heavy work (training, rendering, sweeps, the tabular run) replaced by a stub that
    says the arguments got through; everything before it (parsing, validation) runs for real."""
    import coe_mj.cli
    import coe_mj.experiments.audit_composition
    import coe_mj.experiments.audit_policy
    import coe_mj.experiments.cap_gap
    import coe_mj.experiments.compare
    import coe_mj.experiments.demo
    import coe_mj.experiments.evaluate
    import coe_mj.experiments.planning
    import coe_mj.experiments.site
    import coe_mj.experiments.sweep
    import coe_mj.experiments.table2
    import coe_mj.tabular.table1
    import coe_mj.training.trainer
    import coe_mj.training.video

    def reached(*a, **k):
        raise _Reached

    # the demo's runs as a whole: its second run trains in a spawned process, out of a stub's reach
    for mod, name in ((coe_mj.experiments.demo, "_demo_runs"),
                      (coe_mj.training.trainer, "train"), (coe_mj.training.video, "record_video"),
                      (coe_mj.experiments.sweep, "run_sweep"), (coe_mj.tabular.table1, "run_table1"),
                      (coe_mj.experiments.compare, "run_jobs"), (coe_mj.experiments.table2, "run_all"),
                      (coe_mj.experiments.evaluate, "evaluate_policy"), (coe_mj.experiments.site, "outputs"),
                      (coe_mj.experiments.audit_policy, "audit"),
                      (coe_mj.experiments.planning, "train_all"),
                      (coe_mj.experiments.planning, "run_summary"),
                      (coe_mj.experiments.audit_composition, "audit"),
                      (coe_mj.experiments.cap_gap, "cap_gaps")):
        monkeypatch.setattr(mod, name, reached)
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
@settings(max_examples=int(os.environ.get("COE_MJ_FUZZ_EXAMPLES", 150)), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_cli_fuzz_never_a_traceback(stubbed, capsys, command, data):
    from coe_mj.cli import main

    opts, positional = SUBCOMMANDS[command]
    args = command.split()
    if positional and data.draw(st.booleans()):
        args.append(data.draw(st.sampled_from(["/no/such", "runs", "", "-"])))
    for _ in range(data.draw(st.integers(0, 4 if opts else 0))):  # cap-gap: runs only
        args.append(data.draw(st.sampled_from(opts)))
        if data.draw(st.booleans()):
            args.append(data.draw(st.sampled_from(VALUES)))
    try:
        rc = main(args)
    except SystemExit as e:  # argparse: --help (0), bad syntax (2)
        rc = e.code
    except _Reached:
        rc = 0
    err = capsys.readouterr().err
    assert rc in (0, 2), (shlex.join(args), rc, err)
    assert "Traceback" not in err, shlex.join(args)
    if rc == 2:
        assert err.strip() and len(err.strip().splitlines()) == 1, (shlex.join(args), err)
