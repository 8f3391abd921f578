import json
import subprocess
import sys

import pytest

from coe_mj.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "coe_mj.cli", *args], capture_output=True, text=True)


def test_help_lists_the_subcommands():
    out = run_cli("--help")
    assert out.returncode == 0
    assert "tabular" in out.stdout


@pytest.mark.parametrize(
    "args, words",
    [
        (["tabular", "--size", "1"], "board size must be an integer >= 2, got 1"),
        (["tabular", "--wall-prob", "1.0"], "wall probability must be in [0, 1), got 1.0"),
        (["tabular", "--gamma", "0"], "--gamma must be in (0, 1), got 0.0"),
        (["tabular", "--gamma", "1.5"], "--gamma must be in (0, 1), got 1.5"),
        (["tabular", "--board", "/no/such/board.txt"], "does not exist"),
        (["tabular", "--size", "abc"], "invalid int value: 'abc'"),
        (["tabular", "--distances", "2,x"], "--distances must be comma-separated integers"),
        (["nope"], "invalid choice: 'nope'"),
        (["train", "--variant", "nope"], "unknown --variant 'nope'"),
        (["train", "--variant", "coe-ddpg-insample", "--algo", "ddpg"], "drop one"),
        (["train", "--variant", "coe-ddpg-insample"], "needs hindsight relabelling"),
        (["train", "--set", "composition=maxx"], "unknown composition 'maxx'"),
    ],
)
def test_bad_input_is_one_line_and_status_2(args, words):
    out = run_cli(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize(
    "text, words",
    [("..x\n", "character 'x'"), ("...\n..\n", "ragged rows"), ("##\n", "no floor")],
)
def test_bad_board_file(tmp_path, text, words):
    path = tmp_path / "b.txt"
    path.write_text(text)
    out = run_cli("tabular", "--board", str(path))
    assert out.returncode == 2 and words in out.stderr and "Traceback" not in out.stderr


def test_tabular_writes_json_and_frames(tmp_path, capsys):
    board = tmp_path / "b.txt"
    board.write_text("......\n.##...\n......\n...#..\n")
    rc = main(["tabular", "--board", str(board), "--distances", "2,4", "--json", str(tmp_path / "t.json"),
               "--frames", str(tmp_path / "frames")])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "#steps to Opt. Value" in printed and "Theoretical guarantees" in printed
    data = json.loads((tmp_path / "t.json").read_text())
    row = data["rows"][0]
    for key in ("distance", "pairs", "vi_value_steps", "coe_value_steps", "vi_policy_steps",
                "coe_policy_steps"):
        assert key in row
    assert set(data["seconds"]) >= {"coe", "vi", "bfs"}
    assert data["command"] and "machine" in data
    pngs = sorted((tmp_path / "frames").glob("sweep_*.png"))
    assert len(pngs) == data["sweeps"]["vi"] + 1
    assert (tmp_path / "frames" / "propagation.gif").stat().st_size > 0


def test_train_with_a_named_variant(tmp_path):
    out = tmp_path / "run"
    assert main(["train", "--variant", "coe-ddpg-insample", "--her", "future", "--preset", "smoke",
                 "--epochs", "1", "--set", "env_kwargs={\"half_size\": 4.0}", "--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert (cfg["algo"], cfg["subgoals"], cfg["composition"], cfg["critic_bound"], cfg["grounding"]) == \
        ("coe-ddpg", "in-sample", "max", "gamma", "none")


@pytest.mark.parametrize("make, args, words", [
    (lambda d: (d / "F").write_text("a file"), ["train", "--preset", "smoke", "--out", "{d}/F/run"],
     "'{d}/F' is a file, not a folder"),
    (None, ["video", "--env", "coe_mj/ContinuousGrid-v0", "--policy", "/etc/passwd", "--out", "{d}/v.mp4"],
     "'/etc/passwd' cannot be read (truncated or corrupt?): not a torch archive"),
    (None, ["tabular", "--board", "/dev/null"], "'/dev/null' is not a regular file"),
])
def test_hostile_paths_are_one_line(tmp_path, capsys, make, args, words):
    """Paths that exist but are the wrong kind of thing: one line, exit 2, nothing written."""
    if make is not None:
        make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert main([a.format(d=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err
    assert words.format(d=tmp_path) in err and len(err.strip().splitlines()) == 1, err
    assert sorted(tmp_path.rglob("*")) == before


def test_a_pointmaze_command_prints_only_what_concerns_its_run():
    """gymnasium-robotics prints a notice about AdroitHand reward functions when imported; a PointMaze
    user sees only their command's output."""
    out = run_cli("evaluate", "--env", "PointMaze_UMaze-v3", "--policy", "straight", "--episodes", "1")
    assert out.returncode == 0, out.stderr
    assert "AdroitHand" not in out.stderr + out.stdout
    assert out.stdout.startswith("straight (straight) on PointMaze_UMaze-v3")


def test_the_demo_summary_says_what_solved_means():
    from pathlib import Path

    from coe_mj.experiments.demo import summary_line

    near = summary_line("coe-ddpg", {"solved_epoch": None, "final_success_rate": 0.99,
                                     "final_eval_success_rate": 0.86}, Path("runs/demo/coe-ddpg/c.png"))
    assert near == ("coe-ddpg: success 0.99 in the last epoch, 0.86 on the fixed evaluation set; no epoch "
                    "yet with every episode a success (the paper's 'solved') -> runs/demo/coe-ddpg/c.png")
    done = summary_line("ddpg", {"solved_epoch": 7, "final_success_rate": 1.0,
                                 "final_eval_success_rate": 1.0}, Path("c.png"))
    assert "every episode succeeded from epoch 7" in done and done.startswith("    ddpg: success 1.00")
