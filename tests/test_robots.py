"""The robot families through the adapter (envs/robots.py): FetchReach-v4, FetchPush-v4, AntMaze_UMaze-v5.

Each id: the adapter's state, goal and reward agree with the env; success terminates; the state a
subgoal stands for is valid (inside the observation space, the redundant entries consistent, at rest);
FetchReach's ground truth against brute force; a smoke training run per algo; SB3's HerReplayBuffer
takes the env unchanged; the subgoal marker is drawn offscreen.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from coe_base.errors import ConfigError
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import train
from envs.adapter import make_adapter
from envs.distances import box_steps, cube_steps
from envs.robots import ANTMAZE_IDS, FETCH_IDS, PUSH_BEHIND, ROBOT_IDS, velocity_slices


@pytest.fixture(scope="module", params=ROBOT_IDS)
def robot(request):
    adapter = make_adapter(request.param)
    env = adapter.make_env()
    yield adapter, env
    env.close()


def env_reward(adapter, env, achieved, desired):
    """The env's own reward on the adapter's 0/1 scale (Fetch's is -1/0)."""
    r = np.asarray(env.unwrapped.compute_reward(achieved, desired, {}), dtype=np.float64)
    return r + 1.0 if adapter.env_id in FETCH_IDS else r


def test_state_goal_and_reward_agree_with_the_env(robot):
    adapter, env = robot
    env.action_space.seed(0)
    obs, _ = env.reset(seed=3)
    for _ in range(30):
        s = adapter.state(obs)
        assert s.shape == (adapter.state_dim,)
        np.testing.assert_array_equal(adapter.state_to_goal(s), obs["achieved_goal"])
        if adapter.env_id in ANTMAZE_IDS:  # the state is [x, y, observation]
            np.testing.assert_array_equal(s[2:], obs["observation"])
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        ach, des = adapter.achieved(obs), adapter.goal(obs)
        assert adapter.reward(ach, des) == env_reward(adapter, env, ach, des)
        assert term == bool(info.get("is_success", info.get("success"))) == bool(adapter.success(ach, des))
        if term or trunc:
            break
    # the success radius at its edge, against the env's reward (Fetch strict < 0.05, AntMaze <= 0.45)
    r, g = adapter.success_radius, adapter.goal_low + 0.0
    for dist in (r - 1e-6, r, r + 1e-6):
        ag = g.copy()
        ag[0] += dist
        assert adapter.reward(ag, g) == env_reward(adapter, env, ag, g), (adapter.env_id, dist)


def test_reaching_the_goal_terminates_the_episode():
    adapter = make_adapter("FetchReach-v4")
    env = adapter.make_env()
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, r, term, trunc, info = env.step(adapter.straight_action(adapter.state(obs), adapter.goal(obs)))
        if term or trunc:
            break
    assert term and info["is_success"] == 1.0 and r == 0.0  # Fetch's reward: 0 on success
    raw = adapter.make_env(episodic=False)  # the native task never terminates
    obs, _ = raw.reset(seed=0)
    for _ in range(20):
        obs, _, term, _, info = raw.step(adapter.straight_action(adapter.state(obs), adapter.goal(obs)))
        assert not term
    assert info["is_success"] == 1.0


def test_antmaze_success_terminates_and_is_reported():
    adapter = make_adapter("AntMaze_UMaze-v5")
    env = adapter.make_env()
    obs, _ = env.reset(seed=0)
    ant = env.unwrapped.ant_env
    qpos, qvel = ant.data.qpos.copy(), ant.data.qvel.copy()
    qpos[:2] = obs["desired_goal"]  # the torso onto the goal
    ant.set_state(qpos, qvel * 0)
    obs, r, term, _, info = env.step(np.zeros(adapter.action_dim))
    assert adapter.success(adapter.achieved(obs), adapter.goal(obs))
    assert term and info["success"] and r == 1.0
    batch = adapter.make_batch(1)
    batch.reset(seed=0)
    _, _, bterm, _, binfo = batch.step(np.zeros((1, adapter.action_dim)))
    assert binfo["success"].tolist() == bterm.tolist()


def test_subgoal_state_is_valid(robot):
    adapter, env = robot
    rng = np.random.default_rng(0)
    m = rng.uniform(adapter.goal_low, adapter.goal_high, size=(64, adapter.goal_dim))
    g = rng.uniform(adapter.goal_low, adapter.goal_high, size=(64, adapter.goal_dim))
    ms = adapter.goal_to_state(m, toward=g)
    assert ms.shape == (64, adapter.state_dim)
    np.testing.assert_array_equal(adapter.state_to_goal(ms), m)
    for sl in velocity_slices(adapter.env_id):  # at rest
        assert np.all(ms[:, sl] == 0.0)
    obs_part = ms[:, 2:] if adapter.env_id in ANTMAZE_IDS else ms
    space = env.observation_space["observation"]
    assert all(space.contains(o.astype(space.dtype)) for o in obs_part)
    # torch gives the same states (the COE target builds them from tensors)
    t = adapter.goal_to_state(torch.as_tensor(m), toward=torch.as_tensor(g)).numpy()
    np.testing.assert_allclose(t, ms, rtol=0, atol=1e-12)
    obs, _ = env.reset(seed=0)
    rest = adapter.state(obs)
    if adapter.env_id == "FetchPush-v4":
        grip, obj, rel = ms[:, 0:3], ms[:, 3:6], ms[:, 6:9]
        np.testing.assert_allclose(rel, obj - grip, atol=1e-12)  # the redundant entries agree
        # the gripper sits PUSH_BEHIND from the object, at its height, on the side away from the goal
        np.testing.assert_allclose(np.linalg.norm(grip - obj, axis=-1), PUSH_BEHIND, atol=1e-9)
        np.testing.assert_allclose(grip[:, 2], obj[:, 2], atol=1e-12)
        away = np.einsum("ij,ij->i", (grip - obj)[:, :2], (g - m)[:, :2])
        assert np.all(away < 0)
        above = adapter.goal_to_state(m[:1])  # no goal: the gripper above the object
        np.testing.assert_allclose(above[0, 0:3], m[0] + [0, 0, PUSH_BEHIND], atol=1e-12)
        np.testing.assert_array_equal(ms[:, 9:11], np.broadcast_to(rest[9:11], (64, 2)))  # fingers
    elif adapter.env_id == "FetchReach-v4":
        np.testing.assert_array_equal(ms[:, 3:5], np.broadcast_to(rest[3:5], (64, 2)))
    else:  # the ant's reset pose: torso 0.75 up, upright, joints at 0
        np.testing.assert_allclose(ms[:, 2:15], np.broadcast_to(rest[2:15], (64, 13)), atol=1e-12)
        assert ms[0, 2] == pytest.approx(0.75) and ms[0, 3] == pytest.approx(1.0)


def test_goal_box_contains_the_env_goals(robot):
    adapter, env = robot
    for seed in range(15):
        obs, _ = env.reset(seed=seed)
        g = adapter.goal(obs)
        assert np.all(g >= adapter.goal_low - 1e-9) and np.all(g <= adapter.goal_high + 1e-9), g


def test_cube_steps_is_box_steps_in_2d_and_brute_force_in_3d():
    rng = np.random.default_rng(1)
    delta = rng.uniform(-6, 6, size=(2000, 2))
    for strict in (True, False):
        np.testing.assert_array_equal(cube_steps(delta, 0.5, 1.0, strict), box_steps(delta, 0.5, 1.0, strict))
    # 3-D: the fewest n with the cube p ± 0.05 n within 0.05 of the goal, by stepping n up one at a time
    delta = rng.uniform(-0.3, 0.3, size=(500, 3))
    got = cube_steps(delta, 0.05, 0.05)
    for d, n in zip(delta, got, strict=True):
        k = 0
        while np.linalg.norm(np.maximum(np.abs(d) - 0.05 * k, 0)) >= 0.05:
            k += 1
        assert n == k


def test_fetchreach_truth_bounds_the_straight_policy():
    """No policy beats the lower bound: the straight-line controller's steps to success are >= d."""
    adapter = make_adapter("FetchReach-v4")
    env = adapter.make_env()
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        d = int(adapter.true_steps(adapter.achieved(obs), adapter.goal(obs)))
        for t in range(1, 51):  # noqa: B007  (t is read after the loop)
            obs, _, term, _, _ = env.step(adapter.straight_action(adapter.state(obs), adapter.goal(obs)))
            if term:
                break
        assert term and t >= d, (seed, t, d)


def test_no_truth_families_refuse_diagnostics_and_the_speed_cap():
    for env_id in ("FetchPush-v4", "AntMaze_UMaze-v5"):
        cfg = preset_config("smoke", env=env_id)
        assert cfg.value_diagnostics is False
        with pytest.raises(ConfigError, match="no ground-truth distance"):
            preset_config("smoke", env=env_id, value_diagnostics=True).validate()
        with pytest.raises(ConfigError, match="target_cap"):
            preset_config("smoke", env=env_id, target_cap="speed").validate()
        with pytest.raises(ConfigError, match="no ground-truth distance"):
            make_adapter(env_id).true_steps(np.zeros(2), np.ones(2))


@pytest.mark.parametrize("env_id", ROBOT_IDS)
@pytest.mark.parametrize("algo", ["ddpg", "coe-ddpg"])
def test_smoke_training_runs(tmp_path, env_id, algo):
    cfg = preset_config("smoke", env=env_id, algo=algo, epochs=1, tensorboard=False)
    summary = train(cfg, tmp_path / "run")
    assert summary["epochs_run"] == 1 and summary["updates"] > 0
    assert 0.0 <= summary["final_eval_success_rate"] <= 1.0
    assert (tmp_path / "run" / "checkpoint.pt").exists()


@pytest.mark.slow  # ~19 s; FetchReach's smoke runs stay in CI
def test_ddpg_her_learns_fetchreach(tmp_path):
    """It actually learns through the adapter: DDPG+HER reaches most goals of the evaluation set after
    3,000 env steps (a straight-line controller reaches all of them; the random policy of epoch 0 about
    a quarter)."""
    cfg = preset_config("fast", env="FetchReach-v4", algo="ddpg", epochs=1, eval_episodes=20,
                        exploration_steps=1_000, tensorboard=False)
    summary = train(cfg, tmp_path / "run")
    assert summary["env_steps"] == 3_000 and summary["final_eval_success_rate"] >= 0.8, summary


@pytest.mark.parametrize("env_id", ROBOT_IDS)
def test_sb3_her_replay_buffer_takes_the_env_unchanged(env_id):
    from stable_baselines3 import TD3, HerReplayBuffer

    env = make_adapter(env_id).make_env(episodic=False)
    model = TD3("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
                learning_starts=10_000, buffer_size=5_000, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32]})
    model.learn(total_timesteps=120)
    assert model.replay_buffer.size() > 0


@pytest.mark.parametrize("env_id", ROBOT_IDS)
def test_subgoal_marker_is_drawn_offscreen(env_id):
    adapter = make_adapter(env_id)
    env = adapter.make_env(render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    plain = env.render().astype(int)
    shift = np.array([0.05, 0.05, 0.1]) if adapter.goal_dim == 3 else np.array([0.5, 0.5])
    adapter.set_subgoal(env, adapter.state_to_goal(adapter.state(obs)) + shift)
    marked = env.render().astype(int)
    assert plain.shape[-1] == 3 and (np.abs(marked - plain).sum(-1) > 30).sum() > 50
    adapter.set_subgoal(env, None)
    np.testing.assert_array_equal(env.render(), plain)
    env.close()


@pytest.mark.parametrize("env_id", ROBOT_IDS)
def test_video_renders_offscreen(tmp_path, env_id, monkeypatch):
    import envs.robots
    from coe_mj.training.video import record_video

    if env_id in ANTMAZE_IDS:  # a 700-step episode renders for ~40 s: 30 steps show the same path
        raw = envs.robots.make_raw
        monkeypatch.setattr(envs.robots, "make_raw", lambda *a, **k: raw(*a, max_episode_steps=30, **k))
    out = record_video(env_id, "random", episodes=1, out=tmp_path / "robot.mp4", progress=False)
    assert (tmp_path / "robot.mp4").stat().st_size > 0 and out["frames"] >= 2


def test_value_pictures_of_a_3d_goal():
    """`coe-mj values` pictures FetchReach's 3-D goals in the horizontal plane through each goal."""
    from agents import make_agent
    from coe_mj.training.values import map_goals, value_maps

    adapter = make_adapter("FetchReach-v4")
    agent = make_agent(preset_config("smoke", env="FetchReach-v4"), adapter)
    goals = map_goals(adapter)
    assert goals.shape == (3, 3) and np.all((goals >= adapter.goal_low) & (goals <= adapter.goal_high))
    maps = value_maps(agent, adapter, goals, resolution=7)
    assert maps["learned"].shape == maps["true"].shape == (3, 7, 7)
    assert np.all(maps["true"] >= 0) and np.nanmin(maps["true"][1]) == 0  # the goal's own spot: 0 steps
