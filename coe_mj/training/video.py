"""Roll out a policy on an env and write an mp4 offscreen (``coe-mj video``; MUJOCO_GL=egl unless set).

    .venv/bin/coe-mj video --env PointMaze_UMaze-v3 --policy runs/my-run --out runs/my-run.mp4

A policy here is a callable ``policy(obs) -> (action, subgoal_or_None)``; the subgoal, when given, is
drawn in the frame (COE agents return the Generator's subgoal ``G(s, a, g)``). The mazes are filmed
from above, whole (:data:`MAZE_VIEWS`), and under every frame a bar says which dot is which (the
legend, :func:`legend`) and where the episode is (:func:`caption`: episode, step, how far the goal
is, reached or not).
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from coe_base.errors import ConfigError, WriteError
from coe_mj.artifacts import publish, writing

os.environ.setdefault("MUJOCO_GL", "egl")

Policy = Callable[[dict], tuple[np.ndarray, np.ndarray | None]]

#: PointMaze and AntMaze: the camera's distance above the maze's centre and the frame's size (width,
#: height) that show the whole maze from above
MAZE_VIEWS = {"PointMaze_UMaze-v3": (7.0, 480, 480), "PointMaze_Medium-v3": (10.5, 480, 480),
              "PointMaze_Large-v3": (11.5, 640, 480), "AntMaze_UMaze-v5": (26.0, 480, 480)}
#: the colours of the legend per env family (the envs' own colours, approximately)
AGENT_BLUE, GOAL_GREEN, SUBGOAL = (40, 90, 200), (40, 170, 60), (240, 140, 20)
BALL_GREEN, GOAL_RED, GREY = (77, 153, 77), (220, 40, 40), (120, 120, 120)
BAR = 48  # pixels under the frame for the legend and the caption


def render_size(env_id: str) -> dict[str, int]:
    """The ``width``/``height`` make kwargs of a maze filmed whole (:data:`MAZE_VIEWS`), else none."""
    if env_id not in MAZE_VIEWS:
        return {}
    _, width, height = MAZE_VIEWS[env_id]
    return {"width": width, "height": height}


def look_from_above(env, env_id: str) -> None:
    """Point a maze env's offscreen camera straight down at the maze's centre, far enough to see it
    whole (a no-op for the other envs). Call after ``reset``; the camera stays for the env's life."""
    if env_id not in MAZE_VIEWS:
        return
    from envs.adapter import mujoco_renderer

    cam = mujoco_renderer(env)._get_viewer("rgb_array").cam
    cam.lookat[:], cam.elevation, cam.azimuth = (0.0, 0.0, 0.0), -90.0, 90.0
    cam.distance = MAZE_VIEWS[env_id][0]


def legend(env_id: str) -> list[tuple[str, tuple[int, int, int]]]:
    """Which colour is what in ``env_id``'s frames: the agent, the goal and (last) the subgoal marker."""
    if env_id.startswith("coe_mj/"):
        return [("agent", AGENT_BLUE), ("goal", GOAL_GREEN), ("subgoal", SUBGOAL)]
    if env_id.startswith("PointMaze"):
        return [("ball", BALL_GREEN), ("goal", GOAL_RED), ("subgoal", SUBGOAL)]
    if env_id.startswith("AntMaze"):
        return [("ant", GREY), ("goal", GOAL_RED), ("subgoal", SUBGOAL)]
    return [("gripper", GREY), ("goal", GOAL_RED), ("subgoal", SUBGOAL)]


def caption(episode: int, episodes: int, step: int, to_goal: str, reached_at: int | None,
            ended: bool) -> str:
    """The line under a frame: ``episode 2/3 · step 41 · goal 12 true steps away`` and, once the episode
    is over, whether it reached the goal."""
    text = f"episode {episode}/{episodes} · step {step} · {to_goal}"
    if reached_at is not None:
        return f"{text} · reached the goal at step {reached_at}"
    return f"{text} · time limit, not reached" if ended else text


def distance_words(adapter, obs: dict) -> str:
    """How far the goal is: true steps where the family has a ground truth, else the distance."""
    achieved, goal = adapter.achieved(obs)[None], adapter.goal(obs)[None]
    if adapter.has_truth:
        return f"goal {int(adapter.true_steps(achieved, goal)[0])} true steps away"
    return f"goal {float(np.linalg.norm(achieved - goal)):.2f} away"


def with_bar(frame: np.ndarray, swatches: list[tuple[str, tuple[int, int, int]]], text: str) -> np.ndarray:
    """``frame`` with a white bar under it: the legend's coloured dots and names, then ``text``; the
    height padded to a multiple of 16 (the encoder's macro block)."""
    from PIL import Image, ImageDraw, ImageFont

    h, w = frame.shape[:2]
    bar = BAR + (-(h + BAR)) % 16
    image = Image.new("RGB", (w, h + bar), (255, 255, 255))
    image.paste(Image.fromarray(np.ascontiguousarray(frame[..., :3])), (0, 0))
    draw, font = ImageDraw.Draw(image), ImageFont.load_default(size=13)
    x = 8
    for name, colour in swatches:
        draw.ellipse((x, h + 7, x + 11, h + 18), fill=colour)
        draw.text((x + 15, h + 5), name, fill=(30, 30, 30), font=font)
        x += 22 + int(draw.textlength(name, font=font))
    draw.text((8, h + 25), text, fill=(30, 30, 30), font=font)
    return np.asarray(image)


def random_policy(action_space, seed: int) -> Policy:
    action_space.seed(seed)

    def act(obs: dict) -> tuple[np.ndarray, None]:
        return action_space.sample(), None

    return act


def record_video(env_id: str, policy_spec: str, episodes: int, out: str | Path, seed: int = 0,
                 fps: int = 10, progress: bool = True, device: str = "cpu") -> dict:
    """Roll ``episodes`` episodes of ``policy_spec`` ("random" or a checkpoint) on ``env_id`` and write
    an mp4 to ``out`` (atomically). Returns a summary: frames, episodes, successes."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    from envs.adapter import make_adapter

    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    out = Path(out)
    if out.suffix.lower() != ".mp4":
        raise ConfigError(f"--out must name an .mp4 file, got {str(out)!r}")
    adapter = make_adapter(env_id)
    env = adapter.make_env(render_mode="rgb_array", **render_size(env_id))
    policy = load_policy(policy_spec, adapter, env, seed, device)
    swatches = legend(env_id)
    with writing(out):
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=".mp4")
    os.close(fd)
    frames, successes = 0, 0
    try:
        with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                macro_block_size=16, ffmpeg_log_level="quiet") as writer:
            bar = tqdm(total=episodes, desc=f"video {env_id}", unit="ep", disable=not progress)
            for ep in range(episodes):
                obs, _ = env.reset(seed=seed + ep)
                look_from_above(env, env_id)
                done, step, reached = False, 0, None
                while True:
                    action, subgoal = policy(obs)
                    adapter.set_subgoal(env, subgoal)
                    text = caption(ep + 1, episodes, step, distance_words(adapter, obs), reached, done)
                    shown = swatches if subgoal is not None else swatches[:2]  # the subgoal only if drawn
                    writer.append_data(with_bar(env.render(), shown, text))
                    frames += 1
                    if done:
                        break
                    obs, _, term, trunc, info = env.step(action)
                    step += 1
                    done = term or trunc
                    reached = step if term else None
                    successes += int(bool(term))
                bar.update(1)
            bar.close()
        check_encoded(tmp, frames)
        with writing(out):
            publish(tmp, out)
    except OSError as e:
        if isinstance(e, WriteError | ConfigError):
            raise
        raise encoder_error(out, e) from None
    finally:
        env.close()
        if os.path.exists(tmp):
            os.unlink(tmp)
    return {"out": str(out), "frames": frames, "episodes": episodes, "successes": successes}


def check_encoded(path: str, frames: int) -> None:
    """Read the finished file back: imageio does not check how ffmpeg ended, so an encoder that ran out
    of space while closing the file leaves a truncated mp4 and no error (seen on a 20 kB file system).
    An ``OSError`` unless the file decodes to ``frames`` frames."""
    import imageio_ffmpeg

    try:
        n, _ = imageio_ffmpeg.count_frames_and_secs(path)
    except (RuntimeError, OSError) as e:
        raise OSError(f"the file it wrote does not decode ({str(e).splitlines()[0]})") from None
    if n != frames:
        raise OSError(f"the file it wrote holds {n} of {frames} frames")


def encoder_error(out: Path, e: OSError) -> WriteError:
    """The :class:`WriteError` of a video encoder that stopped while writing ``out``. ffmpeg (a separate
    process, told to be quiet) tells Python only that its pipe broke, so the folder says why: no space
    left (under 1 MiB free), a read-only file system, or else an I/O error."""
    try:
        st = os.statvfs(out.parent)
    except OSError:
        st = None
    free = None if st is None else st.f_bavail * st.f_frsize
    if free is not None and free < 2**20:
        code = errno.ENOSPC
    elif st is not None and st.f_flag & os.ST_RDONLY:
        code = errno.EROFS
    else:
        code = errno.EIO
    where = "" if free is None else f", {free / 2**20:.2f} MiB free there"
    reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    return WriteError(code, f"cannot write {str(out)!r}: {os.strerror(code)} (the video encoder, ffmpeg, "
                            f"stopped: {reason}{where}); nothing was written")


def load_policy(spec: str, adapter, env, seed: int, device: str = "cpu") -> Policy:
    """``"random"``, or the path of a training run directory / checkpoint file."""
    if spec == "random":
        return random_policy(env.action_space, seed)
    path = Path(spec)
    if not path.exists():
        raise ConfigError(f"--policy must be 'random' or an existing checkpoint, got {spec!r}")
    from coe_mj.training.checkpoint import policy_from_checkpoint

    return policy_from_checkpoint(path, adapter, device)


def add_arguments(p) -> None:
    """The flags of ``coe-mj video``."""
    from envs.adapter import SUPPORTED_IDS

    p.add_argument("--env", required=True, help=f"env id: {', '.join(SUPPORTED_IDS)}")
    p.add_argument("--policy", default="random", help="'random' or a training run folder / checkpoint file")
    p.add_argument("--episodes", type=int, default=3, help="episodes to record (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (then +1 each)")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("--out", type=Path, required=True, help="the .mp4 file to write")


def run(args) -> int:
    """``coe-mj video``: the rollouts, and one line saying how many reached the goal."""
    import sys

    s = record_video(args.env, args.policy, args.episodes, args.out, seed=args.seed, fps=args.fps,
                     progress=sys.stderr.isatty())
    print(f"wrote {s['out']}: {s['frames']} frames, "
          f"{s['successes']}/{s['episodes']} episodes reached the goal")
    return 0
