"""coe-mj audit policy: does the policy head the right way, does the critic rank actions by progress."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest

from coe_mj.cli import main
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import train
from envs.adapter import make_adapter


@pytest.fixture(scope="module")
def audit():
    return importlib.import_module("coe_mj.experiments.audit_policy")


def test_rank_correlation_and_candidates(audit):
    x = np.array([[1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 4.0], [5.0, 5.0, 5.0, 5.0]])
    y = np.array([[10.0, 20.0, 30.0, 40.0], [4.0, 3.0, 2.0, 1.0], [1.0, 2.0, 3.0, 4.0]])
    np.testing.assert_allclose(audit.rank_corr(x, y), [1.0, -1.0, 0.0])
    c = audit.candidates(16)
    assert c.shape == (16, 2)
    np.testing.assert_allclose(np.abs(c).max(axis=1), 1.0)  # full force: on the box's boundary
    assert len(np.unique(np.round(c, 9), axis=0)) == 16


def test_an_oracle_scores_one_and_its_mirror_minus_one(audit):
    """With progress = how far an action goes along a fixed direction u, an actor that takes the best
    candidate and a critic that is the progress itself score exactly 1; the critic's negation scores
    rank correlation −1 and picks the worst candidate."""
    rng = np.random.default_rng(0)
    n, k = 30, 16
    pos, goals = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    u = audit.unit(goals - pos)

    def progress(p, g, a):
        return (a * audit.unit(g - p)).sum(-1)

    cand = audit.candidates(k)
    gains = audit.candidate_gains(progress, pos, goals, k)

    def best(s, g):
        return cand[gains.argmax(-1)]

    def q(s, a, g):
        return progress(s, g, a)

    out = audit.headings(best, q, progress, pos, pos, goals, u, k)
    np.testing.assert_allclose(out["actor_progress"], 1.0)
    np.testing.assert_allclose(out["critic_argmax_progress"], 1.0)
    np.testing.assert_allclose(out["critic_rank_corr"], 1.0)
    np.testing.assert_allclose(out["actor_cos_path"], out["actor_cos_straight"])  # the path is straight here
    flip = audit.headings(best, lambda s, a, g: -q(s, a, g), progress, pos, pos, goals, u, k)
    np.testing.assert_allclose(flip["critic_rank_corr"], -1.0)
    np.testing.assert_allclose(flip["critic_argmax_progress"], gains.min(-1) / gains.max(-1))
    rows = audit.group_rows(out, np.arange(n) % 3 == 0, np.arange(n) + 1, (1, 11, 21, 31))
    assert [r["pairs"] for r in rows] == [30, 20, 10, 10, 10, 10]
    assert all(r["critic_rank_corr"] == pytest.approx(1.0) for r in rows)


def test_progress_in_the_umaze_counts_the_wall(audit):
    """From (-1, 1), the goal (-1, -1) behind the inner wall: a push toward the wall's end gains the
    most, a push straight at the goal runs into the wall and gains little, a push away loses."""
    ad = make_adapter("PointMaze_UMaze-v3")
    prog = audit.Progress(ad, hold=10)
    p = np.tile([[-1.0, 1.0]], (3, 1))
    g = np.tile([[-1.0, -1.0]], (3, 1))
    toward_end, into_wall, away = ad.path_direction(p[:1], g[:1])[0], [0.0, -1.0], [-1.0, 0.0]
    gain = prog(p, g, np.array([toward_end, into_wall, away]))
    assert gain[0] > gain[1] > 0 > gain[2], gain
    end = prog.end_positions(p[1:2], np.array([into_wall]))[0]
    assert end[1] > 0.5  # stopped by the wall's face at y = 0.5


def test_audit_of_a_pointmaze_run_and_a_clear_refusal_elsewhere(audit, tmp_path, capsys):
    run = tmp_path / "maze"
    train(preset_config("smoke", algo="ddpg", env="PointMaze_UMaze-v3", epochs=1, updates_per_epoch=20,
                        steps_per_epoch=500, tensorboard=False), run)
    out = tmp_path / "audit.json"
    md = tmp_path / "a.md"
    assert main(["audit", "policy", str(run), "--directions", "8", "--json", str(out), "--md", str(md)]) == 0
    got = json.loads(out.read_text())
    assert got["env"] == "PointMaze_UMaze-v3" and got["directions"] == 8 and got["hold"] == 10
    (res,) = got["results"]
    rows = {r["group"]: r for r in res["rows"]}
    assert rows["all"]["pairs"] == rows["line of sight"]["pairs"] + rows["around a wall"]["pairs"] > 0
    for r in res["rows"]:
        if r["pairs"]:
            assert -1.0 <= r["critic_rank_corr"] <= 1.0 and r["critic_argmax_progress"] <= 1.0 + 1e-9
    assert [r["group"] for r in res["stalls"]] == ["all", "line of sight", "around a wall"]
    ends = {r["group"]: r for r in res["episode_ends"]}
    n_eval = json.loads((run / "config.json").read_text())["config"]["eval_episodes"]  # the evaluation set
    assert ends["all"]["pairs"] == n_eval and ends["all"]["failures"] <= n_eval
    assert ends["all"]["pairs"] == ends["line of sight"]["pairs"] + ends["around a wall"]["pairs"]
    push = {r["group"]: r for r in got["straight_push"]}
    assert push["line of sight"]["actor_cos_straight"] > 0.9 and "critic_rank_corr" not in push["all"]
    assert "| straight push |" in md.read_text() and "The critic as a policy" in md.read_text()
    stalled = next(r for r in res["stalls"] if r["group"] == "all")
    if stalled["stalls"]:
        assert -1.0 <= stalled["grad_cos_path"] <= 1.0 and -1.0 <= stalled["grad_cos_actor"] <= 1.0
        assert stalled["head_input"] >= 0 and 0 <= stalled["saturated"] <= 1
    greedy = {r["group"]: r for r in res["greedy_episode_ends"]}
    assert greedy["all"]["pairs"] == n_eval and 0 <= greedy["all"]["failures"] <= n_eval

    grid = tmp_path / "grid"
    train(preset_config("smoke", algo="ddpg", epochs=1, updates_per_epoch=20, steps_per_epoch=500,
                        tensorboard=False, env_kwargs={"half_size": 5.0}), grid)
    capsys.readouterr()
    assert main(["audit", "policy", str(grid)]) == 2
    assert "point_env" in capsys.readouterr().err
    assert main(["audit", "policy", str(run), str(grid)]) == 2
    assert "several envs" in capsys.readouterr().err


def test_audits_side_by_side_are_the_audits_one_by_one(tmp_path):
    """``--jobs 2``: two runs audited in two processes give the rows one process gives, in order."""
    runs = []
    for seed in (0, 1):
        runs.append(tmp_path / f"ddpg-seed{seed}")
        train(preset_config("smoke", algo="ddpg", env="PointMaze_UMaze-v3", epochs=1, updates_per_epoch=20,
                            steps_per_epoch=500, tensorboard=False, seed=seed), runs[-1])
    got = {}
    for jobs in (1, 2):
        out = tmp_path / f"audit{jobs}.json"
        assert main(["audit", "policy", *map(str, runs), "--directions", "4", "--jobs", str(jobs),
                     "--json", str(out)]) == 0
        got[jobs] = json.loads(out.read_text())["results"]
    assert [r["seed"] for r in got[2]] == [0, 1] and got[2] == got[1]
    assert main(["audit", "policy", str(runs[0]), "--jobs", "0"]) == 2


def test_curve_facts_and_correlations_across_runs(audit, tmp_path):
    run = tmp_path / "r-seed0"
    run.mkdir()
    y = [0.1, 0.5, 0.4, 0.8, 0.6, 0.7]  # second half 0.8, 0.6, 0.7: the largest drop from the best is 0.2
    (run / "curve.json").write_text(json.dumps({"curve": [[i, v] for i, v in enumerate(y)],
                                                "detour_curve": [[5, 0.25]]}))
    facts = audit.curve_facts(run)
    assert facts == {"final_success": 0.7, "final_detour_success": 0.25,
                     "drawdown_second_half": pytest.approx(0.2)}
    assert audit.curve_facts(tmp_path) is None

    def result(measure, success):
        rows = [{"group": g, **{m: measure for m in audit.METRICS}} for g in ("all", "around a wall")]
        return {"rows": rows, "curve": {"final_success": success, "final_detour_success": -success}}

    corr = audit.correlations([result(x, s) for x, s in [(0.1, 0.2), (0.3, 0.5), (0.2, 0.4), (0.5, 0.9)]])
    by = {(c["group"], c["measure"]): c for c in corr}
    assert by[("all", "critic_rank_corr")]["spearman"] == pytest.approx(1.0)
    assert by[("around a wall", "actor_progress")]["spearman"] == pytest.approx(-1.0)
    assert all(c["runs"] == 4 for c in corr)


def test_episode_ends_of_a_still_ball_and_of_the_straight_push(audit):
    from coe_mj.training.trainer import EVAL_SEED, run_fixed_set

    ad = make_adapter("PointMaze_UMaze-v3")
    batch = ad.make_batch(8)
    still = audit.episode_ends(ad, lambda s, g: np.zeros((len(s), 2)), batch)
    obs = batch.reset(seed=EVAL_SEED)
    start_steps = ad.true_steps(ad.achieved(obs), ad.goal(obs))
    assert not still["success"].any() and np.all(still["moved"] < 1e-6)  # nothing pushes it: it stays
    np.testing.assert_array_equal(still["steps_left"], start_steps)
    np.testing.assert_array_equal(still["closest_steps"], start_steps)
    rows = {r["group"]: r for r in audit.end_rows(still, ad.cell_size)}
    assert rows["all"]["failures"] == 8 and rows["all"]["stalled_fraction"] == 1.0
    assert rows["all"]["action_size"] == 0.0 and np.all(still["action_size"] == 0.0)

    # a critic that knows the truth exactly has no error where the ball stopped
    def truth(s, g):
        return 0.99 ** ad.true_steps(s[:, :2], g).astype(float)

    exact = audit.episode_ends(ad, lambda s, g: np.zeros((len(s), 2)), batch, value=truth, gamma=0.99)
    np.testing.assert_allclose(exact["value_error_at_end"], 0.0, atol=1e-9)
    assert audit.end_rows(exact, ad.cell_size)[0]["value_error_at_end"] == pytest.approx(0.0, abs=1e-9)
    push = audit.episode_ends(ad, ad.straight_action, batch)
    success, _, _ = run_fixed_set(ad, batch, ad.straight_action)
    np.testing.assert_array_equal(push["success"], success)  # the same episodes as the run's evaluation
    assert np.all(push["closest_steps"] <= push["steps_left"])
    assert np.all(push["steps_left"][push["success"]] == 0)  # a success ends inside the goal's radius
    assert np.all((push["action_size"] > 0) & (push["action_size"] <= 1))
    steady = audit.episode_ends(ad, lambda s, g: np.tile([0.5, -0.25], (len(s), 1)), batch)
    np.testing.assert_allclose(steady["action_size"], 0.5)  # max |a_j| at every step of every episode


def test_stall_points_tell_a_critic_that_knows_the_way_from_a_flat_one(audit):
    """A ball pinned against the U-maze's inner wall by an actor pushing straight at the goal behind
    it: only the stalled failure is measured; the actor's own push makes no progress at full force; a
    critic that scores actions by their progress knows the way out and rates it above the actor's
    push, while a flat critic has no spread, no gap and no rank order."""
    ad = make_adapter("PointMaze_UMaze-v3")
    prog = audit.Progress(ad, hold=10)
    into_wall = np.array([[0.0, -1.0]])
    pinned = audit.Progress(ad, hold=60).end_positions(np.array([[-1.0, 1.0]]), into_wall)
    pos = np.concatenate([pinned, [[1.0, 1.0]], [[0.0, 1.0]]])
    goals = np.tile([[-1.0, -1.0]], (3, 1))
    ends = {"success": np.array([False, False, True]), "moved": np.array([0.0, 1.0, 0.0]),
            "detour": ad.detour(pos, goals), "end": pos, "end_state": ad.goal_to_state(pos), "goals": goals}

    def push(s, g):
        return np.tile(into_wall, (len(s), 1))

    def knows(s, a, g):  # in (0, 1): more progress, higher value
        return 0.5 + 0.1 * np.tanh(prog(s[:, :2], g, a))

    got = audit.stall_points(ends, push, knows, prog, 16, 0.99)
    assert len(got["detour"]) == 1 and got["detour"][0]  # the moving failure and the success are left out
    assert got["best_gain_cells"][0] > 0.05 and abs(got["actor_progress"][0]) < 0.05
    assert got["critic_knows_way"][0] == 1.0 and got["critic_rank_corr"][0] > 0.9
    gains = audit.candidate_gains(prog, pinned, goals[:1], 16)[0]
    assert got["chance_knows_way"][0] == pytest.approx(np.mean(gains >= 0.5 * gains.max()))
    assert 1 / 16 <= got["chance_knows_way"][0] < 1  # the best one counts; a push away does not
    assert got["action_size"][0] == 1.0 and got["actor_gap_steps"][0] > 0 and got["q_spread_steps"][0] > 0
    way = ad.path_direction(pinned, goals[:1])[0]
    sloped = audit.stall_points(ends, push, knows, prog, 16, 0.99, lambda s, a, g: 2 * (way - a))
    toward = audit.unit(way - into_wall[0])  # the slope of -|a - way|² points from the push to the way out
    assert sloped["grad_cos_path"][0] == pytest.approx(toward @ way)
    assert sloped["grad_cos_actor"][0] == pytest.approx(toward @ into_wall[0]) and toward @ way > 0
    assert "grad_cos_path" not in got and "head_input" not in got
    head = audit.stall_points(ends, push, knows, prog, 16, 0.99, head_input=lambda s, g: np.full(len(s), 5.0))
    assert head["head_input"][0] == 5.0 and head["saturated"][0] == 1.0  # 5 > SATURATED = 3
    head = audit.stall_points(ends, push, knows, prog, 16, 0.99, head_input=lambda s, g: np.full(len(s), 2.0))
    assert head["saturated"][0] == 0.0
    flat = audit.stall_points(ends, push, lambda s, a, g: np.full(len(s), 0.3), prog, 16, 0.99)
    assert flat["q_spread_steps"][0] == 0 and flat["actor_gap_steps"][0] == 0
    assert flat["critic_rank_corr"][0] == 0
    rows = {r["group"]: r for r in audit.stall_rows(got)}
    assert rows["around a wall"]["stalls"] == 1 and rows["line of sight"]["stalls"] == 0
    assert rows["line of sight"]["critic_knows_way"] is None
    assert rows["all"]["critic_knows_way"] == 1.0
    none = audit.stall_points({**ends, "success": np.ones(3, bool)}, push, knows, prog, 16, 0.99)
    assert [r["stalls"] for r in audit.stall_rows(none)] == [0, 0, 0]


def test_the_critic_as_a_policy_takes_its_best_rated_action(audit):
    """The greedy policy picks, per state, the highest-rated of the actor's action and the candidates:
    the best candidate under a critic that scores progress (here: away from the wall the actor pushes
    into), the actor's own action under a critic that rates it above everything."""
    ad = make_adapter("PointMaze_UMaze-v3")
    prog = audit.Progress(ad, hold=10)
    pos = audit.Progress(ad, hold=60).end_positions(np.array([[-1.0, 1.0]]), np.array([[0.0, -1.0]]))
    g = np.array([[-1.0, -1.0]])

    def push(s, goal):
        return np.tile([[0.0, -1.0]], (len(s), 1))

    def knows(s, a, goal):
        return 0.5 + 0.1 * np.tanh(prog(s[:, :2], goal, a))

    gains = audit.candidate_gains(prog, pos, g, 16)
    got = audit.greedy_actor(push, knows, 16)(ad.goal_to_state(pos), g)
    np.testing.assert_allclose(got, audit.candidates(16)[gains.argmax(-1)])

    def loves_the_actor(s, a, goal):
        return np.where(np.all(a == [0.0, -1.0], axis=-1), 0.9, 0.1)

    np.testing.assert_array_equal(audit.greedy_actor(push, loves_the_actor, 16)(ad.goal_to_state(pos), g),
                                  [[0.0, -1.0]])
    with pytest.raises(Exception, match="2-d actions"):
        audit.greedy_actor(lambda s, goal: np.zeros((len(s), 3)), knows, 16)(ad.goal_to_state(pos), g)


def test_critic_gradient_matches_finite_differences(audit, tmp_path):
    from coe_mj.training.checkpoint import agent_from_checkpoint

    ad = make_adapter("PointMaze_UMaze-v3")
    run = tmp_path / "maze"
    train(preset_config("smoke", algo="ddpg", env="PointMaze_UMaze-v3", epochs=1, updates_per_epoch=20,
                        steps_per_epoch=500, tensorboard=False), run)
    agent, _ = agent_from_checkpoint(run, ad)
    rng = np.random.default_rng(1)
    s = ad.goal_to_state(rng.uniform(-1, 1, size=(5, 2)))
    g, a = rng.uniform(-1, 1, size=(5, 2)), rng.uniform(-0.5, 0.5, size=(5, 2))
    q, grad = audit.critic_values(agent), audit.critic_gradient(agent)
    h = 1e-3
    fd = np.stack([(q(s, a + h * e, g) - q(s, a - h * e, g)) / (2 * h) for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(grad(s, a, g), fd, rtol=1e-2, atol=1e-4)
    assert all(p.grad is None for p in agent.critic.parameters())  # nothing left on the critic
