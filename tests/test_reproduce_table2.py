"""coe-mj table2 on a tiny budget: its jobs run as one sweep, its outputs, resuming."""

import json
import subprocess
import sys

import pytest

pytest.importorskip("ray")

def run(*args):
    return subprocess.run([sys.executable, "-m", "coe_mj.cli", "table2", *args], capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow  # ~51 s: the table2 job end to end on Ray
def test_tiny_reproduction_runs_as_a_sweep_and_resumes(tmp_path):
    out = tmp_path / "t2"
    args = ["--seeds", "2", "--preset", "smoke", "--max-epochs", "1", "--variants", "ddpg,coe-ddpg-bounded",
            "--set", 'env_kwargs={"half_size": 4.0}', "--set", "updates_per_epoch=50", "--report-reps", "200",
            "--out", str(out)]
    first = run(*args)
    assert first.returncode == 0, first.stderr
    data = json.loads((out / "table2.json").read_text())
    assert [r["seed"] for r in data["per_seed"]["coe-ddpg-bounded"]] == [0, 1]
    assert "coe-ddpg-bounded" in data["comparisons"]
    assert (out / "table2.md").is_file() and (out / "table2_figure1.png").is_file()
    rep = json.loads((out / "table2_report.json").read_text())["envs"]["coe_mj/ContinuousGrid-v0"]
    assert set(rep["variants"]) == {"ddpg", "coe-ddpg-bounded"} and rep["baseline"] == "ddpg"
    assert rep["variants"]["ddpg"]["runs"] == 2 and "epochs_to_solve" in rep["variants"]["ddpg"]["metrics"]
    assert "As the field reports it" in (out / "table2.md").read_text()
    manifest = json.loads((out / "sweep.json").read_text())
    assert len(manifest["jobs"]) == 4 and {j["state"] for j in manifest["jobs"]} == {"done"}
    assert len(manifest["sessions"]) == 1 and manifest["wall_seconds"] > 0
    assert data["timing"]["sweep_wall_seconds"] == manifest["wall_seconds"]
    assert data["timing"]["job_seconds_total"] == pytest.approx(
        sum(r["wall_seconds"] for rows in data["per_seed"].values() for r in rows))
    assert data["complete"] and data["seeds_done"] == 2
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics.jsonl")}
    assert run(*args).returncode == 0
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics.jsonl")} == stamps
    # a rerun with nothing left to do adds no invocation to the wall time
    assert json.loads((out / "sweep.json").read_text())["sessions"] == manifest["sessions"]

    # a sweep with seed 1 unfinished for one variant: the partial summary keeps seed 0 only
    (out / "runs" / "ContinuousGrid-v0" / "ddpg-seed1" / "summary.json").unlink()
    part = run(*args, "--summarise-only")
    assert part.returncode == 0, part.stderr
    data = json.loads((out / "table2.json").read_text())
    assert not data["complete"] and data["seeds_done"] == 1
    assert [r["seed"] for r in data["per_seed"]["ddpg"]] == [0]
    assert "Partial" in (out / "table2.md").read_text()
    assert not (out / "runs" / "ContinuousGrid-v0" / "ddpg-seed1" / "summary.json").exists()  # ran nothing
    other = run(*[a if a != "2" else "3" for a in args], "--summarise-only")
    assert other.returncode == 2 and "different grid" in other.stderr


def test_bad_variant_is_one_line():
    out = run("--variants", "nope")
    assert out.returncode == 2 and "unknown --variants 'nope'" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    out = run("--seeds", "0")
    assert out.returncode == 2 and "--seeds and --max-epochs must be >= 1, got 0 and 30" in out.stderr
