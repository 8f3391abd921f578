#!/usr/bin/env python
"""Env steps per second: each coe-mj env single and batched, against PointMaze_UMaze-v3 stepped in the
same run. Random actions are drawn before timing; episodes reset as they end.

    .venv/bin/python scripts/bench_envs.py                     # writes results/bench_envs.json
    .venv/bin/python scripts/bench_envs.py --seconds 1 --json /tmp/b.json
    # the same measurements under another MuJoCo build, in the same run (this one against that one):
    .venv/bin/pip install --no-deps --target /tmp/mj401 mujoco==4.0.1 mujoco-core==4.0.1
    .venv/bin/python scripts/bench_envs.py --against /tmp/mj401 --json results/bench_envs_mujoco.json

Targets: the batched numpy grid >= 1,000,000 steps/s at batch 1,024; the single MuJoCo grid at least
as fast as PointMaze in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from envs.adapter import make_adapter  # noqa: E402


def time_single(env_id: str, seconds: float) -> float:
    env = make_adapter(env_id).make_env()
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, size=(4096, 2)).astype(np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in acts[:512]:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        n += 512
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


def time_batch(env_id: str, num_envs: int, seconds: float) -> float:
    batch = make_adapter(env_id).make_batch(num_envs)
    batch.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, size=(16, num_envs, 2))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in acts:
            batch.step(a)
        n += len(acts) * num_envs
    return n / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=3.0, help="time per measurement (default 3)")
    ap.add_argument("--json", type=Path, default=Path("results/bench_envs.json"))
    ap.add_argument("--against", type=Path, default=None,
                    help="a folder holding another MuJoCo build (pip install --target DIR mujoco==X): the "
                         "same measurements run under it in a child process, and the ratios this/that")
    args = ap.parse_args()
    if args.against is not None:
        return compare_builds(args)
    rows = []

    def add(name: str, env_id: str, mode: str, batch: int, rate: float) -> None:
        rows.append({"name": name, "env": env_id, "mode": mode, "batch": batch, "steps_per_second": rate})
        print(f"{name:<34} {rate:>14,.0f} steps/s", flush=True)

    pm = time_single("PointMaze_UMaze-v3", args.seconds)
    add("PointMaze_UMaze-v3 single", "PointMaze_UMaze-v3", "single", 1, pm)
    for env_id, batches in [("coe_mj/ContinuousGrid-v0", (1024,)), ("coe_mj/PointMassGrid-v0", (64, 1024))]:
        add(f"{env_id} single", env_id, "single", 1, time_single(env_id, args.seconds))
        for b in batches:
            add(f"{env_id} batch {b}", env_id, "batch", b, time_batch(env_id, b, args.seconds))
    by = {r["name"]: r["steps_per_second"] for r in rows}
    ratios = {
        "grid_batch1024_steps_per_second": by["coe_mj/ContinuousGrid-v0 batch 1024"],
        "grid_batch1024_vs_1M_target": by["coe_mj/ContinuousGrid-v0 batch 1024"] / 1e6,
        "grid_single_vs_pointmaze": by["coe_mj/ContinuousGrid-v0 single"] / pm,
        "mujoco_single_vs_pointmaze": by["coe_mj/PointMassGrid-v0 single"] / pm,
        "mujoco_batch1024_vs_pointmaze": by["coe_mj/PointMassGrid-v0 batch 1024"] / pm,
    }
    for k, v in ratios.items():
        print(f"{k:<34} {v:>14,.2f}")
    import mujoco

    atomic_write_json(args.json, {"rows": rows, "ratios": ratios, "mujoco": mujoco.__version__,
                                  **provenance()})
    print(f"wrote {args.json}")
    return 0


def measure_under(path: Path | None, seconds: float) -> dict:
    """This script's measurements in a child process, with ``path`` (a MuJoCo build) first on the path."""
    if path is not None and not (path / "mujoco").is_dir():
        raise SystemExit(f"bench_envs: error: --against {path} holds no mujoco package "
                         f"(make one with: pip install --no-deps --target {path} mujoco==VERSION)")
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(path.resolve()), env.get("PYTHONPATH", "")])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "b.json"
        subprocess.run([sys.executable, __file__, "--seconds", str(seconds), "--json", str(out)],
                       env=env, check=True)
        return json.loads(out.read_text())


def compare_builds(args) -> int:
    """The installed MuJoCo against ``--against``, each measured in its own child, one after the other in
    this run; each row's steps/s under both and the ratio (installed / against)."""
    here = measure_under(None, args.seconds)
    there = measure_under(args.against, args.seconds)
    rows = []
    for a, b in zip(here["rows"], there["rows"], strict=True):
        ratio = a["steps_per_second"] / b["steps_per_second"]
        rows.append({"name": a["name"], f"steps_per_second_mujoco_{here['mujoco']}": a["steps_per_second"],
                     f"steps_per_second_mujoco_{there['mujoco']}": b["steps_per_second"], "ratio": ratio})
        print(f"{a['name']:<34} {here['mujoco']}: {a['steps_per_second']:>12,.0f}  {there['mujoco']}: "
              f"{b['steps_per_second']:>12,.0f}  ratio {ratio:.2f}")
    atomic_write_json(args.json, {"installed": here["mujoco"], "against": there["mujoco"], "rows": rows,
                                  "runs": {"installed": here, "against": there}, **provenance()})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
