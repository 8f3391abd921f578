"""``coe-mj evaluate``: any policy on an env's evaluation protocol, the numbers the training runs log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coe_mj.cli import main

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
