#!/usr/bin/env python
"""Throughput of a sweep against the same jobs run one after another in one process, in one run.

    .venv/bin/python scripts/bench_sweep.py                      # writes results/bench_sweep.json
    .venv/bin/python scripts/bench_sweep.py --jobs 4 --epochs 2 --json /tmp/bs.json

The jobs: ``--jobs`` seeds of DDPG (``fast`` preset, numpy grid, ``--epochs`` epochs each). First
sequentially in this process, with torch's default threads (how a reproduction script ran before the
sweep), then as a ``coe-mj sweep`` on the embedded local Ray (one torch thread per job, one job per
CPU). Throughput is gradient updates per second of wall time, Ray's start-up included; the ratio is
sweep / sequential. Target on this project's 2-core machine: ≥ 1.8×.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.experiments.sweep import parse_grid, plan, run_sweep  # noqa: E402
from coe_mj.training.config import TrainConfig  # noqa: E402
from coe_mj.training.trainer import train  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=4, help="jobs (seeds) in the set (default 4)")
    ap.add_argument("--epochs", type=int, default=3, help="epochs per job (default 3)")
    ap.add_argument("--json", type=Path, default=Path("results/bench_sweep.json"))
    args = ap.parse_args()
    if args.jobs < 1 or args.epochs < 1:
        print(f"bench_sweep: error: --jobs and --epochs must be >= 1, got {args.jobs}, {args.epochs}",
              file=sys.stderr)
        return 2
    prov = provenance()
    grid = parse_grid("coe_mj/ContinuousGrid-v0", "ddpg", args.jobs, 0, "fast", args.epochs, [])
    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    jobs = plan(grid, root / "sequential")
    threads = torch.get_num_threads()
    t0 = time.perf_counter()
    for job in jobs:
        train(TrainConfig.from_dict(job.config), job.run_dir)
    sequential = time.perf_counter() - t0
    t0 = time.perf_counter()
    states = run_sweep(grid, root / "sweep", progress=sys.stderr.isatty())
    swept = time.perf_counter() - t0
    if any(s["state"] != "done" for s in states.values()):
        print(f"bench_sweep: error: sweep jobs failed: {states}", file=sys.stderr)
        return 1
    updates = sum(json.loads((j.run_dir / "summary.json").read_text())["updates"] for j in jobs)
    rows = {"sequential": {"wall_seconds": sequential, "updates_per_second": updates / sequential,
                           "torch_threads": threads},
            "sweep": {"wall_seconds": swept, "updates_per_second": updates / swept, "torch_threads": 1}}
    ratio = sequential / swept
    for k, v in rows.items():
        print(f"{k:<11} {v['wall_seconds']:7.1f} s  {v['updates_per_second']:8.1f} updates/s")
    print(f"sweep / sequential throughput: {ratio:.2f}x")
    atomic_write_json(args.json, {"jobs": args.jobs, "epochs": args.epochs, "updates": updates, "rows": rows,
                                  "sweep_vs_sequential": ratio, **prov})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
