"""Checkpoints hold data only and are checked on load: crafted, old, damaged and mismatched files end in
one line and exit 2, run nothing and overwrite nothing (coe_mj/training/checkpoint.py)."""

import io
import json
import shutil

import numpy as np
import pytest
import torch

from coe_mj.cli import main
from coe_mj.tabular.table1 import check_table_budget, table_memory
from coe_mj.training.checkpoint import CHECKPOINT, load_checkpoint, tensors_to_arrays
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import train

SMALL = {"env_kwargs": {"half_size": 4.0}, "updates_per_epoch": 30, "steps_per_epoch": 300,
         "exploration_steps": 300, "eval_episodes": 5}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("ckpt") / "run"
    train(preset_config("smoke", epochs=1, **SMALL), run)
    return run


@pytest.fixture
def run(trained, tmp_path):
    dst = tmp_path / "run"
    shutil.copytree(trained, dst)
    return dst


def cli(capsys, *args):
    rc = main([str(a) for a in args])
    err = capsys.readouterr().err
    return rc, err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def rewrite(run, change):
    ckpt = torch.load(run / CHECKPOINT, weights_only=True)
    change(ckpt)
    torch.save(ckpt, run / CHECKPOINT)


def test_checkpoint_is_data_only_and_round_trips(run):
    ckpt = load_checkpoint(run)  # weights_only=True inside
    assert ckpt["format"] == 2
    assert isinstance(ckpt["replay"]["state"], torch.Tensor)
    assert isinstance(ckpt["rng"]["state"]["state"], int)
    json.dumps(ckpt["config"]), json.dumps(ckpt["progress"])  # plain values


class _Creates:
    """Unpickling this opens (creates) a file: what a crafted checkpoint could do with os.system."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing(run, tmp_path, capsys):
    marker = tmp_path / "pwned"
    ckpt = torch.load(run / CHECKPOINT, weights_only=True)
    ckpt["config"] = _Creates(marker)
    torch.save(ckpt, run / CHECKPOINT)
    before = (run / CHECKPOINT).read_bytes()
    for args in (["video", "--env", "coe_mj/ContinuousGrid-v0", "--policy", run, "--out", tmp_path / "v.mp4"],
                 ["train", "--resume", run]):
        rc, err = cli(capsys, *args)
        assert rc == 2
        line = one_line(err)
        assert "refused" in line and "io.open" in line, line
        assert not marker.exists()
    assert (run / CHECKPOINT).read_bytes() == before


def test_old_format_is_named_and_upgraded_on_request(run, capsys):
    ckpt = torch.load(run / CHECKPOINT, weights_only=True)
    del ckpt["format"]
    ckpt["replay"] = tensors_to_arrays(ckpt["replay"])  # what format 1 stored: numpy arrays
    ckpt["rng"] = {**ckpt["rng"], "extra": np.float64(1.0)}
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    (run / CHECKPOINT).write_bytes(buf.getvalue())
    rc, err = cli(capsys, "train", "--resume", run)
    assert rc == 2 and "written before checkpoint format 2" in one_line(err)
    rc, err = cli(capsys, "upgrade-checkpoint", run)
    assert rc == 2 and "--trusted" in one_line(err)
    assert cli(capsys, "upgrade-checkpoint", run, "--trusted")[0] == 0
    assert load_checkpoint(run)["format"] == 2
    rc, err = cli(capsys, "upgrade-checkpoint", run, "--trusted")
    assert rc == 2 and "already format 2" in one_line(err)


@pytest.mark.parametrize("change, words", [
    (lambda c: c.pop("agent"), "missing key(s) ['agent']"),
    (lambda c: c.update(surprise=1), "unexpected key(s) ['surprise']"),
    (lambda c: c.update(format=7), "has format 7"),
    (lambda c: c["agent"]["critic"].update({k: torch.zeros(3, 3) for k in list(c["agent"]["critic"])[:1]}),
     "has shape [3, 3]"),
    (lambda c: c["agent"].pop("generator"), "missing ['generator']"),
    (lambda c: c["replay"].update(state=c["replay"]["state"][:, :1]), "replay field 'state'"),
    (lambda c: c["config"].update(hidden=7), "hidden (7 in the checkpoint, 64 in config.json)"),
    (lambda c: c["progress"].update(epoch=5), "at epoch 5 but holds 1 epochs"),
    (lambda c: c.update(torch_rng=torch.zeros(3)), "RNG state is damaged"),
])
def test_a_mismatched_checkpoint_names_what_differs(run, capsys, change, words):
    rewrite(run, change)
    stamps = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    rc, err = cli(capsys, "train", "--resume", run)
    assert rc == 2 and words in one_line(err), err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == stamps


def test_a_checkpoint_of_another_network_size_is_named_by_video(run, tmp_path, capsys):
    rewrite(run, lambda c: c["agent"]["actor"].update(
        {k: torch.zeros(5, *v.shape[1:]) for k, v in list(c["agent"]["actor"].items())[:1]}))
    rc, err = cli(capsys, "video", "--env", "coe_mj/ContinuousGrid-v0", "--policy", run,
                  "--out", tmp_path / "v.mp4")
    assert rc == 2 and "another network size or env" in one_line(err)
    assert not (tmp_path / "v.mp4").exists()


def test_truncated_checkpoint_or_metrics_end_in_one_line_and_change_nothing(run, capsys):
    data = (run / CHECKPOINT).read_bytes()
    (run / CHECKPOINT).write_bytes(data[: len(data) // 2])
    metrics = (run / "metrics.jsonl").read_bytes()
    rc, err = cli(capsys, "train", "--resume", run)
    assert rc == 2 and "truncated or corrupt" in one_line(err)
    assert (run / CHECKPOINT).read_bytes() == data[: len(data) // 2]
    assert (run / "metrics.jsonl").read_bytes() == metrics
    (run / CHECKPOINT).write_bytes(data)
    (run / "metrics.jsonl").write_bytes(metrics[:-7])
    rc, err = cli(capsys, "train", "--resume", run, "--epochs", "2")
    assert rc == 2 and "metrics.jsonl' line 1 is not JSON" in one_line(err)
    assert (run / "metrics.jsonl").read_bytes() == metrics[:-7]
    (run / "config.json").write_text("{not json")
    rc, err = cli(capsys, "train", "--resume", run)
    assert rc == 2 and "config.json" in one_line(err)


def test_resume_after_the_checks_still_continues(run, capsys):
    assert cli(capsys, "train", "--resume", run, "--epochs", "2")[0] == 0
    assert [json.loads(x)["epoch"] for x in (run / "metrics.jsonl").read_text().splitlines()] == [1, 2]


@pytest.mark.parametrize("field, words", [("replay_capacity=10000000000", "replay 531"),
                                          ("hidden=100000000", "hidden=100,000,000")])
def test_train_refuses_a_config_that_does_not_fit_in_memory(tmp_path, capsys, field, words):
    rc, err = cli(capsys, "train", "--preset", "smoke", "--set", field, "--out", tmp_path / "r")
    line = one_line(err)
    assert rc == 2 and words in line and "GiB available" in line
    assert not (tmp_path / "r").exists()


def test_tabular_refuses_a_board_whose_tables_do_not_fit(capsys):
    rc, err = cli(capsys, "tabular", "--size", "100000")
    line = one_line(err)
    assert rc == 2 and "GiB" in line and "available" in line and "min-plus operations" in line
    assert table_memory(1000) == 1000 ** 2 * (16 + 3 * 2)
    with pytest.raises(Exception, match="need about"):
        check_table_budget(10_000, "a board", memory=2**30)
    check_table_budget(100, "a board", memory=2**30)  # fits: no error
