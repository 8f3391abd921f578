#!/usr/bin/env python
"""Is the actor still alive after a comparison run's first epoch? One epoch of ``coe-mj compare``'s
config for a variant (the same exploration, env steps and updates as its runs' first evaluation), then
the deterministic actor on 200 reset states of the env: the fraction of action components at full
force (``|a| > 0.99``) and the spread of the actions over the states (0 on both axes: the actor gives
one constant action everywhere, a saturated tanh whose gradients have vanished).

    .venv/bin/python scripts/first_epoch_actor.py --variant ddpg+her --seeds 1-6 \\
        --set stall_escape_steps=40 --json results/her_large_stall_escape/first_epoch_actor.json

Each (seed, setting) is one run in ``--work`` (default a temporary folder), one torch thread.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.experiments.compare import our_config, preset_updates_per_step  # noqa: E402
from coe_mj.training.trainer import Trainer  # noqa: E402


def seeds_of(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def probe(variant: str, seed: int, sets: list[str], args, work: Path) -> dict:
    # a budget of one evaluation: compare's config for the variant, with one epoch
    ns = argparse.Namespace(preset="fast", env=args.env, steps=args.eval_every, eval_every=args.eval_every,
                            set=sets)
    ns.updates_per_step = preset_updates_per_step(ns)  # compare's default
    cfg = our_config(variant, ns, seed)
    tr = Trainer(cfg, work / f"{variant}-seed{seed}-{'_'.join(sets) or 'default'}")
    tr.run()
    a = tr.adapter
    obs = a.make_batch(200).reset(seed=5)
    act = tr.agent.act(a.state(obs), a.goal(obs))
    row = tr.state.metrics[-1]
    return {"variant": variant, "seed": seed, "set": sets, "eval_success": row["eval_success_rate"],
            "full_force_fraction": float((np.abs(act) > 0.99).mean()),
            "action_std_over_states": act.std(0).round(3).tolist(),
            "stall_escape_fraction": row.get("stall_escape_fraction")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="PointMaze_Large-v3")
    ap.add_argument("--variant", default="ddpg+her")
    ap.add_argument("--seeds", default="1-6", help="a seed or a range, e.g. 1-6")
    ap.add_argument("--eval-every", type=int, default=8000)
    ap.add_argument("--set", action="append", default=[], help="the setting probed beside the default")
    ap.add_argument("--work", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    work = args.work or Path(tempfile.mkdtemp(prefix="first_epoch_"))
    rows = []
    for seed in seeds_of(args.seeds):
        for sets in ([], args.set):
            rows.append(probe(args.variant, seed, sets, args, work))
            print(rows[-1], flush=True)
    if args.json:
        atomic_write_json(args.json, {"env": args.env, "rows": rows, **provenance()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
