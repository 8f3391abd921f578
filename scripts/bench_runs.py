#!/usr/bin/env python
"""Whole runs, side by side: DDPG+HER, the best COE form and SB3's TD3/SAC+HER on one short budget, one
torch thread each, one after another in this process; wall time per run, the ratios to SB3's TD3+HER,
and where our runs' time goes.

    .venv/bin/python scripts/bench_runs.py                        # writes results/bench_runs.json
    .venv/bin/python scripts/bench_runs.py --env coe_mj/ContinuousGrid-v0 --steps 6000 --json /tmp/r.json

Every run is the run ``coe-mj compare`` makes (``coe_mj.experiments.compare.run_ours`` / ``run_sb3``:
the same preset, evaluation points and update schedule). Our runs' time is split by timing the
trainer's and the agent's own methods from outside (wrappers on the instance; no code of the trainer
changes): set-up (env families, the agent, the collection and evaluation batches, the value probe),
acting, env steps, replay writes, batch sampling with HER relabelling, the agent's target, critic,
actor and extra (Generator, grounding) steps and target-network updates, the fixed-set evaluation,
the value diagnostics, checkpoints and metrics. What is left is the loop's own overhead. Before the
runs, each of our variants' trainer is also built in a fresh interpreter (``fresh_process_setup``:
torch's import, then the trainer), what a sweep job or a CLI call pays.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402

OURS = ("ddpg+her", "coe-ddpg-insample-twin-junction+her")
SB3 = ("sb3-td3+her", "sb3-sac+her", "sb3-tqc+her")  # TQC (sb3-contrib): only when --variants names it
DEFAULT = (*OURS, "sb3-td3+her", "sb3-sac+her")


class Clock:
    """Seconds per part, accumulated by wrapping callables."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    def wrap(self, key: str, fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[key] += time.perf_counter() - t0
        return timed

    def patch(self, obj: Any, name: str, key: str) -> None:
        """``obj.name`` timed under ``key`` (on the instance; frozen dataclasses too)."""
        if hasattr(obj, name):
            object.__setattr__(obj, name, self.wrap(key, getattr(obj, name)))


def timed_trainer(clock: Clock):
    """A ``Trainer`` subclass whose set-up and loop parts are timed into ``clock``."""
    from coe_mj.training import trainer as tm

    class Timed(tm.Trainer):
        def __init__(self, cfg, run_dir, progress_bar=False):
            real_adapter, real_agent = tm.make_adapter, tm.make_agent
            real_probe = tm.ValueProbe.__dict__["for_adapter"]  # the classmethod itself, put back after

            def adapter(*a, **k):
                ad = clock.wrap("set-up: env family (make_adapter)", real_adapter)(*a, **k)
                clock.patch(ad, "make_batch", "set-up: collection and evaluation envs")
                return ad

            tm.make_adapter = adapter
            tm.make_agent = clock.wrap("set-up: agent", real_agent)
            tm.ValueProbe.for_adapter = clock.wrap("set-up: value probe", tm.ValueProbe.for_adapter)
            t0 = time.perf_counter()
            try:
                super().__init__(cfg, run_dir, progress_bar)
            finally:
                tm.make_adapter, tm.make_agent = real_adapter, real_agent
                tm.ValueProbe.for_adapter = real_probe
            clock.seconds["set-up (all)"] += time.perf_counter() - t0
            a = self.agent
            clock.patch(a, "act", "act (policy)")
            clock.patch(self.envs, "step", "env steps (collection)")
            clock.patch(self.buffer, "add", "replay writes")
            clock.patch(self, "sample", "batch sampling and HER relabelling")
            for name in ("critic_target", "critic_step", "policy_step", "extra_steps", "update_targets"):
                clock.patch(a, name, f"update: {name}")
            clock.patch(self, "evaluate_detail", "evaluation (fixed set, with diagnostics)")
            if self.probe is not None:
                clock.patch(self.probe, "report", "evaluation: value diagnostics")
            clock.patch(self, "save", "checkpoints")
            clock.patch(self, "write_metrics", "metrics.jsonl")

    return Timed


def run_ours(variant: str, args: argparse.Namespace, run_dir: Path) -> dict[str, Any]:
    from coe_mj.experiments import compare

    clock = Clock()
    real = compare.Trainer
    compare.Trainer = timed_trainer(clock)
    t0 = time.perf_counter()
    try:
        compare.run_ours(variant, args, 0, run_dir)
    finally:
        compare.Trainer = real
    wall = time.perf_counter() - t0
    parts = dict(clock.seconds)
    # the evaluation's own time without the diagnostics inside it, the updates' total
    parts["evaluation (fixed set, with diagnostics)"] -= parts.get("evaluation: value diagnostics", 0.0)
    parts = {("evaluation (fixed set)" if k.startswith("evaluation (") else k): v for k, v in parts.items()}
    setup = parts.pop("set-up (all)")
    parts["set-up: other"] = setup - sum(v for k, v in parts.items() if k.startswith("set-up:"))
    parts["other (loop, logging, plots)"] = wall - setup - sum(v for k, v in parts.items()
                                                                 if not k.startswith("set-up"))
    return {"wall_seconds": wall, "seconds": dict(sorted(parts.items(), key=lambda kv: -kv[1]))}


def run_sb3(variant: str, args: argparse.Namespace) -> dict[str, Any]:
    from coe_mj.experiments import compare

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:  # its checkpoint after each evaluation is part of its run
        compare.run_sb3(variant, args, 0, Path(tmp), {"bench": variant})
    return {"wall_seconds": time.perf_counter() - t0}


#: run in a fresh interpreter by :func:`fresh_setup`: the seconds to import torch, then to build the
#: trainer of a run exactly as ``coe-mj compare`` builds it (its config, then ``Trainer``)
FRESH = """
import json, sys, tempfile, time
t0 = time.perf_counter()
import torch
torch.set_num_threads(1)
t1 = time.perf_counter()
import argparse
from coe_mj.experiments import compare
from coe_mj.training.trainer import Trainer
variant, run_args = sys.argv[1], argparse.Namespace(**json.loads(sys.argv[2]))
cfg = compare.our_config(variant, run_args, 0)
t2 = time.perf_counter()
Trainer(cfg, tempfile.mkdtemp())
t3 = time.perf_counter()
print(json.dumps({"import_torch": t1 - t0, "import_and_config": t2 - t1, "trainer": t3 - t2,
                  "total": t3 - t0, "torch_dynamo_imported": "torch._dynamo" in sys.modules}))
"""


def fresh_setup(variant: str, run_args: argparse.Namespace) -> dict[str, Any]:
    """Seconds from a fresh interpreter to a built trainer, in parts (:data:`FRESH`); ``run_args``: the
    comparison's arguments the run's config comes from."""
    import json
    import subprocess

    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", FRESH, variant, json.dumps(vars(run_args))],
                         capture_output=True, text=True, check=True, cwd=root,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="PointMaze_UMaze-v3")
    ap.add_argument("--steps", type=int, default=24_000, help="env-step budget per run (default 24,000)")
    ap.add_argument("--eval-every", type=int, default=6_000)
    ap.add_argument("--preset", default="fast", choices=("smoke", "fast", "paper"))
    ap.add_argument("--variants", default=",".join(DEFAULT),
                    help="comma-separated (default: ours and SB3's TD3 and SAC; sb3-tqc+her adds TQC)")
    ap.add_argument("--json", type=Path, default=Path("results/bench_runs.json"))
    args = ap.parse_args(argv)
    import torch

    from coe_mj.experiments.compare import preset_updates_per_step

    torch.set_num_threads(1)
    # once-per-process costs, paid here before the clock of any run (they would otherwise fall on
    # whichever run is timed first): PyTorch imports torch._dynamo the first time a torch.optim optimiser
    # is built (2-3 s; SB3's are, ours skip it: agents.base.Adam), and the env's family imports its
    # packages (gymnasium-robotics: ~1 s)
    from envs.adapter import make_adapter

    t = time.perf_counter()
    torch.optim.Adam([torch.nn.Parameter(torch.zeros(1))])
    make_adapter(args.env)
    warm_up = time.perf_counter() - t
    print(f"process warm-up (torch._dynamo import, the env family's imports): {warm_up:.1f} s", flush=True)
    run_args = argparse.Namespace(env=args.env, preset=args.preset, steps=args.steps,
                                  eval_every=args.eval_every, updates_per_step=None, set=[],
                                  sb3_continuing=False)
    run_args.updates_per_step = preset_updates_per_step(run_args)
    fresh = {v: fresh_setup(v, run_args) for v in args.variants.split(",") if v in OURS}
    for v, f in fresh.items():
        print(f"fresh process to a built trainer, {v}: {f['total']:.1f} s (torch's import "
              f"{f['import_torch']:.1f} s, the trainer {f['trainer']:.1f} s)", flush=True)
    rows: dict[str, dict[str, Any]] = {}
    for v in [x for x in args.variants.split(",") if x]:
        with tempfile.TemporaryDirectory() as tmp:
            rows[v] = run_sb3(v, run_args) if v in SB3 else run_ours(v, run_args, Path(tmp) / v)
        print(f"{v}: {rows[v]['wall_seconds']:.1f} s", flush=True)
    ref = rows.get("sb3-td3+her", {}).get("wall_seconds")
    ratios = {f"{v}_vs_sb3_td3": r["wall_seconds"] / ref for v, r in rows.items() if ref}
    for v, r in rows.items():
        if "seconds" in r:
            print(f"\n{v}, {r['wall_seconds']:.1f} s:")
            for k, s in r["seconds"].items():
                print(f"  {k:<48} {s:8.2f} s  {100 * s / r['wall_seconds']:5.1f}%")
    print("\n" + "\n".join(f"{k}: {x:.2f}x" for k, x in ratios.items()))
    atomic_write_json(args.json, {"env": args.env, "steps": args.steps, "eval_every": args.eval_every,
                                  "preset": args.preset, "torch_threads": torch.get_num_threads(),
                                  "process_warm_up_seconds": warm_up, "fresh_process_setup": fresh,
                                  "runs": rows, "ratios": ratios,
                                  **provenance()})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
