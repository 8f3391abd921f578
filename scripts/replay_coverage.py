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

from agents.her import future_rows  # noqa: E402
from agents.replay import ReplayBuffer, ring_order  # noqa: E402
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.checkpoint import load_checkpoint, read_config, tensors_to_arrays  # noqa: E402
from envs.adapter import make_adapter  # noqa: E402

BANDS = (0, 40, 80, 120, 10**9)


def load_buffer(replay: dict, capacity: int) -> ReplayBuffer:
    """The checkpoint's buffer with its episode table rebuilt, as the trainer resumes it."""
    dims = (replay["state"].shape[1], replay["action"].shape[1], replay["goal"].shape[1])
    buffer = ReplayBuffer(capacity, *dims, track_episodes=True)
    buffer.load_state_dict(replay)
    return buffer


def future_pairs(rows: np.ndarray, buffer: ReplayBuffer, pairs: int, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``pairs`` relabelled pairs over the buffer ``rows`` (newest last): a uniform row, and HER's
    ``future`` pick for it (:func:`agents.her.future_rows`), which lies in ``rows`` too when they are
    the buffer's newest, since an episode's later steps are stored later."""
    s_rows = rows[rng.integers(0, len(rows), pairs)]
    return s_rows, future_rows(s_rows, buffer, buffer.episodes, rng)


def measure(rows: np.ndarray, buffer: ReplayBuffer, adapter, pairs: int, rng: np.random.Generator) -> dict:
    """Coverage and relabelled-pair distances over the buffer ``rows``."""
    goals = buffer.data["next_achieved"][rows]
    _, counts = np.unique(np.floor(goals / 0.5).astype(np.int64), axis=0, return_counts=True)
    share = counts / counts.sum()
    s_rows, g_rows = future_pairs(rows, buffer, pairs, rng)
    steps = adapter.true_steps(buffer.data["state"][s_rows], buffer.data["next_achieved"][g_rows])
    steps = steps[steps >= 0].astype(np.float64)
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
    buffer = load_buffer(replay, int(cfg["replay_capacity"]))
    rows = ring_order(buffer.size, buffer.ptr, buffer.capacity)
    rng = np.random.default_rng(seed)
    out = {"run": path.name, "capacity": buffer.capacity, "all": measure(rows, buffer, adapter, pairs, rng)}
    if len(rows) > window:
        out[f"newest_{window}"] = measure(rows[-window:], buffer, adapter, pairs, rng)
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
