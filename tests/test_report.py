"""coe-mj report on hand-made run folders with known numbers (coe_mj/experiments/report.py)."""

import json

import numpy as np
import pytest

from coe_base.errors import ConfigError
from coe_mj.cli import main
from coe_mj.experiments.report import build_report

ENV = "coe_mj/ContinuousGrid-v0"


def test_rliable_imports_with_the_pinned_pandas():
    """rliable 1.2 imports arch, which fails at import with pandas 3 (the set-up pins pandas<3)."""
    import pandas
    from rliable import library, metrics  # noqa: F401

    assert int(pandas.__version__.split(".")[0]) < 3


def make_run(root, name, finals, env=ENV, table2=False, solved_at=None, epochs=5, steps=1000, **more):
    """A run folder whose evaluation success climbs linearly to ``finals`` over ``epochs`` epochs."""
    d = root / name
    d.mkdir(parents=True)
    cfg = {"env": env, "algo": "ddpg", "preset": "fast", "epochs": epochs, "steps_per_epoch": steps,
           "stop_when_solved": table2, **more}
    (d / "config.json").write_text(json.dumps({"config": cfg}))
    n = solved_at if solved_at is not None else epochs
    rows = [{"epoch": e, "env_steps": e * steps, "eval_success_rate": finals * e / n,
             "solved": solved_at is not None and e == solved_at} for e in range(1, n + 1)]
    (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return d


def report(tmp_path, **kw):
    return build_report([tmp_path / "runs"], tmp_path / "out", reps=500, plots=False, **kw)


def test_iqm_and_its_interval_match_a_hand_computation(tmp_path):
    finals = [0.0, 0.1, 0.2, 0.3, 0.6, 0.7, 0.8, 1.0]
    for i, f in enumerate(finals):
        make_run(tmp_path / "runs", f"a-seed{i}", f)
    r = report(tmp_path)
    m = r["envs"][ENV]["variants"]["a"]["metrics"]["final_success"]
    assert m["iqm"] == pytest.approx(np.mean(sorted(finals)[2:6]))  # the middle half of 8 runs
    lo, hi = m["ci"]
    assert lo <= m["iqm"] <= hi
    # env steps to 50%: runs whose final success is below 0.5 never get there (last step + one epoch)
    steps50 = r["envs"][ENV]["variants"]["a"]["metrics"]["env_steps_to_50"]["per_run"]
    assert steps50[:4] == [6000.0] * 4 and steps50[-1] == 3000.0  # 1.0 * 3/5 >= 0.5 at epoch 3
    assert (tmp_path / "out" / "report.md").is_file() and (tmp_path / "out" / "report.json").is_file()


def test_intervals_narrow_with_more_runs(tmp_path):
    rng = np.random.default_rng(0)
    for i, f in enumerate(rng.uniform(0, 1, 4)):
        make_run(tmp_path / "runs", f"few-seed{i}", float(f))
    for i, f in enumerate(rng.uniform(0, 1, 32)):
        make_run(tmp_path / "runs", f"many-seed{i}", float(f))
    v = report(tmp_path)["envs"][ENV]["variants"]
    width = {k: np.diff(v[k]["metrics"]["final_success"]["ci"])[0] for k in ("few", "many")}
    assert width["many"] < width["few"]


def test_probability_of_improvement_is_one_when_always_better_and_half_when_identical(tmp_path):
    for i in range(5):
        make_run(tmp_path / "runs", f"base-seed{i}", 0.2 + 0.01 * i)
        make_run(tmp_path / "runs", f"twin-seed{i}", 0.2 + 0.01 * i)
        make_run(tmp_path / "runs", f"best-seed{i}", 0.9 + 0.01 * i)
    p = report(tmp_path, baseline="base")["envs"][ENV]["probability_of_improvement"]
    assert p["best"]["final_success"]["p"] == 1.0
    assert p["twin"]["final_success"]["p"] == 0.5
    lo, hi = p["best"]["final_success"]["ci"]
    assert lo <= 1.0 <= hi


def test_several_baselines_give_one_table_each_the_first_primary(tmp_path, capsys):
    for i in range(4):
        make_run(tmp_path / "runs", f"base-seed{i}", 0.2 + 0.01 * i)
        make_run(tmp_path / "runs", f"twin-seed{i}", 0.5 + 0.01 * i)
        make_run(tmp_path / "runs", f"best-seed{i}", 0.9 + 0.01 * i)
    r = report(tmp_path, baseline="base,twin")["envs"][ENV]
    assert r["baseline"] == "base" and set(r["probability_of_improvement"]) == {"twin", "best"}
    assert set(r["more_baselines"]) == {"twin"}
    over_twin = r["more_baselines"]["twin"]
    assert set(over_twin) == {"base", "best"}
    assert over_twin["best"]["final_success"]["p"] == 1.0 and over_twin["base"]["final_success"]["p"] == 0.0
    assert main(["report", str(tmp_path / "runs"), "--baseline", "base,twin", "--reps", "100"]) == 0
    out = capsys.readouterr().out
    assert "Probability of improvement over base" in out and "Probability of improvement over twin" in out
    with pytest.raises(ConfigError, match="baseline 'nope'"):
        report(tmp_path, baseline="base,nope")


def test_table2_runs_report_epochs_to_solve_lower_is_better(tmp_path):
    for i in range(4):
        make_run(tmp_path / "runs", f"slow-seed{i}", 1.0, table2=True, solved_at=8 + i, epochs=30)
        make_run(tmp_path / "runs", f"fast-seed{i}", 1.0, table2=True, solved_at=3 + i, epochs=30)
    make_run(tmp_path / "runs", "slow-seed9", 0.5, table2=True, epochs=30)  # never solved: 31 epochs
    r = report(tmp_path, baseline="slow")["envs"][ENV]
    assert r["variants"]["slow"]["metrics"]["epochs_to_solve"]["per_run"] == [8.0, 9.0, 10.0, 11.0, 31.0]
    assert r["probability_of_improvement"]["fast"]["epochs_to_solve"]["p"] == 1.0


def test_the_report_command_writes_plots_and_curves(tmp_path, capsys):
    for i in range(3):
        make_run(tmp_path / "runs", f"a-seed{i}", 0.9)
        make_run(tmp_path / "runs", f"b-seed{i}", 0.5)
    assert main(["report", str(tmp_path / "runs"), "--baseline", "a", "--reps", "200"]) == 0
    out = capsys.readouterr().out
    assert "| a | 3 |" in out and "Probability of improvement over a" in out
    data = json.loads((tmp_path / "runs" / "report.json").read_text())
    curve = data["envs"][ENV]["curves"]["sample_efficiency"]["a"]
    assert curve["env_steps"] == [1000, 2000, 3000, 4000, 5000]
    assert curve["iqm"][-1] == pytest.approx(0.9)
    assert (tmp_path / "runs" / "report_ContinuousGrid-v0.png").is_file()
    assert data["git_revision"] and data["reps"] == 200


def test_a_compare_her_folder_reports_its_curves_sb3_included(tmp_path):
    root = tmp_path / "runs"
    make_run(root / "runs", "ddpg+her-seed0", 0.8)  # its own run folder: not counted twice
    curves = {"ddpg+her": [[[1000, 0.2], [2000, 0.8]]], "sb3-td3+her": [[[1000, 0.1], [2000, 0.4]]]}
    (root / "her.json").write_text(json.dumps({"env": ENV, "eval_every": 1000, "curves": curves}))
    r = report(tmp_path, baseline="ddpg+her")["envs"][ENV]
    assert {v: d["runs"] for v, d in r["variants"].items()} == {"ddpg+her": 1, "sb3-td3+her": 1}
    assert r["variants"]["sb3-td3+her"]["metrics"]["env_steps_to_50"]["per_run"] == [3000.0]
    assert r["probability_of_improvement"]["sb3-td3+her"]["final_success"]["p"] == 0.0


@pytest.mark.parametrize("setup, kw, words", [
    (lambda root: root.mkdir(parents=True), {}, "no run folders"),
    (lambda root: make_run(root, "a-seed0", 0.5), {"baseline": "ddpg"}, "baseline 'ddpg'"),
    (lambda root: (make_run(root, "a-seed0", 0.5) / "metrics.jsonl").write_text(""), {},
     "runs with no finished epoch"),
    (lambda root: (make_run(root, "a-seed0", 0.5),
                   make_run(root, "x/a-seed1", 1.0, table2=True, solved_at=2)),
     {}, "cannot be compared as one group"),
    (lambda root: (make_run(root, "a-seed0", 0.5), make_run(root, "x/a-seed1", 0.6, action_l2=0.02)),
     {}, "differ in action_l2 (0.0, 0.02)"),
    (lambda root: make_run(root, "a-seed0", 0.5), {"env": "PointMaze_UMaze-v3"},
     "no runs of 'PointMaze_UMaze-v3'"),
])
def test_bad_input_is_one_line(tmp_path, capsys, setup, kw, words):
    setup(tmp_path / "runs")
    with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
        report(tmp_path, **kw)
    args = ["report", str(tmp_path / "runs"), "--out", str(tmp_path / "o")]
    for k, v in kw.items():
        args += [f"--{k}", v]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert not (tmp_path / "o" / "report.json").exists()


def test_tagged_folders_keep_the_same_variant_apart(tmp_path, capsys):
    """``TAG=DIR``: the same variant in two folders (an agent with and without a switch) becomes two
    groups, ``VARIANT@TAG``, each with its own runs, and one can be the baseline; a bad tag is named."""
    for i, f in enumerate([0.2, 0.3, 0.4]):
        make_run(tmp_path / "off", f"a-seed{i}", f)
        make_run(tmp_path / "on", f"a-seed{i}", f + 0.5)
    out = tmp_path / "out"
    assert main(["report", f"off={tmp_path / 'off'}", f"on={tmp_path / 'on'}", "--baseline", "a@off",
                 "--out", str(out), "--reps", "100"]) == 0
    env = json.loads((out / "report.json").read_text())["envs"][ENV]
    assert sorted(env["variants"]) == ["a@off", "a@on"]
    assert env["variants"]["a@on"]["metrics"]["final_success"]["per_run"] == pytest.approx([0.7, 0.8, 0.9])
    assert env["probability_of_improvement"]["a@on"]["final_success"]["p"] == 1.0
    assert main(["report", f"x/y={tmp_path / 'off'}"]) == 2
    assert "TAG=DIR" in capsys.readouterr().err


def test_a_variant_interval_is_its_own_runs_alone(tmp_path):
    """Each variant's IQM interval comes from a bootstrap stream of its own over its runs in seed
    order: the same runs give the same interval whatever other variants share the report and whatever
    order the runs were found in; a key a run's config lacks counts as its default (no error)."""
    finals = [0.1, 0.5, 0.35, 0.8, 0.6, 0.2]
    for i, f in enumerate(finals):
        extra = {"action_l2": 0.0} if i % 2 else {}  # the default, written or not
        make_run(tmp_path / "alone", f"a-seed{i}", f, seed=i, **extra)
        make_run(tmp_path / "beside", f"a-seed{i}", f, seed=i)
        make_run(tmp_path / "beside", f"b-seed{i}", 1.0 - f, seed=i)
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    alone = build_report([tmp_path / "alone"], tmp_path / "o1", reps=300, plots=False)
    assert np.random.random() == before  # the caller's global random state is left as it was
    np.random.seed(7)  # and the report does not depend on it
    beside = build_report([tmp_path / "beside"], tmp_path / "o2", reps=300, plots=False)
    ci = [r["envs"][ENV]["variants"]["a"]["metrics"]["final_success"]["ci"] for r in (alone, beside)]
    assert ci[0] == ci[1]
    from coe_mj.experiments.report import find_runs

    runs = find_runs([tmp_path / "alone"])
    shuffled = build_report([], tmp_path / "o3", reps=300, plots=False, runs=runs[::-1])
    assert shuffled["envs"][ENV]["variants"]["a"]["metrics"]["final_success"]["ci"] == ci[0]
    assert shuffled["envs"][ENV]["variants"]["a"]["metrics"]["final_success"]["per_run"] == finals


def test_cells_say_what_the_numbers_cannot(tmp_path):
    """A level no run reached reads "not reached" (its scores are budgets), a comparison where neither
    side reached it "neither reached", a single run has no interval, and identical runs read "tied"."""
    from coe_mj.experiments.report import markdown

    for i in range(3):
        make_run(tmp_path / "runs", f"base-seed{i}", 0.2 + 0.01 * i)  # never reaches 50%
        make_run(tmp_path / "runs", f"twin-seed{i}", 0.2 + 0.01 * i)
        make_run(tmp_path / "runs", f"good-seed{i}", 0.95)  # 50% at epoch 3, 90% at epoch 5
    make_run(tmp_path / "runs", "lone-seed0", 0.95)
    r = report(tmp_path, baseline="base")
    v = r["envs"][ENV]["variants"]
    assert v["base"]["metrics"]["env_steps_to_50"]["reached"] == 0
    assert v["good"]["metrics"]["env_steps_to_90"]["reached"] == 3
    assert v["base"]["metrics"]["final_success"]["reached"] is None
    table, poi = markdown(r).split("Probability of improvement")
    assert table.count("| base |") == 1 and "| base | 3 | 0.21 [" in table
    assert next(x for x in table.splitlines() if x.startswith("| base |")).endswith(
        "| not reached | not reached |")
    assert "[" not in next(x for x in table.splitlines() if x.startswith("| lone |"))  # its scores alone
    assert next(x for x in poi.splitlines() if x.startswith("| twin |")).endswith(
        "| neither reached | neither reached |")
    assert next(x for x in poi.splitlines() if x.startswith("| lone |")) == \
        "| lone | " + " | ".join(["1.00 (one run: no interval)"] * 3) + " |"


def test_alternates_report_the_averaged_actor_as_its_own_variant(tmp_path):
    """``--alternates``: a run's averaged-actor evaluations (``eval_average_success_rate`` in a run
    folder's metrics, ``average_curve`` in a her.json run entry) become the variant ``VARIANT~average``
    beside the run's own, with their own finals and probability of improvement; off by default."""
    root = tmp_path / "runs"
    for i, f in enumerate([0.4, 0.5, 0.6]):
        d = make_run(root / "folders", f"a-seed{i}", f)
        rows = [json.loads(x) for x in (d / "metrics.jsonl").read_text().splitlines()]
        for r in rows:
            r["eval_average_success_rate"] = r["eval_success_rate"] + 0.3
        (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    entries = [{"seed": 0, "average_curve": [[1000, 0.5], [2000, 0.9]]},
               {"seed": 1, "average_curve": [[1000, 0.4], [2000, 0.7]]}]
    (root / "cmp" / "her.json").parent.mkdir(parents=True)
    (root / "cmp" / "her.json").write_text(json.dumps({
        "env": ENV, "eval_every": 1000, "runs": {"b": entries},
        "curves": {"b": [[[1000, 0.2], [2000, 0.6]], [[1000, 0.3], [2000, 0.5]]]}}))
    assert sorted(report(tmp_path)["envs"][ENV]["variants"]) == ["a", "b"]
    r = report(tmp_path, baseline="a", alternates=True)["envs"][ENV]
    assert sorted(r["variants"]) == ["a", "a~average", "b", "b~average"]
    finals = {v: d["metrics"]["final_success"]["per_run"] for v, d in r["variants"].items()}
    assert finals["a~average"] == pytest.approx([0.7, 0.8, 0.9])
    assert finals["a"] == pytest.approx([0.4, 0.5, 0.6])
    assert finals["b~average"] == pytest.approx([0.9, 0.7]) and finals["b"] == pytest.approx([0.6, 0.5])
    assert r["probability_of_improvement"]["a~average"]["final_success"]["p"] == 1.0
