"""Sweeps on Ray: the grid and its errors, finished jobs skipped, a different grid refused, and the
fault tolerance — a SIGKILLed sweep and a killed worker both end with an uninterrupted run's metrics."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coe_base.errors import ConfigError
from coe_mj.experiments.sweep import check_address, job_done, load_spec, parse_grid, plan, run_sweep
from coe_mj.training.trainer import train

pytest.importorskip("ray")

SMALL = ['env_kwargs={"half_size": 4.0}', "updates_per_epoch=100", "steps_per_epoch=500"]
STRIP = {"wall_seconds", "steps_per_second", "updates_per_second"}


SLOWER = [*SMALL, "updates_per_epoch=500"]  # epochs of a second or more: time to kill one mid-run


def _grid(algos="ddpg", seeds=1, epochs=1, overrides=SMALL):
    return parse_grid("coe_mj/ContinuousGrid-v0", algos, seeds, 0, "smoke", epochs, overrides)


def _metrics(run_dir: Path) -> list[dict]:
    rows = [json.loads(x) for x in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in STRIP} for r in rows]


@pytest.mark.parametrize("kwargs, words", [
    ({"algos": "nope"}, "unknown --algo 'nope'"),
    ({"algos": ""}, "--algo is empty"),
    ({"seeds": 0}, "seeds must be a positive integer, got 0"),
])
def test_bad_grids(kwargs, words):
    with pytest.raises(ConfigError, match=words):
        _grid(**kwargs)


def test_plan_names_the_job_with_a_bad_field(tmp_path):
    grid = parse_grid("coe_mj/ContinuousGrid-v0", "coe-ddpg-insample", 1, 0, "smoke", 1, [])
    with pytest.raises(ConfigError, match="job coe_mj/ContinuousGrid-v0 coe-ddpg-insample seed 0: "
                                          ".*relabelling"):
        plan(grid, tmp_path)
    with pytest.raises(ConfigError, match="unknown config field 'nope'"):
        plan(parse_grid("coe_mj/ContinuousGrid-v0", "ddpg", 1, 0, "smoke", 1, ["nope=1"]), tmp_path)


def test_spec_file(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('env = "coe_mj/ContinuousGrid-v0"\nseeds = 2\nseed_start = 3\npreset = "smoke"\n'
                    '[variants.base]\nalgo = "ddpg"\n[variants.bounded]\nalgo = "coe-ddpg"\n'
                    'set = ["critic_bound=gamma"]\n')
    grid = load_spec(spec)
    assert grid.seeds == [3, 4] and [v.name for v in grid.variants] == ["base", "bounded"]
    jobs = plan(grid, tmp_path / "out")
    # seed-major: a sweep stopped half-way holds the same seeds for every variant
    assert [j.id for j in jobs] == ["ContinuousGrid-v0/base-seed3", "ContinuousGrid-v0/bounded-seed3",
                                    "ContinuousGrid-v0/base-seed4", "ContinuousGrid-v0/bounded-seed4"]
    assert jobs[-1].config["critic_bound"] == "gamma"
    spec.write_text("seeds = 1\nfoo = 2\n[variants.a]\nalgo = 'ddpg'\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['foo'\]"):
        load_spec(spec)
    spec.write_text("seeds = 1\n[variants.a]\nset = []\n")
    with pytest.raises(ConfigError, match="needs an algo"):
        load_spec(spec)


def test_an_address_that_does_not_answer_fails_fast():
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="does not answer"):
        check_address("127.0.0.1:1", timeout=2.0)
    assert time.perf_counter() - t0 < 5
    with pytest.raises(ConfigError, match="HOST:PORT"):
        check_address("nonsense")


def test_sweep_runs_skips_finished_jobs_and_refuses_another_grid(tmp_path):
    out = tmp_path / "sw"
    states = run_sweep(_grid("ddpg,coe-ddpg"), out, progress=False)
    assert {v["state"] for v in states.values()} == {"done"}
    manifest = json.loads((out / "sweep.json").read_text())
    assert [j["state"] for j in manifest["jobs"]] == ["done", "done"] and manifest["git_revision"]
    from coe_mj.artifacts import command_line

    for config in out.glob("runs/*/*/config.json"):  # a run records the sweep's command, not Ray's worker's
        assert json.loads(config.read_text())["command"] == command_line() == manifest["command"]
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics.jsonl")}
    assert len(stamps) == 2
    run_sweep(_grid("ddpg,coe-ddpg"), out, progress=False)  # nothing left to run: no Ray, no training
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/metrics.jsonl")} == stamps
    before = (out / "sweep.json").read_bytes()
    with pytest.raises(ConfigError, match="different grid"):
        run_sweep(_grid("ddpg", seeds=2), out, progress=False)
    assert (out / "sweep.json").read_bytes() == before


def _reference(tmp_path, epochs):
    """The same job trained without Ray, uninterrupted."""
    (job,) = plan(_grid("ddpg", epochs=epochs, overrides=SLOWER), tmp_path / "ref")
    from coe_mj.training.config import TrainConfig

    train(TrainConfig.from_dict(job.config), job.run_dir)
    return _metrics(job.run_dir)


def _wait_for_epoch(run_dir: Path, n: int, proc=None, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        f = run_dir / "metrics.jsonl"
        if f.is_file() and len(f.read_text().splitlines()) >= n:
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the sweep ended early: {proc.stderr.read()}")
        time.sleep(0.2)
    raise AssertionError("no epoch finished in time")


@pytest.mark.slow  # ~50 s: Ray, a SIGKILL and a resumed sweep
def test_sigkilled_sweep_resumes_to_the_uninterrupted_metrics(tmp_path):
    epochs = 5
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "coe_mj.cli", "sweep", "--env", "coe_mj/ContinuousGrid-v0", "--algo", "ddpg",
           "--seeds", "1", "--preset", "smoke", "--epochs", str(epochs), "--out", str(out)]
    for s in SLOWER:
        cmd += ["--set", s]
    run_dir = out / "runs" / "ContinuousGrid-v0" / "ddpg-seed0"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _wait_for_epoch(run_dir, 1, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and the local Ray it started
    proc.wait()
    time.sleep(2)
    assert len(_metrics(run_dir)) < epochs
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "1/1 jobs done, 0 failed" in done.stdout
    assert _metrics(run_dir) == _reference(tmp_path, epochs)


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _descendants(root: int) -> list[int]:
    """The processes below ``root`` in the process tree (from /proc): what this test started."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


@pytest.mark.slow  # ~36 s
def test_a_killed_worker_is_retried_and_resumes(tmp_path):
    import threading

    epochs = 5
    out = tmp_path / "sw"
    run_dir = out / "runs" / "ContinuousGrid-v0" / "ddpg-seed0"
    killed = []

    def kill_worker():
        _wait_for_epoch(run_dir, 1)
        workers = [pid for pid in _descendants(os.getpid()) if "ray::run_job" in _cmdline(pid)]
        for pid in workers:  # only the worker of this test's own Ray: never another sweep's
            os.kill(pid, signal.SIGKILL)
        killed.append(len(workers) == 1)

    t = threading.Thread(target=kill_worker)
    t.start()
    states = run_sweep(_grid("ddpg", epochs=epochs, overrides=SLOWER), out, progress=False)
    t.join()
    assert killed == [True]
    assert states["ContinuousGrid-v0/ddpg-seed0"]["state"] == "done"
    assert _metrics(run_dir) == _reference(tmp_path, epochs)


def test_a_run_made_before_a_config_field_existed_still_counts_as_done(tmp_path):
    grid = parse_grid("coe_mj/ContinuousGrid-v0", "ddpg", 1, 0, "smoke", 1, [])
    (job,) = plan(grid, tmp_path)
    job.run_dir.mkdir(parents=True)
    saved = {k: v for k, v in job.config.items() if k != "tensorboard"}  # written by older code
    (job.run_dir / "config.json").write_text(json.dumps({"config": saved}))
    (job.run_dir / "summary.json").write_text(json.dumps({"epochs_run": 1, "solved_epoch": None}))
    assert job_done(job)
    (job.run_dir / "config.json").write_text(json.dumps({"config": {**saved, "seed": 5}}))
    assert not job_done(job)
