#!/usr/bin/env python
"""How act-time stall escapes depend on their length, on a validation set of start-goal pairs (reset
seed ``EVAL_SEED + 200,000``): neither the fixed evaluation set nor ``escape_eval.py``'s held-out set,
so choosing a length here tunes nothing that is reported. Each run's final actor, without escapes and
with each ``--lengths`` value, ``--draws`` escape seeds each (their mean).

    .venv/bin/python scripts/escape_sensitivity.py results/her_large_replay/runs/*-seed? \\
        --json results/her_large_replay/escape_sensitivity.json
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.checkpoint import read_config  # noqa: E402

VALIDATION_OFFSET = 200_000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--lengths", default="20,40,80,160", help="escape lengths, comma-separated")
    ap.add_argument("--draws", type=int, default=2, help="escape seeds per length")
    ap.add_argument("--episodes", type=int, default=50, help="pairs of the validation set")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    lengths = [int(x) for x in args.lengths.split(",")]
    if min(lengths) < 1 or args.draws < 1 or args.episodes < 1:
        raise SystemExit(f"escape_sensitivity.py: lengths, --draws and --episodes must be >= 1, got "
                         f"{lengths}, {args.draws}, {args.episodes}")
    from coe_mj.experiments.evaluate import evaluate_policy
    from coe_mj.training.trainer import EVAL_SEED

    seed = EVAL_SEED + VALIDATION_OFFSET
    rows = {}
    for run in args.runs:
        env = read_config(run)["env"]

        def success(steps: int, draw: int = 0, env=env, run=run) -> float:
            return evaluate_policy(env, str(run), args.episodes, seed=draw, escape_steps=steps,
                                   pairs_seed=seed, straight_push=False)["eval_success_rate"]

        with_ = {str(n): float(np.mean([success(n, d) for d in range(args.draws)])) for n in lengths}
        rows[str(run)] = {"without": success(0), **with_}
        print(run, rows[str(run)], flush=True)
    if args.json:
        atomic_write_json(args.json, {"pairs_seed": seed, "episodes": args.episodes, "draws": args.draws,
                                      "lengths": lengths, "runs": rows, **provenance()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
