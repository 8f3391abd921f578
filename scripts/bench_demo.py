#!/usr/bin/env python
"""How many updates the demo needs: ``coe-mj demo``'s two runs (the ``fast`` preset on the numpy grid,
three epochs, one torch thread) over several seeds at each ``updates_per_epoch`` budget.

    .venv/bin/python scripts/bench_demo.py                        # writes results/bench_demo.json
    .venv/bin/python scripts/bench_demo.py --seeds 2 --budgets 1500 --json /tmp/d.json

The demo is bound by COE-DDPG's updates (~94% of its run in a profile), so a shorter demo means fewer
of them. The question this answers: at which budget does COE-DDPG still end ahead of DDPG on the fixed
evaluation set on every seed, and what does its run cost there. Per budget and seed: the fixed-set
success after each epoch for both agents and each run's wall time. The runs go one after the other in
this process (one thread), into ``--work`` (resumable: a finished run is read back, not rerun; one
interrupted part-way starts again, so that every wall time is a whole run's), so
the wall times are those of one run on one core with whatever else the machine runs beside it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.experiments.demo import demo_config  # noqa: E402
from coe_mj.training.checkpoint import read_metrics  # noqa: E402
from coe_mj.training.trainer import train  # noqa: E402

ALGOS = ("coe-ddpg", "ddpg")


def one_run(algo: str, seed: int, budget: int, args) -> dict:
    """One demo run at ``budget`` updates per epoch; its per-epoch fixed-set success and wall time."""
    run_dir = args.work / f"u{budget}" / f"{algo}-seed{seed}"
    done = run_dir / "bench_demo.json"
    if done.is_file():
        return json.loads(done.read_text())
    cfg = demo_config(args.env, algo, seed, args.epochs, updates_per_epoch=budget)
    if run_dir.exists():  # a run interrupted earlier starts again: the bench times whole runs (~1 min)
        shutil.rmtree(run_dir)
    start = time.perf_counter()
    train(cfg, run_dir, progress_bar=False)
    wall = time.perf_counter() - start
    record = {"algo": algo, "seed": seed, "updates_per_epoch": budget,
              "eval_success_by_epoch": [r["eval_success_rate"] for r in read_metrics(run_dir)],
              "wall_seconds": wall}
    atomic_write_json(done, record)
    return record


def summary(records: list[dict], budget: int) -> dict:
    """Per budget: the seeds on which COE-DDPG's final fixed-set success beats DDPG's, both means."""
    final = {a: {r["seed"]: r["eval_success_by_epoch"][-1] for r in records if r["algo"] == a} for a in ALGOS}
    seeds = sorted(final["ddpg"])
    ahead = [s for s in seeds if final["coe-ddpg"][s] > final["ddpg"][s]]
    walls = [r["wall_seconds"] for r in records if r["algo"] == "coe-ddpg"]
    return {"updates_per_epoch": budget, "seeds": seeds, "coe_ahead_on": ahead,
            "coe_ahead_on_every_seed": len(ahead) == len(seeds),
            "coe_final": [final["coe-ddpg"][s] for s in seeds],
            "ddpg_final": [final["ddpg"][s] for s in seeds],
            "coe_final_mean": sum(final["coe-ddpg"].values()) / len(seeds),
            "ddpg_final_mean": sum(final["ddpg"].values()) / len(seeds),
            "coe_wall_seconds_mean": sum(walls) / len(walls)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="coe_mj/ContinuousGrid-v0")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--epochs", type=int, default=3, help="the demo's epochs (default 3, as coe-mj demo)")
    ap.add_argument("--budgets", default="1500,1000",
                    help="comma-separated updates per epoch (1500: the fast preset's, the demo's)")
    ap.add_argument("--work", type=Path, default=Path("runs/bench_demo"), help="the run folders")
    ap.add_argument("--json", type=Path, default=Path("results/bench_demo.json"))
    args = ap.parse_args(argv)
    try:
        budgets = [int(b) for b in args.budgets.split(",") if b]
    except ValueError:
        ap.error(f"--budgets must be comma-separated integers, got {args.budgets!r}")
    if args.seeds < 1 or args.epochs < 1 or not budgets or min(budgets) < 1:
        ap.error(f"--seeds, --epochs and every budget must be >= 1, got {args.seeds}, {args.epochs}, "
                 f"{budgets}")
    torch.set_num_threads(1)
    prov = provenance()
    runs = []
    for budget in budgets:
        for seed in range(args.seeds):
            for algo in ALGOS:
                r = one_run(algo, seed, budget, args)
                runs.append(r)
                print(json.dumps(r), flush=True)
    out = {"env": args.env, "epochs": args.epochs, "torch_threads": 1,
           "budgets": [summary([r for r in runs if r["updates_per_epoch"] == b], b) for b in budgets],
           "runs": runs, **prov}
    atomic_write_json(args.json, out)
    for b in out["budgets"]:
        print(f"{b['updates_per_epoch']} updates/epoch: COE-DDPG ahead on {len(b['coe_ahead_on'])}/"
              f"{len(b['seeds'])} seeds (final {b['coe_final_mean']:.2f} vs DDPG "
              f"{b['ddpg_final_mean']:.2f}), "
              f"COE-DDPG run {b['coe_wall_seconds_mean']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
