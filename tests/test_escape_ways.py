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
            "without": {"success": plain}, "random": {"mean": rand, "draws": [{"success": rand}]},
            "across": {"mean": turned, "draws": [{"success": turned}]}}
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


def test_score_files_merge_into_one_summary_and_refuse_other_settings(tmp_path, load_script):
    """``--merge``: two files of the same settings summarise as one (a one-run group shows its draws);
    a file with other settings, or a run scored twice, is refused by name."""
    ways = load_script("escape_ways")
    settings = {"pairs": "validation", "ways": ["random", "across"], "steps": 40, "draws": 2,
                "landmarks": 100, "cut": 40.0, "min_steps": 10.0, "pairs_seed": 1_200_003, "episodes": 50}

    def score(plain, rand, turned):
        return {"without": {"success": plain},
                **{w: {"mean": sum(x) / 2, "draws": [{"success": v} for v in x]}
                   for w, x in (("random", rand), ("across", turned))}}

    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    a.write_text(json.dumps({**settings, "command": "A", "runs": {"f/runs/ddpg+her-seed0": score(
        0.6, (0.7, 0.8), (0.9, 0.9))}}))
    b.write_text(json.dumps({**settings, "command": "B", "runs": {
        "f/runs/ddpg+her-seed1": score(0.5, (0.6, 0.6), (0.8, 0.7)),
        "f/runs/coe-seed0": score(0.7, (0.8, 0.8), (0.9, 0.8))}}))
    c.write_text(json.dumps({**settings, "draws": 3, "runs": {}}))
    out = tmp_path / "m.json"
    assert ways.main([str(a), str(b), "--merge", "--json", str(out), "--md", str(tmp_path / "m.md")]) == 0
    d = json.loads(out.read_text())
    assert set(d["runs"]) == {"f/runs/ddpg+her-seed0", "f/runs/ddpg+her-seed1", "f/runs/coe-seed0"}
    s = d["summary"]["f/ddpg+her"]
    assert s["runs"] == 2 and s["random_mean"] == pytest.approx(0.675)
    assert s["across_mean"] == pytest.approx(0.825)
    assert [x["command"] for x in d["sources"]] == ["A", "B"]
    md = (tmp_path / "m.md").read_text()
    assert "- f/coe: one run; draws random [0.8, 0.8]; across [0.9, 0.8]" in md
    with pytest.raises(SystemExit, match="differs from .* in draws"):
        ways.main([str(a), str(c), "--merge"])
    with pytest.raises(SystemExit, match="scores f/runs/ddpg\\+her-seed0 again"):
        ways.main([str(a), str(a), "--merge"])
