"""Faults a shared machine has: two writers on one folder, and a disk that refuses a write."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coe_mj import artifacts
from coe_mj.cli import main

SMALL = ["--set", 'env_kwargs={"half_size": 4.0}', "--set", "updates_per_epoch=50", "--no-tensorboard"]
TRAIN = ["train", "--algo", "ddpg", "--preset", "smoke", *SMALL]
TIMING = {"wall_seconds", "steps_per_second", "updates_per_second"}


def metrics(run: Path) -> list[dict]:
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def checkpoint_epoch(run: Path) -> int:
    from coe_mj.training.checkpoint import load_checkpoint

    return load_checkpoint(run)["progress"]["epoch"]


@pytest.fixture
def holder(tmp_path):
    """``hold(folder)``: another process holding ``folder``'s lock until the test ends (then killed by its
    PID, as a writer that dies would be)."""
    procs = []

    def hold(folder: Path) -> int:
        code = ("import sys, time\nfrom coe_mj.artifacts import folder_lock\n"
                "with folder_lock(sys.argv[1], 'a test holder'):\n    print('held', flush=True)\n"
                "    time.sleep(120)\n")
        p = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, text=True)
        procs.append(p)
        assert p.stdout.readline().strip() == "held"
        return p.pid

    yield hold
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
        p.wait()


def test_a_second_writer_is_refused_in_one_line_and_writes_nothing(tmp_path, holder, capsys):
    run, fresh = tmp_path / "run", tmp_path / "fresh"
    assert main([*TRAIN, "--epochs", "1", "--out", str(run)]) == 0  # a finished run to resume
    before = {p: p.stat().st_mtime_ns for p in run.iterdir() if p.name != artifacts.LOCK}
    pids = holder(run), holder(fresh)
    capsys.readouterr()
    for args, pid in ((["train", "--resume", str(run), "--epochs", "2"], pids[0]),
                      ([*TRAIN, "--epochs", "1", "--out", str(fresh)], pids[1])):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert f"is being written by process {pid} (a test holder)" in err, err
        assert len(err.strip().splitlines()) == 1
    assert {p: p.stat().st_mtime_ns for p in run.iterdir() if p.name != artifacts.LOCK} == before
    assert sorted(p.name for p in fresh.iterdir()) == [artifacts.LOCK]


def test_a_sweep_folder_has_one_writer(tmp_path, holder, capsys):
    out = tmp_path / "sweep"
    pid = holder(out)
    assert main(["sweep", "--algo", "ddpg", "--seeds", "1", "--preset", "smoke", "--epochs", "1", *SMALL[:-1],
                 "--out", str(out)]) == 2
    assert f"is being written by process {pid}" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [artifacts.LOCK]  # no manifest, no runs


def test_a_killed_writer_leaves_no_stale_lock(tmp_path, holder):
    folder = tmp_path / "f"
    pid = holder(folder)
    with pytest.raises(Exception, match=f"process {pid}"):
        with artifacts.folder_lock(folder, "second"):
            pass
    os.kill(pid, signal.SIGKILL)
    for _ in range(100):  # the kernel drops the lock with the process
        try:
            with artifacts.folder_lock(folder, "after"):
                return
        except Exception:
            time.sleep(0.05)
    pytest.fail("the lock of a killed process was not released")


def refuse(monkeypatch, name: str, at: int, code: int = errno.ENOSPC):
    """Make the ``at``-th atomic write of a file called ``name`` fail as a full (or other) disk would."""
    calls = {"n": 0}
    real = artifacts.publish

    def publish(tmp, path):
        if Path(path).name == name:
            calls["n"] += 1
            if calls["n"] == at:
                raise OSError(code, os.strerror(code))
        real(tmp, path)

    monkeypatch.setattr(artifacts, "publish", publish)
    return calls


@pytest.mark.parametrize("name, at, kept", [("checkpoint.pt", 3, 1), ("metrics.jsonl", 2, 2)])
def test_a_full_disk_is_one_line_and_the_run_resumes_to_the_uninterrupted_metrics(
        tmp_path, monkeypatch, capsys, name, at, kept):
    """The exploration's checkpoint is the first write of checkpoint.pt, so the third is epoch 2's; the
    second write of metrics.jsonl is epoch 2's, after its checkpoint."""
    ref, run = tmp_path / "ref", tmp_path / "run"
    assert main([*TRAIN, "--epochs", "3", "--out", str(ref)]) == 0
    refuse(monkeypatch, name, at)
    capsys.readouterr()
    assert main([*TRAIN, "--epochs", "3", "--out", str(run)]) == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert f"cannot write '{run / name}': No space left on device" in err
    assert f"keeps epoch {kept}" in err and f"coe-mj train --resume {run}" in err
    assert checkpoint_epoch(run) == kept
    assert [r["epoch"] for r in metrics(run)] == [1]  # never ahead of the checkpoint; rewritten on resume
    assert not list(run.glob(".*.tmp"))  # no temporary file left behind
    monkeypatch.undo()
    assert main(["train", "--resume", str(run)]) == 0
    assert metrics(run) == metrics(ref)


def test_a_read_only_place_for_any_writer_is_one_line(tmp_path, monkeypatch, capsys):
    refuse(monkeypatch, "t.json", 1, errno.EROFS)
    board = tmp_path / "b.txt"
    board.write_text("....\n.#..\n....\n")
    assert main(["tabular", "--board", str(board), "--distances", "2", "--json",
                 str(tmp_path / "t.json")]) == 3
    err = capsys.readouterr().err
    assert f"cannot write '{tmp_path / 't.json'}': Read-only file system" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "t.json").exists()


def test_a_resume_beside_a_running_training_is_refused_and_the_first_finishes(tmp_path, capsys):
    """Two real writers: a training run in another process, and ``--resume`` on its folder here."""
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "coe_mj.cli", *TRAIN[:-1], "--set", "updates_per_epoch=400", "--epochs", "4",
           "--no-tensorboard", "--out", str(run)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    try:
        for _ in range(1200):  # its first checkpoint (after exploration): a run to resume
            if (run / "checkpoint.pt").is_file() and proc.poll() is None:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the training ended before the test could race it"
        assert main(["train", "--resume", str(run)]) == 2
        err = capsys.readouterr().err
        assert f"is being written by process {proc.pid} (coe-mj training ddpg" in err, err
        out, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0
    assert [r["epoch"] for r in metrics(run)] == [1, 2, 3, 4]


def test_a_refused_tensorboard_write_is_one_line_and_the_run_resumes(tmp_path, monkeypatch, capsys):
    """TensorBoard's writer thread raises a refused write on the next call; epoch 2's events are written
    before its checkpoint, so the folder keeps epoch 1 and the resume purges the events past it."""
    from torch.utils.tensorboard import SummaryWriter

    train = [a for a in TRAIN if a != "--no-tensorboard"]
    ref, run = tmp_path / "ref", tmp_path / "run"
    assert main([*train, "--epochs", "3", "--out", str(ref)]) == 0
    calls = {"n": 0}
    real = SummaryWriter.flush

    def flush(self):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(self)

    monkeypatch.setattr(SummaryWriter, "flush", flush)
    capsys.readouterr()
    assert main([*train, "--epochs", "3", "--out", str(run)]) == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert f"cannot write '{run / 'events.out.tfevents.*'}': No space left on device" in err
    assert "keeps epoch 1" in err and checkpoint_epoch(run) == 1
    monkeypatch.undo()
    assert main(["train", "--resume", str(run)]) == 0
    assert metrics(run) == metrics(ref)


@pytest.fixture
def small_disk(tmp_path):
    """``resize(kib)``: a tmpfs of that size mounted on a folder of the test's own (remounted to resize);
    skipped where this user may not mount (the test then relies on the injected errors above)."""
    where = tmp_path / "disk"
    where.mkdir()
    mounted = []

    def resize(kib: int) -> Path:
        opts = f"size={kib}k" if not mounted else f"remount,size={kib}k"
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)], capture_output=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a small file system here: {r.stderr.decode().strip()}")
        mounted.append(True)
        return where

    yield resize
    if mounted:
        subprocess.run(["umount", str(where)], check=True)


def test_a_real_full_disk_is_one_line_for_training_and_video_and_the_run_resumes(
        tmp_path, small_disk, capsys):
    disk = small_disk(120)
    out = disk / "v.mp4"
    capsys.readouterr()
    assert main(["video", "--env", "coe_mj/ContinuousGrid-v0", "--policy", "random", "--episodes", "40",
                 "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert f"cannot write '{out}': No space left on device (the video encoder" in err
    assert list(disk.iterdir()) == []  # no video, no temporary file
    train = [a for a in TRAIN if a != "--no-tensorboard"]
    ref, run = tmp_path / "ref", disk / "run"
    assert main([*train, "--epochs", "3", "--out", str(ref)]) == 0
    capsys.readouterr()
    assert main([*train, "--epochs", "3", "--out", str(run)]) == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "No space left on device" in err, err
    assert not list(run.glob(".*.tmp"))
    small_disk(64 * 1024)  # space freed
    if (run / "checkpoint.pt").is_file():
        assert main(["train", "--resume", str(run)]) == 0
    else:  # refused before the first checkpoint: the run starts again
        assert main([*train, "--epochs", "3", "--out", str(run)]) == 0
    assert metrics(run) == metrics(ref)
