#!/usr/bin/env python
"""Updates per second of DDPG and COE-DDPG at the paper's sizes (hidden 512; actor and Generator 3
hidden layers, critic 4) and batch, against stable-baselines3's DDPG with the same networks and batch,
all measured in this one process on the same filled replay buffer size, in turns (``--rounds``) that
go round every agent, so that a change of the machine's load falls on all of them alike.

    .venv/bin/python scripts/bench_agents.py                    # writes results/bench_agents.json
    .venv/bin/python scripts/bench_agents.py --updates 100 --json /tmp/b.json

stable-baselines3 is optional (``pip install -e '.[sb3]'``); without it that row is skipped.
Targets: our DDPG update at least 1.5x SB3's; a COE-DDPG update at most 2.0x the cost of ours. Each
row also counts its FLOPs per update (torch's FlopCounterMode), and ``flop_ratios`` are the ratios the
arithmetic alone sets: what a ratio would be if both sides ran at the same GFLOP/s. The
stabilised COE forms of :mod:`coe_mj.training.variants` are timed too (the in-sample ones against DDPG+HER,
since they need relabelling), and the clipped double critics (``critics=2``) on both.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.config import preset_config  # noqa: E402
from coe_mj.training.trainer import Trainer  # noqa: E402
from coe_mj.training.variants import VARIANTS  # noqa: E402


def variant_fields(name: str) -> dict:
    """The config fields a named variant overrides, as keyword arguments."""
    from coe_mj.training.config import TrainConfig, apply_overrides

    base = TrainConfig()
    cfg = apply_overrides(base, VARIANTS[name][1])
    return {k: v for k, v in cfg.to_dict().items() if v != getattr(base, k)}


def flops(fn) -> float:
    """The floating-point operations of one call of ``fn`` (torch's FlopCounterMode: the matrix
    products of forward and backward passes, which are nearly all of an update's arithmetic)."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return float(counter.get_total_flops())


def filled_trainer(preset: str, algo: str, **fields) -> Trainer:
    """A trainer of ``algo`` whose replay buffer holds its exploration steps, its agent prepared (the
    COE Generator's initialisation): ready for timed updates."""
    from tqdm import tqdm

    cfg = preset_config(preset, algo=algo, **fields)
    tr = Trainer(cfg, Path(tempfile.mkdtemp()))
    tr._bar = tqdm(disable=True)
    tr.collect(cfg.exploration_steps, epoch=0, learn=False)
    tr.agent.prepare(tr.sample)
    return tr


def updates(tr: Trainer, n: int) -> None:
    """``n`` updates of ``tr``'s agent, each on a fresh batch."""
    for _ in range(n):
        tr.agent.update(tr.sample())


def ours(algo: str, batch: int, extra: dict) -> tuple[Callable[[int], None], float]:
    """(a function making n updates, FLOPs per update) of our agent ``algo``, warmed up."""
    tr = filled_trainer("paper", algo, batch_size=batch, exploration_steps=5_000, **extra)

    def run(n: int) -> None:
        updates(tr, n)

    run(10)  # warm-up
    return run, flops(lambda: run(1))


def sb3_ddpg(batch: int) -> tuple[Callable[[int], None], float] | None:
    try:
        from stable_baselines3 import DDPG
    except ImportError:
        return None
    import gymnasium as gym

    import envs  # noqa: F401

    cfg = preset_config("paper")
    env = gym.make("coe_mj/ContinuousGrid-v0")
    model = DDPG("MultiInputPolicy", env, batch_size=batch, learning_rate=cfg.net.lr_actor, tau=cfg.tau,
                 gamma=cfg.gamma, learning_starts=5_000, train_freq=1, gradient_steps=0, device="cpu",
                 policy_kwargs={"net_arch": {"pi": [cfg.net.hidden] * cfg.net.actor_layers,
                                             "qf": [cfg.net.hidden] * cfg.net.critic_layers}}, seed=0)
    model.learn(total_timesteps=5_000)  # fills the buffer; gradient_steps=0 trains nothing

    def run(n: int) -> None:
        model.train(gradient_steps=n, batch_size=batch)

    run(10)  # warm-up (its first step imports torch._dynamo)
    return run, flops(lambda: run(1))


def timed(runners: dict[str, Callable[[int], None]], updates: int, rounds: int) -> dict[str, float]:
    """Updates per second of each runner, ``updates`` in all, in ``rounds`` turns that go round every
    runner, so that a change of the machine's load falls on all of them alike."""
    seconds = dict.fromkeys(runners, 0.0)
    per = max(1, updates // rounds)
    for _ in range(rounds):
        for name, run in runners.items():
            t0 = time.perf_counter()
            run(per)
            seconds[name] += time.perf_counter() - t0
    return {name: per * rounds / t for name, t in seconds.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=300, help="timed updates per agent (default 300)")
    ap.add_argument("--rounds", type=int, default=5,
                    help="turns over all agents that the timed updates are split into (default 5)")
    ap.add_argument("--batch", type=int, default=preset_config("paper").batch_size,
                    help="batch size (default: the paper preset's)")
    ap.add_argument("--json", type=Path, default=Path("results/bench_agents.json"))
    args = ap.parse_args()
    rows = {}
    rows["sb3_ddpg"] = sb3_ddpg(args.batch)
    rows["ddpg"] = ours("ddpg", args.batch, {})
    rows["ddpg_loop_adam"] = ours("ddpg", args.batch, {"fused_adam": False})
    rows["coe_ddpg"] = ours("coe-ddpg", args.batch, {})
    rows["coe_ddpg_joint_grounding"] = ours("coe-ddpg", args.batch, {"grounding": "joint"})
    # the stabilised forms (coe_mj/training/variants.py); the in-sample ones need HER, so DDPG+HER is their
    # base
    insample = {**variant_fields("coe-ddpg-insample"), "her": "future"}
    rows["coe_ddpg_bounded"] = ours("coe-ddpg", args.batch, variant_fields("coe-ddpg-bounded"))
    rows["ddpg_her"] = ours("ddpg", args.batch, {"her": "future"})
    rows["coe_ddpg_insample"] = ours("coe-ddpg", args.batch, insample)
    rows["coe_ddpg_insample_expectile"] = ours("coe-ddpg", args.batch,
                                               {**insample, "composition": "expectile"})
    rows["ddpg_twin_her"] = ours("ddpg", args.batch, {"her": "future", "critics": 2})
    rows["coe_ddpg_insample_twin"] = ours("coe-ddpg", args.batch, {**insample, "critics": 2})
    rows["coe_ddpg_insample_stored"] = ours("coe-ddpg", args.batch,
                                            {**insample, "second_factor": "stored"})
    gflop = {k: None if v is None else v[1] / 1e9 for k, v in rows.items()}
    rates = timed({k: v[0] for k, v in rows.items() if v is not None}, args.updates, args.rounds)
    rows = {k: rates.get(k) for k in rows}
    for k, v in rows.items():
        shown = ("skipped (stable-baselines3 not installed)" if v is None
                 else f"{v:8.1f} updates/s  {gflop[k]:6.2f} GFLOP/update  {v * gflop[k]:5.1f} GFLOP/s")
        print(f"{k:<26} {shown}")
    # the speed-up each ratio would show if both sides ran their arithmetic at the same rate
    flop_ratios = {
        "ddpg_vs_sb3": None if gflop["sb3_ddpg"] is None else gflop["sb3_ddpg"] / gflop["ddpg"],
        "coe_update_cost_vs_ddpg": gflop["coe_ddpg"] / gflop["ddpg"],
        "coe_insample_twin_cost_vs_ddpg_her": gflop["coe_ddpg_insample_twin"] / gflop["ddpg_her"],
    }
    ratios = {
        "ddpg_vs_sb3": None if rows["sb3_ddpg"] is None else rows["ddpg"] / rows["sb3_ddpg"],
        "ddpg_fused_vs_loop_adam": rows["ddpg"] / rows["ddpg_loop_adam"],
        "coe_update_cost_vs_ddpg": rows["ddpg"] / rows["coe_ddpg"],
        "coe_joint_update_cost_vs_ddpg": rows["ddpg"] / rows["coe_ddpg_joint_grounding"],
        "coe_bounded_cost_vs_ddpg": rows["ddpg"] / rows["coe_ddpg_bounded"],
        "coe_insample_cost_vs_ddpg_her": rows["ddpg_her"] / rows["coe_ddpg_insample"],
        "coe_insample_expectile_cost_vs_ddpg_her": rows["ddpg_her"] / rows["coe_ddpg_insample_expectile"],
        "ddpg_twin_cost_vs_ddpg_her": rows["ddpg_her"] / rows["ddpg_twin_her"],
        "coe_insample_twin_cost_vs_ddpg_her": rows["ddpg_her"] / rows["coe_ddpg_insample_twin"],
        "coe_insample_stored_cost_vs_ddpg_her": rows["ddpg_her"] / rows["coe_ddpg_insample_stored"],
    }
    for k, v in ratios.items():
        print(f"{k:<26} " + ("—" if v is None else f"{v:8.2f}x"))
    for k, v in flop_ratios.items():
        print(f"{k + ' by FLOPs':<26} " + ("—" if v is None else f"{v:8.2f}x"))
    atomic_write_json(args.json, {"updates_per_second": rows, "ratios": ratios, "gflop_per_update": gflop,
                                  "flop_ratios": flop_ratios, "batch": args.batch, "updates": args.updates,
                                  "rounds": args.rounds,
                                  "torch_threads": torch.get_num_threads(), **provenance()})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
