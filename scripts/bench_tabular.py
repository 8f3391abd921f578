#!/usr/bin/env python
"""Benchmark COE-VI sweeps: the blocked int16 (min,+) torch kernel against a naive blocked numpy
broadcast of the same product, the same number of sweeps (to convergence) in the same process, with
BFS all-pairs distances (the cost of the exact answer) timed beside them.

    .venv/bin/python scripts/bench_tabular.py        # 30x30 and 50x50 -> results/bench_tabular.json
    .venv/bin/python scripts/bench_tabular.py --sizes 30 --json /tmp/b.json

The naive baseline is the paper's product as written, V2(s,g) = max_m V(s,m)·V(m,g), in float64 with
``--naive-block`` rows at a time: the (block, N, N) temporary is the broadcast, then a max over m.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_base.device import resolve_device  # noqa: E402
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.tabular.boards import bfs_distances, random_board  # noqa: E402
from coe_mj.tabular.vi import (  # noqa: E402
    AllStatesSubgoal,
    initial_distances,
    to_numpy_distances,
    value_iteration,
    values,
)


def naive_coe_vi(v: np.ndarray, block: int, sweeps: int) -> tuple[np.ndarray, float]:
    """``sweeps`` COE-VI sweeps with a blocked numpy broadcast of the (max,×) product. It runs the same
    number of sweeps as the torch run (whose last sweep confirms convergence): in floats, products
    through different subgoals round differently, so "until nothing changes" is no fair stop."""
    n = len(v)
    t0 = time.perf_counter()
    for _ in range(sweeps):
        new = np.empty_like(v)
        for r0 in range(0, n, block):
            new[r0:r0 + block] = (v[r0:r0 + block, :, None] * v[None, :, :]).max(axis=1)
        v = new
    return v, time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="30,50", help="board sides, comma-separated (default 30,50)")
    ap.add_argument("--wall-prob", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--naive-block", type=int, default=8, help="rows per numpy broadcast (default 8)")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--json", type=Path, default=Path("results/bench_tabular.json"))
    args = ap.parse_args()
    device = resolve_device(args.device)
    rows = []
    for size in [int(s) for s in args.sizes.split(",")]:
        board = random_board(size, args.wall_prob, args.seed)
        t0 = time.perf_counter()
        dist = bfs_distances(board)
        bfs_s = time.perf_counter() - t0
        res = value_iteration(board, AllStatesSubgoal(), device=device)
        assert np.array_equal(to_numpy_distances(res.distances, res.inf), dist)
        d0, inf = initial_distances(board, "grounded", torch.device("cpu"))
        v, naive_s = naive_coe_vi(values(d0, inf, args.gamma), args.naive_block, res.sweeps_run)
        np.testing.assert_allclose(v, values(res.distances, res.inf, args.gamma), rtol=1e-9)
        row = {
            "board": board.name, "states": board.n_states, "max_distance": int(dist.max()),
            "sweeps_run": res.sweeps_run,
            "coe_torch_seconds": res.seconds, "coe_naive_numpy_seconds": naive_s,
            "bfs_seconds": bfs_s, "speedup_vs_naive": naive_s / res.seconds,
            "torch_vs_bfs": res.seconds / bfs_s,
        }
        rows.append(row)
        print(f"{board.name}: {board.n_states} states, {res.sweeps_run} sweeps | torch (min,+) "
              f"{res.seconds:.2f}s | naive numpy (max,x) {naive_s:.2f}s | BFS {bfs_s:.3f}s | "
              f"speed-up {row['speedup_vs_naive']:.1f}x", flush=True)
    atomic_write_json(args.json, {"rows": rows, "device": str(device), **provenance()})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
