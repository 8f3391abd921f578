"""``coe-mj evaluate``: any policy on an env's evaluation protocol, the numbers the training runs log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from coe_base.errors import ConfigError
from coe_mj.cli import main
from coe_mj.experiments.evaluate import evaluate_policy

ROOT = Path(__file__).resolve().parent.parent
KEYS = {"env", "policy", "kind", "episodes", "eval_success_rate", "eval_mean_steps_success",
        "eval_success_by_distance", "straight_push", "command", "git_revision", "machine"}


def test_the_straight_push_reproduces_the_committed_umaze_reference(tmp_path):
    out = tmp_path / "straight.json"
    assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", "straight", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert KEYS | {"eval_success_detour", "eval_detour_pairs"} <= set(r)
    committed = json.loads((ROOT / "results" / "her_umaze_twin" / "her.json").read_text())
    assert r["episodes"] == 50 and r["eval_success_rate"] == committed["straight_line_success"] == 0.86
    assert r["straight_push"]["eval_success_rate"] == 0.86
    buckets = r["eval_success_by_distance"]
    assert sum(b["pairs"] for b in buckets) <= 50 and [b["distance_low"] for b in buckets] == [1, 15, 30, 45]
    assert 0 < r["eval_detour_pairs"] < 50 and 0.0 <= r["eval_success_detour"] < 0.86
    assert 1 <= r["eval_mean_steps_success"] <= 300
    # each pair's success, true steps and detour flag, in slot order, agree with the aggregates
    won, steps, detour = (np.array(r[k]) for k in ("eval_success_per_pair", "eval_pair_true_steps",
                                                    "eval_pair_detour"))
    assert len(won) == len(steps) == len(detour) == 50 and set(won.tolist()) <= {0, 1}
    assert won.mean() == r["eval_success_rate"] and detour.sum() == r["eval_detour_pairs"]
    assert won[detour].mean() == pytest.approx(r["eval_success_detour"])
    for b in buckets:
        inside = (steps >= b["distance_low"]) & (steps < b["distance_high"])
        assert inside.sum() == b["pairs"] and won[inside].mean() == pytest.approx(b["success_rate"])


def test_random_and_a_bad_policy(tmp_path, capsys):
    out = tmp_path / "random.json"
    assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", "random", "--episodes", "8",
                 "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["episodes"] == 8 and KEYS <= set(r) and "eval_success_detour" not in r  # no walls on the grid
    assert r["eval_success_rate"] <= r["straight_push"]["eval_success_rate"]
    capsys.readouterr()
    text = tmp_path / "notes.txt"
    text.write_text("not a policy")
    for policy, message in ((str(tmp_path / "none"), "is none of"), ("nope_module:policy", "cannot import"),
                            (str(text), "checkpoint")):
        assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", policy]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert main(["evaluate", "--env", "FetchPush-v4", "--policy", "straight"]) == 2
    assert "no straight push" in capsys.readouterr().err


def test_an_sb3_model_needs_trusted(tmp_path, capsys):
    sb3 = pytest.importorskip("stable_baselines3")
    from envs.adapter import make_adapter

    env = make_adapter("coe_mj/ContinuousGrid-v0").make_env()
    model = sb3.TD3("MultiInputPolicy", env, learning_starts=20, batch_size=16, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [16]})
    model.learn(40)
    path = tmp_path / "td3.zip"
    model.save(path)
    args = ["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", str(path), "--episodes", "4"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--trusted" in err and "runs any code" in err and len(err.strip().splitlines()) == 1
    out = tmp_path / "td3.json"
    assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", str(path), "--episodes", "4",
                 "--trusted", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["kind"] == "sb3"
    fake = tmp_path / "fake.zip"
    fake.write_bytes(b"not a zip")
    assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", str(fake), "--trusted"]) == 2
    assert "not a stable-baselines3 model" in capsys.readouterr().err


def test_escapes_and_a_held_out_pair_set(tmp_path, capsys):
    """``--stall-escape-steps`` scores the policy (and the straight push) with act-time escapes, the
    same numbers for the same ``--seed``; ``--pairs-seed`` draws other start-goal pairs; a negative
    escape count is named."""
    def ev(*flags):
        out = tmp_path / "e.json"
        assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", "straight", "--episodes", "20",
                     "--json", str(out), *flags]) == 0
        return json.loads(out.read_text())

    plain, esc, again = ev(), ev("--stall-escape-steps", "40"), ev("--stall-escape-steps", "40")
    assert plain["stall_escape_steps"] == 0 and esc["stall_escape_steps"] == 40
    assert esc["eval_success_per_pair"] == again["eval_success_per_pair"]
    assert esc["straight_push"]["eval_success_rate"] == esc["eval_success_rate"]
    # on these pairs escapes cost the push nothing: every pair it solves plain, it still solves
    won, won_esc = np.array(plain["eval_success_per_pair"]), np.array(esc["eval_success_per_pair"])
    assert (won_esc[won == 1] == 1).all()
    held = ev("--pairs-seed", "7")
    assert held["pairs_seed"] == 7 and held["eval_pair_true_steps"] != plain["eval_pair_true_steps"]
    assert "held-out pairs (reset seed 7)" in capsys.readouterr().out
    assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", "straight",
                 "--stall-escape-steps", "-1"]) == 2
    err = capsys.readouterr().err
    assert "--stall-escape-steps must be >= 0, got -1" in err and len(err.strip().splitlines()) == 1
    # across: the push turned a quarter turn; the straight push then moves along the wall, not at it
    turned = ev("--stall-escape-steps", "40", "--stall-escape-action", "across")
    assert turned["stall_escape_action"] == "across" and plain["stall_escape_action"] == "held"
    assert turned["eval_success_per_pair"] == ev("--stall-escape-steps", "40", "--stall-escape-action",
                                                 "across")["eval_success_per_pair"]
    assert "stall escapes of 40 steps (across)" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="across turns 2-D actions"):
        evaluate_policy("FetchReach-v4", "random", episodes=2, escape_steps=5, escape_action="across")
