#!/usr/bin/env python
"""What one update of each composition-aware agent costs against DDPG+HER's, measured in one run.

    .venv/bin/python scripts/bench_field_agents.py              # writes results/bench_field_agents.json
    .venv/bin/python scripts/bench_field_agents.py --updates 50 --json /tmp/b.json

Each variant trains through the trainer on ``PointMaze_UMaze-v3`` at the ``fast`` preset with HER (the
U-maze comparison's networks and batch): a buffer of 2,000 exploration steps, one warm-up update, then
``--updates`` updates timed, one torch thread. The variants take turns for ``--rounds`` rounds and each
keeps its fastest round, so a busy machine slows every variant alike. The ratios are each variant's
time per update over DDPG+HER's.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.config import apply_overrides, preset_config  # noqa: E402
from coe_mj.training.trainer import Trainer  # noqa: E402
from coe_mj.training.variants import variant  # noqa: E402

VARIANTS = ("ddpg", "coe-ddpg-insample-twin-junction", "trl", "crl", "ddpg-mrn",
            "coe-ddpg-insample-twin-junction-mrn", "qrl")


def trainer(name: str) -> Trainer:
    from tqdm import tqdm

    algo, overrides = variant(name)
    cfg = apply_overrides(preset_config("fast", env="PointMaze_UMaze-v3", algo=algo, her="future"),
                          [*overrides, "exploration_steps=2000", "value_diagnostics=false",
                           "tensorboard=false"])
    tr = Trainer(cfg, Path(tempfile.mkdtemp(prefix="bench_field_")))
    tr._bar = tqdm(disable=True)
    tr.collect(cfg.exploration_steps, epoch=0, learn=False)
    tr.update()  # the first update prepares the agent (COE's Generator initialisation)
    return tr


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", type=Path, default=Path("results/bench_field_agents.json"))
    args = ap.parse_args()
    if args.updates < 1 or args.rounds < 1:
        print("bench_field_agents: error: --updates and --rounds must be >= 1", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    prov = provenance()
    trainers = {v: trainer(v) for v in VARIANTS}
    best = {v: float("inf") for v in VARIANTS}
    for _ in range(args.rounds):
        for v, tr in trainers.items():
            t0 = time.perf_counter()
            for _ in range(args.updates):
                tr.update()
            best[v] = min(best[v], (time.perf_counter() - t0) / args.updates)
    ms = {v: 1000 * s for v, s in best.items()}
    result = {"env": "PointMaze_UMaze-v3", "preset": "fast", "updates": args.updates, "rounds": args.rounds,
              "torch_threads": 1, "ms_per_update": ms,
              "ratios": {f"{v}_vs_ddpg": ms[v] / ms["ddpg"] for v in VARIANTS if v != "ddpg"}, **prov}
    atomic_write_json(args.json, result)
    for v in VARIANTS:
        print(f"{v:<40}{ms[v]:8.2f} ms/update  {ms[v] / ms['ddpg']:5.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
