"""coe-mj compare end to end on a tiny grid budget: aligned evaluation points, outputs, the SB3
update schedule, and an interrupted comparison resuming run by run."""

import importlib
import json
import shlex

import pytest

from coe_mj.cli import main


def compare(argv: list[str]) -> int:
    return main(["compare", *argv])


@pytest.fixture(scope="module")
def compare_her():
    return importlib.import_module("coe_mj.experiments.compare")


@pytest.mark.parametrize("ratio, schedule", [(0.25, (4, 1)), (0.6, (5, 3)), (1.0, (1, 1)), (2.0, (1, 2))])
def test_sb3_makes_the_same_updates_per_env_step(compare_her, ratio, schedule):
    s = compare_her.sb3_schedule(ratio)
    assert (s["train_freq"], s["gradient_steps"]) == schedule
    assert s["gradient_steps"] / s["train_freq"] == pytest.approx(ratio)


def test_comparison_on_a_tiny_budget_writes_its_outputs_and_resumes(compare_her, tmp_path, monkeypatch):
    from coe_mj.artifacts import COMMAND_ENV

    out = tmp_path / "her"
    argv = ["--env", "coe_mj/ContinuousGrid-v0", "--preset", "smoke", "--seeds", "1", "--steps", "1500",
            "--eval-every", "500", "--variants", "ddpg+her,sb3-td3+her", "--video-episodes", "1",
            "--report-reps", "200", "--out", str(out)]
    # what a user's shell would record (under pytest the process's own command line is pytest's)
    monkeypatch.setenv(COMMAND_ENV, shlex.join(["coe-mj", "compare", *argv]))
    assert compare(argv) == 0
    data = json.loads((out / "her.json").read_text())
    # smoke: 500 exploration steps, then evaluations every 500 env steps, the same points for both
    for v in ("ddpg+her", "sb3-td3+her"):
        (curve,) = data["curves"][v]
        assert [s for s, _ in curve] == [1000, 1500]
        assert all(0.0 <= r <= 1.0 for _, r in curve)
        assert data["summary"][v]["final_success_per_seed"] == [curve[-1][1]]
        assert data["runs"][v][0]["seed"] == 0 and data["runs"][v][0]["wall_seconds"] > 0
        assert "git_revision" in data["runs"][v][0]
    # smoke's 600 updates per 1,000 steps: ours 300 per 500-step epoch, SB3 3 every 5 steps
    assert data["sb3_schedule"] == {"train_freq": 5, "gradient_steps": 3}
    td3 = json.loads((out / "runs" / "sb3-td3+her-seed0" / "curve.json").read_text())["settings"]["sb3"]
    assert td3["action_noise_std"] == 0.2 and td3["buffer_size"] == 10_000
    metrics = [json.loads(line) for line in (out / "runs" / "ddpg+her-seed0" / "metrics.jsonl").open()]
    assert [m["updates"] for m in metrics] == [300, 600]
    assert data["video"]["variant"] == "ddpg+her" and (out / "ddpg_her_best.mp4").stat().st_size > 0
    assert (out / "her_curves.png").stat().st_size > 0
    assert 0.0 <= data["straight_line_success"] <= 1.0
    assert "| ddpg+her |" in (out / "her.md").read_text()
    rep = json.loads((out / "her_report.json").read_text())["envs"]["coe_mj/ContinuousGrid-v0"]
    assert set(rep["variants"]) == {"ddpg+her", "sb3-td3+her"} and rep["baseline"] == "ddpg+her"
    assert rep["variants"]["sb3-td3+her"]["metrics"]["final_success"]["per_run"] == [curve[-1][1]]
    assert "As the field reports it" in (out / "her.md").read_text()

    # a second call with the same settings reuses every finished run; other settings run again
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/curve.json")}
    assert len(stamps) == 2
    assert compare(argv) == 0
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/curve.json")} == stamps
    assert json.loads((out / "her.json").read_text())["curves"] == data["curves"]
    # the runs are the jobs of one sweep; SB3's a call job like ours
    manifest = json.loads((out / "sweep.json").read_text())
    assert {j["id"]: j["state"] for j in manifest["jobs"]} == {"ddpg+her-seed0": "done",
                                                                "sb3-td3+her-seed0": "done"}
    assert manifest["grid"]["kind"] == "compare_her" and manifest["grid"]["steps"] == 1500

    # our run interrupted after its last checkpoint (record not yet written) resumes, not restarts
    ours = out / "runs" / "ddpg+her-seed0"
    (ours / "curve.json").unlink()
    metrics_stamp = (ours / "metrics.jsonl").stat().st_mtime_ns
    assert compare(argv) == 0
    assert (ours / "metrics.jsonl").stat().st_mtime_ns == metrics_stamp
    resumed = json.loads((ours / "curve.json").read_text())
    assert resumed["curve"] == [list(p) for p in data["curves"]["ddpg+her"][0]]
    # its minutes are the whole run's, not the resuming process's (which trained nothing)
    epochs_wall = sum(json.loads(line)["wall_seconds"] for line in (ours / "metrics.jsonl").open())
    assert resumed["wall_seconds"] >= epochs_wall > 0
    # so does SB3's: its checkpoint after the last evaluation holds the whole curve, nothing is trained
    sb3 = out / "runs" / "sb3-td3+her-seed0"
    (sb3 / "curve.json").unlink()
    assert compare(argv) == 0
    record = json.loads((sb3 / "curve.json").read_text())
    assert record["resumed_at_env_steps"] == 1500
    assert record["curve"] == [list(p) for p in data["curves"]["sb3-td3+her"][0]]
    # another budget in the same folder is another sweep: one line, exit 2
    assert compare([a if a != "1500" else "2000" for a in argv]) == 2
    # --summarise-only over two seeds, one finished: seed 0's outputs, seed 1 named missing, nothing run
    two = list(argv)
    two[two.index("--seeds") + 1] = "2"
    assert compare([*two, "--summarise-only"]) == 0
    partial = json.loads((out / "her.json").read_text())
    assert partial["missing_runs"] == ["ddpg+her-seed1", "sb3-td3+her-seed1"]
    assert partial["curves"] == data["curves"] and partial["video"]["seed"] == 0
    assert not (out / "runs" / "ddpg+her-seed1").exists()
    assert "Partial (`--summarise-only`): 2 of 4 runs" in (out / "her.md").read_text()
    assert compare([*two, "--summarise-only", "--steps", "2000"]) == 2  # nothing finished with these
    # the run folders gone (a fresh clone holds only her.json): --keep-recorded keeps what her.json records
    import shutil

    shutil.rmtree(out / "runs")
    assert compare([*argv, "--summarise-only"]) == 2  # nothing finished here
    assert compare([*two, "--summarise-only", "--keep-recorded"]) == 0
    kept = json.loads((out / "her.json").read_text())
    assert kept["curves"] == data["curves"] and kept["summary"] == partial["summary"]
    assert kept["recorded_runs"] == ["ddpg+her-seed0", "sb3-td3+her-seed0"]
    assert kept["runs"]["ddpg+her"][0]["git_revision"] == data["runs"]["ddpg+her"][0]["git_revision"]
    assert "Kept from this folder's earlier `her.json`" in (out / "her.md").read_text()
    # a her.json written with other settings is not these runs; --keep-recorded alone runs nothing
    assert compare([*two, "--summarise-only", "--keep-recorded", "--set", "tau=0.5"]) == 2
    assert compare([*two, "--keep-recorded"]) == 2


def test_bad_arguments_exit_2(compare_her, tmp_path, capsys):
    assert compare(["--variants", "ddpg+her,nope", "--out", str(tmp_path)]) == 2
    assert compare(["--updates-per-step", "0", "--out", str(tmp_path)]) == 2
    assert compare(["--video-episodes", "-1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown --variants 'nope'" in err
    assert "--updates-per-step must be a finite number > 0, got 0.0" in err
    assert "--video-episodes must be >= 0, got -1" in err
    for bad in ("inf", "nan"):  # found by the CLI fuzz
        assert compare(["--updates-per-step", bad, "--out", str(tmp_path)]) == 2
        assert f"--updates-per-step must be a finite number > 0, got {bad}" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_tqc_her_trains_on_the_same_protocol(compare_her, tmp_path):
    """sb3-contrib's TQC+HER (opt-in, not in the default --variants) gets the same evaluation points, shared
    settings and update schedule as SB3's TD3/SAC; its entropy, not action noise, explores."""
    import argparse

    pytest.importorskip("sb3_contrib")
    args = argparse.Namespace(env="coe_mj/ContinuousGrid-v0", preset="smoke", steps=1500, eval_every=500,
                              updates_per_step=0.6, set=[], sb3_continuing=False)
    opts = compare_her.sb3_options(args, "sb3-tqc+her")
    assert "action_noise_std" not in opts and (opts["train_freq"], opts["gradient_steps"]) == (5, 3)
    result = compare_her.run_sb3("sb3-tqc+her", args, 0, tmp_path / "run", {"settings": "these"})
    assert [s for s, _ in result["curve"]] == [1000, 1500]
    assert all(0.0 <= r <= 1.0 for _, r in result["curve"])
    assert "sb3-tqc+her" not in compare_her.DEFAULT_VARIANTS and "sb3-tqc+her" in compare_her.SB3


def test_escape_curves_are_summarised_and_drawn_only_where_every_run_has_one(compare_her, tmp_path):
    """``eval_stall_escape_steps``: a variant whose runs all carry an ``escape_curve`` gets its final,
    lowest-after-90% and steps-to-90% with escapes beside the plain ones; a variant with one run
    lacking it gets none; the plot draws the escape means without failing."""
    plain = [[(100, 0.5), (200, 0.92), (300, 0.88)], [(100, 0.2), (200, 0.6), (300, 0.95)]]
    escaped = [[(100, 0.6), (200, 0.95), (300, 0.97)], [(100, 0.4), (200, 0.91), (300, 0.86)]]
    runs = [{"wall_seconds": 1.0, "escape_curve": [list(p) for p in c]} for c in escaped]
    row = compare_her.summarise(plain, runs)
    assert row["min_after_90"] == [0.88, 0.95] and row["steps_to_90"] == [200, 300]
    assert row["escape_final_success_per_seed"] == [0.97, 0.86]
    assert row["escape_final_success_mean"] == pytest.approx(0.915)
    assert row["escape_min_after_90"] == [0.95, 0.86] and row["escape_steps_to_90"] == [200, 200]
    assert "escape_final_success_mean" not in compare_her.summarise(plain, [runs[0], {"wall_seconds": 1.0}])
    md = "\n".join(compare_her.summary_markdown({"coe": row}, None))
    assert "act-time stall escapes" in md
    mean = f"{row['escape_final_success_mean']:.2f}"
    assert f"| coe | {mean} | 0.97, 0.86 | 200, 200 | 0.95, 0.86 |" in md
    compare_her.plot({"coe": plain}, tmp_path / "c.png", "t", 0.5, {"escape": {"coe": escaped}})
    assert (tmp_path / "c.png").stat().st_size > 0


def test_averaged_actor_curves_get_their_finals_last_three_and_around_the_wall(compare_her, tmp_path):
    """``eval_actor_average_updates``: a variant whose runs all carry an ``average_curve`` (and an
    ``average_detour_set_curve``) gets the averaged actor's final, last three and the around-the-wall
    set's last three beside the plain numbers, in its own table, and a dash-dotted line in the plot."""
    plain = [[(100, 0.5), (200, 0.92), (300, 0.88)], [(100, 0.2), (200, 0.6), (300, 0.95)]]
    avg = [[(100, 0.4), (200, 0.9), (300, 0.94)], [(100, 0.1), (200, 0.7), (300, 0.91)]]
    walled = [[(100, 0.3), (200, 0.6), (300, 0.9)], [(100, 0.0), (200, 0.3), (300, 0.6)]]
    runs = [{"wall_seconds": 1.0, "average_curve": a, "average_detour_set_curve": w}
            for a, w in zip(avg, walled, strict=True)]
    row = compare_her.summarise(plain, runs)
    assert row["average_final_success_per_seed"] == [0.94, 0.91]
    assert row["average_final_last3_per_seed"] == pytest.approx([(0.4 + 0.9 + 0.94) / 3,
                                                                  (0.1 + 0.7 + 0.91) / 3])
    assert row["average_detour_set_last3_mean"] == pytest.approx((0.6 + 0.3) / 2)
    assert row["average_steps_to_90"] == [200, 300] and row["average_min_after_90"] == [0.9, 0.91]
    assert "escape_final_success_mean" not in row and row["final_success_per_seed"] == [0.88, 0.95]
    md = "\n".join(compare_her.summary_markdown({"coe": row}, None))
    assert "with the averaged actor" in md and "act-time stall escapes" not in md
    assert (f"| coe | 0.93 | 0.94, 0.91 | 200, 300 | 0.90, 0.91 | "
            f"{row['average_final_last3_mean']:.2f} | 0.45 |") in md
    # the curves come from the epochs' metrics (what a run folder's metrics.jsonl holds), where every
    # epoch logged them
    epochs = [{"epoch": i, "env_steps": s, "eval_average_success_rate": a, "eval_escape_success_rate": a}
              for i, (s, a) in enumerate(avg[0], 1)]
    epochs[0].pop("eval_escape_success_rate")
    assert compare_her.alternate_records(epochs) == {"average_curve": avg[0]}
    compare_her.plot({"coe": plain}, tmp_path / "a.png", "t", 0.5, {"average": {"coe": avg}})
    assert (tmp_path / "a.png").stat().st_size > 0
