"""``scripts/escape_ways.py``: every way out of a stall scored on a finished run's checkpoint (a tiny
U-maze run), grouped by folder and variant, each way against the random heading (rliable)."""

from __future__ import annotations

import json

import pytest


def test_summary_and_table_of_the_ways(load_script):
    ways = load_script("escape_ways")
    per_run = {}
    for seed, (plain, rand, turned) in enumerate([(0.5, 0.6, 0.8), (0.6, 0.7, 0.9), (0.4, 0.5, 0.7)]):
        per_run[f"results/f/runs/ddpg+her-seed{seed}"] = {
            "without": {"success": plain}, "random": {"mean": rand}, "across": {"mean": turned}}
    s = ways.summarise(per_run, ["random", "across"])["f/ddpg+her"]
    assert s["runs"] == 3 and s["random_mean"] == pytest.approx(0.6)
    assert s["across_mean"] == pytest.approx(0.8)
    assert s["across_over_random"]["p"] > 0.8
    md = "\n".join(ways.markdown({"f/ddpg+her": s}, "head", ["random", "across"]))
    assert "| f/ddpg+her | 3 | 0.50 | 0.60 | 0.80 |" in md and "across 0.9" in md


def test_every_way_runs_on_a_checkpoint(tmp_path, load_script):
    from coe_mj.training.config import preset_config
    from coe_mj.training.trainer import train

    run = tmp_path / "f" / "runs" / "ddpg+her-seed0"
    train(preset_config("smoke", env="PointMaze_UMaze-v3", algo="ddpg", epochs=1, updates_per_epoch=30,
                        tensorboard=False).validate(), run)
    ways = load_script("escape_ways")
    out = tmp_path / "ways.json"
    assert ways.main([str(run), "--pairs", "validation", "--draws", "1", "--landmarks", "10", "--steps", "20",
                      "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    r = d["runs"][str(run)]
    assert set(r) == {"env", "without", *ways.WAYS} and d["pairs_seed"] == 1_000_003 + 200_000
    for w in ways.WAYS:
        assert 0.0 <= r[w]["mean"] <= 1.0 and len(r[w]["draws"]) == 1
        assert ("escapes_per_episode" in r[w]["draws"][0]) == (w != "planner")
    with pytest.raises(SystemExit, match="--ways"):
        ways.main([str(run), "--ways", "sideways"])
