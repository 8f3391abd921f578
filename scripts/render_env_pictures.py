#!/usr/bin/env python
"""The pictures of the docs' environments page: one offscreen frame of every env family, at reset with
seed 0, the goal drawn (and a subgoal halfway, where the env draws one), written to docs/img/envs/,
and for :data:`VIDEO_FRAMES` the same frame as ``coe-mj video`` writes it (``NAME_video.png``: the legend
and the caption under it). The
mazes are seen from above, framed whole (:data:`coe_mj.training.video.MAZE_VIEWS`, as the videos film
them), so that every wall shows.

    .venv/bin/python scripts/render_env_pictures.py [--out docs/img/envs]
"""

from __future__ import annotations

import argparse
import io
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_bytes  # noqa: E402
from coe_mj.training.video import (  # noqa: E402
    caption,
    distance_words,
    legend,
    look_from_above,
    render_size,
    with_bar,
)
from envs.adapter import make_adapter  # noqa: E402

VIDEO_FRAMES = ("coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0", "PointMaze_Medium-v3", "FetchReach-v4")
IDS = ("coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0", "PointMaze_UMaze-v3", "PointMaze_Medium-v3",
       "PointMaze_Large-v3", "FetchReach-v4", "FetchPush-v4", "AntMaze_UMaze-v5")


def picture(env_id: str, video: bool = False) -> bytes:
    """A PNG of ``env_id`` at reset (seed 0) with its goal, and the halfway subgoal where one is drawn;
    with ``video``, as a video's first frame (legend and caption under it)."""
    import imageio.v2 as imageio

    adapter = make_adapter(env_id)
    env = adapter.make_env(render_mode="rgb_array", **render_size(env_id))
    try:
        obs, _ = env.reset(seed=0)
        look_from_above(env, env_id)
        if adapter.action_moves_goal:
            adapter.set_subgoal(env, (adapter.achieved(obs) + adapter.goal(obs)) / 2)
        frame = env.render()
        if video:
            swatches = legend(env_id) if adapter.action_moves_goal else legend(env_id)[:2]
            frame = with_bar(frame, swatches, caption(1, 3, 0, distance_words(adapter, obs), None, False))
    finally:
        env.close()
    buf = io.BytesIO()
    imageio.imwrite(buf, frame, format="png")
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/img/envs"))
    args = ap.parse_args(argv)
    for env_id in IDS:
        path = args.out / f"{env_id.split('/')[-1]}.png"
        atomic_write_bytes(path, picture(env_id))
        print(f"wrote {path}")
        if env_id in VIDEO_FRAMES:
            path = path.with_name(f"{path.stem}_video.png")
            atomic_write_bytes(path, picture(env_id, video=True))
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
