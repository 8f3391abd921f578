#!/usr/bin/env python
"""How the fixed set's episodes end with and without act-time stall escapes, per run: how many fail,
the share of failures that end stalled (the ball within a tenth of a cell of its last position over the
last 50 steps, the policy audit's test), the escapes an episode begins (failures and successes apart),
and the mean length of the successes. Says whether the failures left with escapes are new pins or the
same pin re-entered after each escape.

    .venv/bin/python scripts/escape_episodes.py results/her_large_replay/runs/*-seed? \\
        --json results/her_large_replay/escape_episodes.json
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

WINDOW, DISTANCE = 50, 0.1
"""The stall test at an episode's end: moved under DISTANCE cells over its last WINDOW steps."""


def ends_of(adapter, batch, policy, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per slot of the fixed set: success, episode length and the achieved goals of its last
    ``WINDOW`` steps (the first repeated where the episode was shorter)."""
    from coe_mj.training.trainer import run_fixed_set

    trail: list[np.ndarray] = []  # every slot's achieved goal, per step
    lengths = np.zeros(n, dtype=np.int64)
    ends = np.zeros((n, WINDOW, adapter.goal_dim))

    def observe(t: int, obs, live: np.ndarray, ended: np.ndarray) -> None:
        trail.append(adapter.achieved(obs))
        lengths[ended] = t + 1
        recent = np.stack(trail[-WINDOW:], axis=1)
        ends[ended, -recent.shape[1]:] = recent[ended]
        ends[ended, :WINDOW - recent.shape[1]] = recent[ended, :1]

    success = run_fixed_set(adapter, batch, policy, observe)[0]
    return success, lengths, ends


def episodes(run: Path, steps: int, seed: int) -> dict:
    from coe_mj.experiments.evaluate import resolve_policy
    from coe_mj.training.stall import escaping_policy
    from envs.adapter import make_adapter

    cfg = read_config(run)
    adapter = make_adapter(cfg["env"], cfg.get("env_kwargs") or {})
    act, _, n = resolve_policy(str(run), adapter)
    batch = adapter.make_batch(n)
    out = {}
    for name, escapes in (("without", 0), ("with", steps)):
        policy = escaping_policy(act, adapter, n, escapes, np.random.default_rng(seed)) if escapes else act
        success, lengths, ends = ends_of(adapter, batch, policy, n)
        fail = ~success
        moved = np.linalg.norm(ends - ends[:, -1:], axis=-1).max(axis=1) / adapter.cell_size
        begun = policy.escapes_begun if escapes else np.zeros(n, dtype=np.int64)

        def mean(x: np.ndarray) -> float | None:
            return float(x.mean()) if len(x) else None

        out[name] = {"success": float(success.mean()), "failures": int(fail.sum()),
                     "failures_stalled_at_end": mean(moved[fail] < DISTANCE),
                     "escapes_per_failure": mean(begun[fail]), "escapes_per_success": mean(begun[success]),
                     "success_steps_mean": mean(lengths[success])}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--steps", type=int, default=40, help="escape actions per stall (training's 40)")
    ap.add_argument("--seed", type=int, default=0, help="the escapes' seed")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.steps < 1:
        raise SystemExit(f"escape_episodes.py: --steps must be >= 1, got {args.steps}")
    rows = {}
    for run in args.runs:
        rows[str(run)] = episodes(run, args.steps, args.seed)
        print(run, rows[str(run)], flush=True)
    if args.json:
        atomic_write_json(args.json, {"steps": args.steps, "seed": args.seed, "runs": rows, **provenance()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
