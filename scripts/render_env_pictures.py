#!/usr/bin/env python
"""The pictures of the docs' environments page: one offscreen frame of every env family, at reset with
seed 0, the goal drawn (and a subgoal halfway, where the env draws one), written to docs/img/envs/. The
mazes are seen from above, framed whole (:data:`TOP_DOWN`), so that every wall shows.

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
from envs.adapter import make_adapter  # noqa: E402

#: PointMaze: the camera's distance above the maze's centre and the picture's size, to frame the whole maze
TOP_DOWN = {"PointMaze_UMaze-v3": (7.0, 480, 480), "PointMaze_Medium-v3": (10.5, 480, 480),
            "PointMaze_Large-v3": (11.5, 640, 480)}
IDS = ("coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0", "PointMaze_UMaze-v3", "PointMaze_Medium-v3",
       "PointMaze_Large-v3", "FetchReach-v4", "FetchPush-v4", "AntMaze_UMaze-v5")


def picture(env_id: str) -> bytes:
    """A PNG of ``env_id`` at reset (seed 0) with its goal, and the halfway subgoal where one is drawn."""
    import imageio.v2 as imageio

    adapter = make_adapter(env_id)
    distance, width, height = TOP_DOWN.get(env_id, (None, None, None))
    size = {} if distance is None else {"width": width, "height": height}
    env = adapter.make_env(render_mode="rgb_array", **size)
    try:
        obs, _ = env.reset(seed=0)
        if adapter.action_moves_goal:
            adapter.set_subgoal(env, (adapter.achieved(obs) + adapter.goal(obs)) / 2)
        frame = env.render()
        if distance is not None:  # from above, the whole maze (gymnasium's renderer keeps its camera here)
            cam = env.unwrapped.point_env.mujoco_renderer._get_viewer("rgb_array").cam
            cam.lookat[:], cam.distance, cam.elevation, cam.azimuth = (0.0, 0.0, 0.0), distance, -90.0, 90.0
            frame = env.render()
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
