#!/usr/bin/env python
"""What a run's replay buffer holds, on its final checkpoint: how much of the maze its achieved
goals cover, and how far apart, in true env steps, the pairs are that hindsight relabelling asks the
critic about (HER's ``future`` strategy: a stored state and an achieved goal later in its episode).

Each run is measured twice: over the whole buffer, and over its newest ``--window`` rows alone (the
rows a buffer of that capacity would hold at the same point of the same run), so one run with a big
buffer says what a small one forgets.

    .venv/bin/python scripts/replay_coverage.py results/her_large_replay/runs/*-seed? \\
        --window 50000 --json results/her_large_replay/replay_coverage.json

Coverage counts the distinct 0.5 × 0.5 squares of the achieved goals, and how evenly the rows
spread over them (``effective_squares``: the exponential of the visit distribution's entropy, the number
of equally visited squares with the same entropy); the relabelled pairs are
``--pairs`` draws, uniform over stored transitions, each with a uniform later step of its episode; a
pair's distance is :meth:`envs.adapter.StateGoalAdapter.true_steps` from the state's position to the
achieved goal.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from agents.replay import ring_order  # noqa: E402
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.checkpoint import load_checkpoint, read_config, tensors_to_arrays  # noqa: E402
from envs.adapter import make_adapter  # noqa: E402

BANDS = (0, 40, 80, 120, 10**9)


def future_pairs(rows: np.ndarray, replay: dict, pairs: int, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``pairs`` relabelled pairs over the buffer ``rows`` (HER's ``future``): a uniform row, and a
    uniform row of the same episode at the same step or later (the achieved goal of its next state)."""
    ep, st = replay["episode"][rows], replay["step"][rows]
    order = np.lexsort((st, ep))
    ep_sorted = ep[order]
    end = np.searchsorted(ep_sorted, ep_sorted, side="right")  # one past each row's episode block
    pick = rng.integers(0, len(rows), pairs)
    future = pick + (rng.random(pairs) * (end[pick] - pick)).astype(np.int64)
    return rows[order[pick]], rows[order[future]]


def measure(rows: np.ndarray, replay: dict, adapter, pairs: int, rng: np.random.Generator) -> dict:
    """Coverage and relabelled-pair distances over the buffer ``rows``."""
    goals = replay["next_achieved"][rows]
    _, counts = np.unique(np.floor(goals / 0.5).astype(np.int64), axis=0, return_counts=True)
    share = counts / counts.sum()
    s_rows, g_rows = future_pairs(rows, replay, pairs, rng)
    steps = adapter.true_steps(replay["state"][s_rows], replay["next_achieved"][g_rows]).astype(np.float64)
    steps = steps[steps >= 0]
    bands = {f"{lo}-{hi if hi < 10**9 else 'inf'}": float(((steps >= lo) & (steps < hi)).mean())
             for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True)}
    return {"rows": int(len(rows)), "squares": int(len(counts)),
            "effective_squares": float(np.exp(-(share * np.log(share)).sum())),
            "pair_steps_mean": float(steps.mean()),
            "pair_steps_p90": float(np.percentile(steps, 90)), "pair_steps_bands": bands}


def run(path: Path, window: int, pairs: int, seed: int) -> dict:
    cfg = read_config(path)
    replay = tensors_to_arrays(load_checkpoint(path)["replay"])
    adapter = make_adapter(cfg["env"], cfg.get("env_kwargs") or {})
    capacity = int(cfg["replay_capacity"])
    rows = ring_order(int(replay["size"]), int(replay["ptr"]), capacity)
    rng = np.random.default_rng(seed)
    out = {"run": path.name, "capacity": capacity, "all": measure(rows, replay, adapter, pairs, rng)}
    if len(rows) > window:
        out[f"newest_{window}"] = measure(rows[-window:], replay, adapter, pairs, rng)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--window", type=int, default=50_000, help="the newest rows measured apart")
    ap.add_argument("--pairs", type=int, default=5_000, help="relabelled pairs drawn per measure")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.window < 1 or args.pairs < 1:
        raise SystemExit(f"replay_coverage.py: --window and --pairs must be positive, got {args.window}, "
                         f"{args.pairs}")
    rows = []
    for path in args.runs:
        rows.append(run(path, args.window, args.pairs, args.seed))
        print(rows[-1], flush=True)
    if args.json:
        atomic_write_json(args.json, {"window": args.window, "pairs": args.pairs, "runs": rows,
                                      **provenance()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
