import imageio.v2 as imageio
import pytest

from coe_base.errors import ConfigError
from coe_mj.cli import main
from coe_mj.training.video import record_video
from envs.adapter import SUPPORTED_IDS


@pytest.mark.parametrize("env_id", ["coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0",
                                    "PointMaze_UMaze-v3"])
def test_short_video_is_readable_with_the_expected_frames(tmp_path, env_id):
    out = tmp_path / "v.mp4"
    summary = record_video(env_id, "random", episodes=1, out=out, progress=False)
    reader = imageio.get_reader(out)
    n = reader.count_frames()
    frame = reader.get_data(0)
    reader.close()
    # the episode: its first frame and one per step (one episode: the U-maze's is up to 301 frames)
    assert n == summary["frames"]
    steps = 50 if env_id.startswith("coe_mj") else 300
    assert 2 <= n <= steps + 1
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 1


def test_video_cli_and_errors(tmp_path, capsys):
    out = tmp_path / "grid.mp4"
    assert main(["video", "--env", SUPPORTED_IDS[0], "--episodes", "1", "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    assert main(["video", "--env", SUPPORTED_IDS[0], "--out", str(tmp_path / "x.gif")]) == 2
    assert main(["video", "--env", SUPPORTED_IDS[0], "--policy", "nothing/here", "--out",
                 str(tmp_path / "y.mp4")]) == 2
    err = capsys.readouterr().err
    assert "must name an .mp4 file" in err and "'random' or an existing checkpoint" in err
    assert not (tmp_path / "y.mp4").exists()
    with pytest.raises(ConfigError):
        record_video(SUPPORTED_IDS[0], "random", episodes=0, out=tmp_path / "z.mp4")


def test_every_frame_says_what_is_what_and_where_the_episode_is(tmp_path):
    """A maze video: filmed whole from above (the frame as wide as the maze view), with the bar under it;
    the caption names the episode, the step, the goal's distance in true steps and how it ended."""
    from coe_mj.training.video import BAR, MAZE_VIEWS, caption, legend

    out = tmp_path / "m.mp4"
    record_video("PointMaze_UMaze-v3", "random", episodes=1, out=out, progress=False)
    reader = imageio.get_reader(out)
    first = reader.get_data(0)
    reader.close()
    _, width, height = MAZE_VIEWS["PointMaze_UMaze-v3"]
    assert first.shape == (height + BAR, width, 3)
    bar = first[height:]
    assert bar.mean() > 200 and bar.std() > 10  # white, with writing on it
    assert [name for name, _ in legend("PointMaze_UMaze-v3")] == ["ball", "goal", "subgoal"]
    assert caption(2, 3, 41, "goal 12 true steps away", None, False) == \
        "episode 2/3 · step 41 · goal 12 true steps away"
    assert caption(1, 3, 52, "goal 0 true steps away", 52, True).endswith("reached the goal at step 52")
    assert caption(1, 3, 300, "goal 40 true steps away", None, True).endswith("time limit, not reached")
