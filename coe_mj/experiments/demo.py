"""Train COE-DDPG and DDPG briefly (fast preset) on the numpy continuous gridworld, side by side with one
torch thread each where there are two cores, write their learning curves and a rollout video of COE-DDPG
with its generated subgoals: the README's main job (``coe-mj demo``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coe_base.errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj demo``."""
    p.add_argument("--env", default="coe_mj/ContinuousGrid-v0")
    p.add_argument("--epochs", type=int, default=3,
                   help="epochs per algorithm (default 3: COE-DDPG solves the default task at epoch 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/demo"))



def demo_config(env: str, algo: str, seed: int, epochs: int, **fields):
    """A demo run's config, checked: the ``fast`` preset with ``fields`` on top (``scripts/bench_demo.py``
    varies ``updates_per_epoch``)."""
    from coe_mj.training.config import preset_config

    return preset_config("fast", env=env, algo=algo, seed=seed, epochs=epochs, **fields).validate()


def _demo_run(env: str, algo: str, seed: int, epochs: int, run_dir: Path, progress: bool,
              threads: int | None) -> dict:
    """One of the demo's runs (resumed if its folder holds one); ``threads``: torch threads to use."""
    from coe_mj.training.trainer import train

    if threads is not None:
        import torch

        torch.set_num_threads(threads)
    cfg = demo_config(env, algo, seed, epochs)
    return train(cfg, run_dir, resume=(run_dir / "checkpoint.pt").is_file(), progress_bar=progress)


def _demo_runs(args: argparse.Namespace, algos: tuple[str, str], tty: bool) -> dict[str, dict]:
    """The demo's two runs: with two cores or more the second in a spawned process beside the first,
    one torch thread each (two processes of two threads on two cores slow each other down many
    times); else one after the other."""
    import os

    summaries: dict[str, dict] = {}
    if (os.cpu_count() or 1) >= 2:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
            beside = pool.submit(_demo_run, args.env, algos[1], args.seed, args.epochs, args.out / algos[1],
                                 False, 1)
            summaries[algos[0]] = _demo_run(args.env, algos[0], args.seed, args.epochs, args.out / algos[0],
                                            tty, 1)
            summaries[algos[1]] = beside.result()
    else:
        for algo in algos:
            summaries[algo] = _demo_run(args.env, algo, args.seed, args.epochs, args.out / algo, tty, None)
    return summaries


def summary_line(algo: str, s: dict, curve: Path) -> str:
    """One run's line of the demo's summary. "Solved" is the paper's Table 2 criterion (every episode of
    an epoch succeeds), so a last epoch at 0.99 is said as the success it is, not as a failure."""
    return (f"{algo:>8}: success {s['final_success_rate']:.2f} in the last epoch, "
            f"{s['final_eval_success_rate']:.2f} on the fixed evaluation set; "
            f"{solved_words(s['solved_epoch'])} -> {curve}")


def solved_words(epoch: int | None) -> str:
    """The paper's Table 2 criterion said in words: the first epoch in which every episode succeeded."""
    if epoch:
        return f"every episode succeeded from epoch {epoch} (the paper's 'solved')"
    return "no epoch yet with every episode a success (the paper's 'solved')"


def run(args: argparse.Namespace) -> int:
    """COE-DDPG and DDPG (:func:`_demo_runs`), their curves and a video of COE-DDPG. Both configs are
    checked before any run starts, so bad input is one line and no process is spawned."""
    from coe_mj.training.video import record_video

    if args.epochs < 1:
        raise ConfigError(f"--epochs must be >= 1, got {args.epochs}")
    tty = sys.stderr.isatty()
    algos = ("coe-ddpg", "ddpg")
    for algo in algos:
        demo_config(args.env, algo, args.seed, args.epochs)
    summaries = _demo_runs(args, algos, tty)
    lines = [summary_line(algo, s, args.out / algo / "learning_curve.png") for algo, s in summaries.items()]
    video = record_video(args.env, str(args.out / "coe-ddpg"), 3, args.out / "coe-ddpg.mp4", seed=args.seed,
                         progress=tty)
    print("\n".join(lines))
    print(f"   video: {video['out']} ({video['successes']}/{video['episodes']} episodes reached the goal; "
          f"orange dot: the Generator's subgoal G(s, a, g))")
    return 0
