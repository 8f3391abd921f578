"""``scripts/escape_eval.py``: runs grouped by folder and variant, means with and without act-time
escapes, and rliable's probability of improvement, with escapes over without and between groups."""

from __future__ import annotations

from pathlib import Path


def test_groups_means_and_improvement(load_script):
    ev = load_script("escape_eval")
    run = Path("results/her_large_replay/runs/ddpg+her-seed3")
    assert ev.folder_variant(run) == "her_large_replay/ddpg+her"
    per_run = {}
    for seed, (plain, with_) in enumerate([(0.5, 0.7), (0.6, 0.8), (0.4, 0.6)]):
        per_run[f"results/f/runs/ddpg+her-seed{seed}"] = {"fixed": {"without": plain, "with_mean": with_}}
        same = {"without": plain + 0.2, "with_mean": with_}  # with escapes as without
        per_run[f"results/f/runs/coe+her-seed{seed}"] = {"fixed": same}
    per_run["results/g/runs/coe+her-seed0"] = {"fixed": {"without": 0.1, "with_mean": 0.1}}
    s = ev.summarise(per_run, "fixed")
    d = s["f/ddpg+her"]
    assert d["runs"] == 3 and abs(d["without_mean"] - 0.5) < 1e-9 and abs(d["with_mean"] - 0.7) < 1e-9
    assert d["with_over_without"]["p"] > 0.8  # every run with escapes above most without
    c = s["f/coe+her"]
    assert abs(c["with_over_without"]["p"] - 0.5) < 0.2  # the same scores with and without, shuffled
    # between groups of one folder only, both with escapes: the same scores, an even chance
    assert set(d["with_over"]) == {"f/coe+her"} and d["with_over"]["f/coe+her"]["p"] == 0.5
    assert "with_over" not in s["g/coe+her"]
    md = "\n".join(ev.table(s, "t"))
    assert "| f/ddpg+her | 3 | 0.50 | 0.70 [0.70, 0.80, 0.60] |" in md
