#!/usr/bin/env python
"""What ``coe-mj sweep --ship-results`` costs: the bytes a run sends home and the time it adds, against
the same job on the same cluster writing the shared folder itself, measured in one run.

    .venv/bin/python scripts/bench_ship.py                        # writes results/bench_ship.json
    .venv/bin/python scripts/bench_ship.py --env coe_mj/ContinuousGrid-v0 --epochs 2 --json /tmp/b.json

A ``ray.cluster_utils.Cluster`` on this machine (a head without CPUs, one worker node of one CPU) runs
one job (``--env``, DDPG, ``fast`` preset, ``--epochs`` epochs) twice, alternating ``--repeats`` times:
writing OUT directly, and shipping its files home. Ship mode sends every file that changed about once a
second: the checkpoint (networks, optimisers, the replay buffer, replaced after every epoch) dominates,
so the bytes per epoch are about the checkpoint's size.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.experiments.sweep import parse_grid, run_sweep  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="PointMaze_UMaze-v3")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", type=Path, default=Path("results/bench_ship.json"))
    args = ap.parse_args()
    if args.epochs < 1 or args.repeats < 1:
        print("bench_ship: error: --epochs and --repeats must be >= 1", file=sys.stderr)
        return 2
    from ray.cluster_utils import Cluster

    prov = provenance()
    grid = parse_grid(args.env, "ddpg", 1, 0, "fast", args.epochs, ["tensorboard=false"])
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    times: dict[str, list[float]] = {"shared": [], "shipped": []}
    shipped_bytes, checkpoint_bytes = None, None
    try:
        root = Path(tempfile.mkdtemp(prefix="bench_ship_"))
        for r in range(args.repeats):
            for mode in ("shared", "shipped"):
                out = root / f"{mode}{r}"
                t0 = time.perf_counter()
                states = run_sweep(grid, out, address=cluster.address, progress=False,
                                   ship_results=mode == "shipped")
                times[mode].append(time.perf_counter() - t0)
                (state,) = states.values()
                if state["state"] != "done":
                    print(f"bench_ship: error: the job failed: {state}", file=sys.stderr)
                    return 1
                if mode == "shipped":
                    shipped_bytes = state["shipped_bytes"]
                    checkpoint_bytes = next(out.glob("runs/*/*/checkpoint.pt")).stat().st_size
    finally:
        cluster.shutdown()
    best = {m: min(t) for m, t in times.items()}
    result = {"env": args.env, "epochs": args.epochs, "repeats": args.repeats, "wall_seconds": times,
              "best_wall_seconds": best, "time_ratio_shipped_over_shared": best["shipped"] / best["shared"],
              "shipped_bytes_per_run": shipped_bytes, "checkpoint_bytes": checkpoint_bytes,
              "shipped_bytes_per_epoch": shipped_bytes / (args.epochs + 1), **prov}
    atomic_write_json(args.json, result)
    print(json.dumps({k: result[k] for k in ("best_wall_seconds", "time_ratio_shipped_over_shared",
                                             "shipped_bytes_per_run", "checkpoint_bytes")}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
