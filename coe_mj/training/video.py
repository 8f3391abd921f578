"""Roll out a policy on an env and write an mp4 offscreen (``coe-mj video``; MUJOCO_GL=egl unless set).

    .venv/bin/coe-mj video --env PointMaze_UMaze-v3 --policy runs/my-run --out runs/my-run.mp4

A policy here is a callable ``policy(obs) -> (action, subgoal_or_None)``; the subgoal, when given, is
drawn in the frame (COE agents return the Generator's subgoal ``G(s, a, g)``).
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
    env = adapter.make_env(render_mode="rgb_array")
    policy = load_policy(policy_spec, adapter, env, seed, device)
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
                done = False
                while True:
                    action, subgoal = policy(obs)
                    adapter.set_subgoal(env, subgoal)
                    writer.append_data(env.render())
                    frames += 1
                    if done:
                        break
                    obs, _, term, trunc, info = env.step(action)
                    done = term or trunc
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
