"""The landmark planner (agents/planner.py): exact shortest paths by (min,+) squaring, learned steps from
values, waypoints that make progress, a planner over the true distances that takes a policy that
learns nothing around the U-maze's wall, and a training run whose evaluation-only planner leaves the
training exactly as it is."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from agents.planner import LandmarkPlanner, farthest_points, shortest_paths, steps_of
from coe_base.errors import ConfigError
from coe_mj.training.config import preset_config


def test_shortest_paths_by_squaring_are_floyd_warshall():
    rng = np.random.default_rng(0)
    for n in (1, 2, 5, 17, 40):
        d = rng.uniform(1, 10, (n, n))
        d[rng.random((n, n)) < 0.7] = np.inf
        ref = d.copy()
        np.fill_diagonal(ref, 0)
        for m in range(n):
            ref = np.minimum(ref, ref[:, m:m + 1] + ref[m:m + 1, :])
        got = shortest_paths(torch.as_tensor(d)).numpy()
        np.testing.assert_allclose(got, ref, rtol=1e-12)
        assert np.array_equal(np.isinf(got), np.isinf(ref))


def test_the_first_hops_rebuild_the_shortest_paths():
    rng = np.random.default_rng(3)
    n = 30
    d = rng.uniform(1, 10, (n, n))
    d[rng.random((n, n)) < 0.8] = np.inf
    p, nxt = shortest_paths(torch.as_tensor(d), with_next=True)
    p, nxt = p.numpy(), nxt.numpy()
    for i in range(n):
        for j in range(n):
            if not np.isfinite(p[i, j]):
                assert nxt[i, j] == -1
                continue
            length, at = 0.0, i
            while at != j:  # walk the first hops: every hop an edge, the lengths add up to the path
                hop = nxt[at, j]
                length += d[at, hop]
                at = hop
            assert length == pytest.approx(p[i, j], rel=1e-12)


def test_learned_steps_invert_gamma_to_the_d():
    d = np.array([0.0, 1.0, 7.0, 250.0])
    np.testing.assert_allclose(steps_of(0.99 ** d, 0.99), d, atol=1e-9)
    assert steps_of(np.array([0.0]), 0.99)[0] == math.inf
    np.testing.assert_allclose(steps_of(torch.tensor(0.9 ** d), 0.9).numpy(), d, atol=1e-6)


def test_farthest_points_cover_the_points():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-5, 5, (2000, 2))
    pick = farthest_points(pts, 50, rng)
    assert len(set(pick.tolist())) == 50
    cover = np.linalg.norm(pts[:, None] - pts[pick][None], axis=-1).min(axis=1).max()
    uniform = np.linalg.norm(pts[:, None] - pts[rng.choice(2000, 50, replace=False)][None], axis=-1)
    assert cover < uniform.min(axis=1).max()  # farthest-point leaves no point as far from a landmark


@pytest.fixture(scope="module")
def umaze():
    from envs.adapter import make_adapter

    return make_adapter("PointMaze_UMaze-v3")


def true_value(adapter, gamma):
    """``γ^d`` with ``d`` the true steps between positions (states' first two entries)."""
    def value(s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        steps = adapter.true_steps(s[:, :2].numpy(), g.numpy())
        return torch.as_tensor(np.where(steps >= 0, gamma ** steps.astype(np.float64), 0.0))
    return value


def landmarks_of(adapter, n, seed):
    rng = np.random.default_rng(seed)
    goals = adapter.sample_positions(rng, n)
    return adapter.goal_to_state(goals), goals


def test_waypoints_around_the_wall_are_reachable_and_nearer_the_goal(umaze):
    gamma = 0.99
    planner = LandmarkPlanner(true_value(umaze, gamma), gamma, landmarks=40, max_steps=30.0)
    states, goals = landmarks_of(umaze, 3000, 0)
    planner.refresh(states, goals, np.random.default_rng(0))
    # starts and goals on the two arms of the U: the straight line crosses the wall
    starts = umaze.goal_to_state(np.array([[-1.0, 1.0], [-1.2, 1.1], [-1.0, 0.9]]))
    far = np.array([[-1.0, -1.0], [-0.8, -1.1], [-1.1, -1.0]])
    assert umaze.detour(starts[:, :2], far).all()
    way, is_landmark = planner.waypoints(starts, far)
    assert is_landmark.all()
    assert np.all(umaze.true_steps(starts[:, :2], way) <= 30)  # within the cut
    assert np.all(umaze.path_length(way, far) < umaze.path_length(starts[:, :2], far))  # progress
    near = starts[:, :2] + 0.3
    way, is_landmark = planner.waypoints(starts, near)
    assert not is_landmark.any() and np.array_equal(way, near.astype(way.dtype))  # near: the goal itself


def episodes_around_the_wall(umaze, act, n=6, seed=0) -> int:
    """Successes of ``act(states, goals)`` from the U-maze's top-left cell to its bottom-left cell (the
    straight line crosses the wall), ``n`` episodes side by side."""
    import gymnasium as gym

    envs = [gym.make("PointMaze_UMaze-v3", **umaze.make_kwargs) for _ in range(n)]
    obs = [e.reset(seed=seed + i, options={"reset_cell": np.array([1, 1]), "goal_cell": np.array([3, 1])})[0]
           for i, e in enumerate(envs)]
    live, success = np.ones(n, bool), np.zeros(n, bool)
    for _ in range(umaze.max_episode_steps):
        states = np.stack([o["observation"] for o in obs])
        actions = act(states, np.stack([o["desired_goal"] for o in obs]))
        for i in np.flatnonzero(live):
            obs[i], _, term, trunc, _ = envs[i].step(actions[i])
            success[i] |= term
            live[i] = not (term or trunc)
        if not live.any():
            break
    return int(success.sum())


@pytest.mark.slow  # ~21 s
def test_a_planner_on_true_distances_takes_the_straight_push_around_the_wall(umaze):
    """The straight push (which learns nothing) cannot get around the U-maze's wall; pushing straight
    at the planner's waypoints instead does. (A check of the planner's mechanics, independent of any
    learned value.)"""
    gamma = 0.99
    planner = LandmarkPlanner(true_value(umaze, gamma), gamma, landmarks=30, max_steps=30.0)
    states, goals = landmarks_of(umaze, 2000, 1)
    planner.refresh(states, goals, np.random.default_rng(0))
    assert episodes_around_the_wall(umaze, umaze.straight_action) == 0
    assert episodes_around_the_wall(umaze, planner.policy(umaze.straight_action)) >= 5
    cost = planner.cost()
    assert cost["planner_refreshes"] == 1 and cost["planner_seconds_per_step"] > 0
    # SoRB's way: one path per goal, followed landmark by landmark
    follow = LandmarkPlanner(true_value(umaze, gamma), gamma, landmarks=30, max_steps=30.0, replan="reach")
    follow.refresh(states, goals, np.random.default_rng(0))
    assert episodes_around_the_wall(umaze, follow.policy(umaze.straight_action)) >= 5


def test_planner_config_is_checked():
    for bad, words in ((dict(planner="sorb"), "planner"), (dict(planner_landmarks=1), "planner_landmarks"),
                       (dict(planner_max_steps=0.0), "planner_max_steps"),
                       (dict(planner_max_steps=float("nan")), "planner_max_steps"),
                       (dict(planner_refresh=0), "planner_refresh"),
                       (dict(planner_eval_every=0), "planner_eval_every")):
        with pytest.raises(ConfigError, match=words):
            preset_config("smoke", **bad).validate()


def test_an_evaluation_only_planner_leaves_the_training_as_it_is(tmp_path):
    from coe_mj.training.trainer import train

    base = dict(env="PointMaze_UMaze-v3", algo="ddpg", epochs=3, updates_per_epoch=60, tensorboard=False)
    train(preset_config("smoke", **base).validate(), tmp_path / "plain")
    train(preset_config("smoke", **base, planner="landmarks", planner_landmarks=20,
                        planner_eval_every=2).validate(), tmp_path / "planned")
    rows = {k: [json.loads(x) for x in (tmp_path / k / "metrics.jsonl").read_text().splitlines()]
            for k in ("plain", "planned")}
    same = ("env_steps", "updates", "success_rate", "eval_success_rate", "critic_loss", "actor_loss")
    # planner_eval_every=2 plans at epoch 2 and at the last one (3), not at epoch 1
    assert ["eval_planner_success_rate" in r for r in rows["planned"]] == [False, True, True]
    for a, b in zip(rows["plain"], rows["planned"], strict=True):
        assert {k: a[k] for k in same} == {k: b[k] for k in same}
        if "eval_planner_success_rate" not in b:
            continue
        assert 0.0 <= b["eval_planner_success_rate"] <= 1.0
        assert b["planner_seconds_per_step"] > 0 and b["eval_seconds_planner"] > 0


def test_collecting_through_the_planner_trains(tmp_path):
    from coe_mj.training.trainer import train

    cfg = preset_config("smoke", env="PointMaze_UMaze-v3", algo="coe-ddpg", epochs=1, updates_per_epoch=30,
                        tensorboard=False, planner="landmarks", planner_landmarks=10, planner_collect=True,
                        planner_refresh=200).validate()
    s = train(cfg, tmp_path / "r")
    assert s["epochs_run"] == 1
    row = json.loads((tmp_path / "r" / "metrics.jsonl").read_text().splitlines()[-1])
    assert row["planner_refreshes"] >= 3  # 600 collected steps, refreshed every 200, and before the eval


def test_coe_mj_plan_trains_and_summarises_actor_and_planner(tmp_path, capsys):
    from coe_mj.cli import main

    out = tmp_path / "plan"
    assert main(["plan", "--env", "PointMaze_UMaze-v3", "--preset", "smoke", "--seeds", "1", "--epochs", "1",
                 "--variants", "ddpg+her", "--set", "planner_landmarks=10", "--set", "updates_per_epoch=30",
                 "--set", "tensorboard=false", "--max-parallel", "1", "--out", str(out)]) == 0
    d = json.loads((out / "planner.json").read_text())
    (run,) = d["runs"]
    assert run["run"] == "ddpg+her-seed0" and run["planner_landmarks"] == 10
    row = d["summary"]["ddpg+her-seed0"]
    assert 0 <= row["final_planner"] <= 1 and row["planner_seconds_per_step"] > 0
    assert (out / "planner.md").is_file() and (out / "planner_curves.png").is_file()
    assert d["command"] and d["git_revision"]  # provenance (the command is whatever ran it: pytest here)
    # a run trained without the planner cannot be summarised as one: one line
    from coe_mj.training.trainer import train

    train(preset_config("smoke", env="PointMaze_UMaze-v3", algo="ddpg", epochs=1, updates_per_epoch=20,
                        tensorboard=False).validate(), tmp_path / "plain")
    capsys.readouterr()
    assert main(["plan", "--summarise", str(tmp_path / "plain"), "--out", str(tmp_path / "s")]) == 2
    assert "was not evaluated with the planner" in capsys.readouterr().err


def test_the_summary_groups_seeds_by_variant_and_compares_planners_with_rliable():
    from coe_mj.experiments.planning import by_variant
    from coe_mj.experiments.sweep import variant_of

    assert variant_of("coe-ddpg-insample-twin-junction+her-seed12") == "coe-ddpg-insample-twin-junction+her"

    def run(actor, planner):
        return {"final_actor": actor, "final_planner": planner, "final_actor_detour": actor / 2,
                "final_planner_detour": planner / 2}

    table = {f"ddpg+her-seed{i}": run(0.5, 0.3 + 0.01 * i) for i in range(3)}
    table |= {f"coe+her-seed{i}": run(0.6, 0.7 + 0.01 * i) for i in range(3)}
    d = by_variant(table, reps=200)
    assert d["baseline"] == "ddpg+her"
    assert d["variants"]["coe+her"]["final_planner"] == [0.7, 0.71, 0.72]
    assert d["variants"]["ddpg+her"]["mean_final_planner"] == pytest.approx(0.31)
    poi = d["probability_of_improvement"]
    # every COE planner final beats every DDPG one: P = 1; DDPG's planner is below its actor: P = 0
    assert poi["coe+her/planner over ddpg+her/planner"]["p"] == pytest.approx(1.0)
    assert poi["coe+her/actor over ddpg+her/actor"]["p"] == pytest.approx(1.0)
    assert poi["ddpg+her/planner over ddpg+her/actor"]["p"] == pytest.approx(0.0)
    assert set(poi) == {"coe+her/planner over ddpg+her/planner", "coe+her/actor over ddpg+her/actor",
                        "coe+her/planner over coe+her/actor", "ddpg+her/planner over ddpg+her/actor"}
    # one seed per variant: the means only, no intervals
    one = by_variant({"a-seed0": run(0.5, 0.5), "b-seed0": run(0.4, 0.4)})
    assert one["probability_of_improvement"] == {} and one["variants"]["a"]["mean_final_actor"] == 0.5


def test_draw_zero_on_a_checkpoint_repeats_the_runs_last_planned_evaluation(tmp_path):
    from coe_mj.training.config import TrainConfig
    from coe_mj.training.trainer import Trainer, fixed_set_metrics, train

    cfg = preset_config("smoke", env="PointMaze_UMaze-v3", algo="ddpg", epochs=1, updates_per_epoch=60,
                        tensorboard=False, planner="landmarks", planner_landmarks=12).validate()
    train(cfg, tmp_path / "r")
    last = json.loads((tmp_path / "r" / "metrics.jsonl").read_text().splitlines()[-1])
    tr = Trainer(TrainConfig.from_dict(cfg.to_dict()).validate(), tmp_path / "r")
    tr.restore()
    edges = tr.probe.edges if tr.probe else None
    landmarks = []
    for draw in (0, 1):
        pl = cfg.planning
        p = LandmarkPlanner(tr.agent.v_t, cfg.gamma, 12, pl.planner_max_steps, pl.planner_selection,
                            pl.planner_tolerance, replan=pl.planner_replan)
        tr.refresh_planner(tr.state.env_steps, p, draw)
        if draw == 0:
            m, _ = fixed_set_metrics(tr.adapter, tr.eval_envs, p.policy(tr.agent.act), edges)
            assert m["eval_success_rate"] == last["eval_planner_success_rate"]
            assert m.get("eval_success_detour") == last.get("eval_planner_success_detour")
        landmarks.append(p.states.numpy().copy())
    assert not np.array_equal(landmarks[0], landmarks[1])  # another draw: other landmarks


def test_coe_mj_evaluate_planner_scores_a_checkpoint_as_its_run_did(tmp_path, capsys):
    """``coe-mj evaluate --planner`` on a run trained with the planner: the planned success and the actor's
    beside it are the run's own last evaluation's (draw 0 of its buffer); bad settings are one line."""
    from coe_mj.cli import main
    from coe_mj.training.trainer import train

    cfg = preset_config("smoke", env="PointMaze_UMaze-v3", algo="ddpg", epochs=1, updates_per_epoch=60,
                        tensorboard=False, planner="landmarks", planner_landmarks=12).validate()
    train(cfg, tmp_path / "r")
    last = json.loads((tmp_path / "r" / "metrics.jsonl").read_text().splitlines()[-1])
    out = tmp_path / "e.json"
    assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", str(tmp_path / "r"), "--preset",
                 "smoke", "--planner", "--set", "planner_landmarks=12", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "(run (ddpg), through the landmark planner)" in printed
    assert "the planner's 12 landmarks, edges cut at 40 learned steps, replan step" in printed
    d = json.loads(out.read_text())
    assert d["eval_success_rate"] == last["eval_planner_success_rate"]
    assert d["actor_alone"]["eval_success_rate"] == last["eval_success_rate"]
    assert d["planner"]["planner_landmarks"] == 12
    assert d["planner"]["landmarks_from_env_steps"] == last["env_steps"]
    assert d["planner"]["planner_seconds_per_step"] > 0
    for argv, says in ((["--planner", "--set", "batch_size=3"], "only the planner's act-time fields"),
                       (["--set", "planner_landmarks=5"], "settings only for --planner"),
                       (["--planner", "--set", "planner_replan=never"], "planner_replan")):
        assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", str(tmp_path / "r"),
                     "--preset", "smoke", *argv]) == 2
        assert says in capsys.readouterr().err
    assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", "straight", "--planner"]) == 2
    assert "is not a run folder or checkpoint" in capsys.readouterr().err
