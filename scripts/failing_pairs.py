#!/usr/bin/env python
"""Which start-goal pairs of the fixed evaluation set each group of runs fails, pair by pair: are the
failures the same pairs in every seed (the task's hard core for that agent), or different pairs per
seed (noise in where a policy happens to pin)?

Each run is scored by ``coe-mj evaluate``'s protocol on its final checkpoint; runs group by
``FOLDER/VARIANT`` (the results folder and the run's variant), and per group the table counts the pairs
that every seed solves, that no seed solves, and those in between, with their true steps.

    .venv/bin/python scripts/failing_pairs.py results/her_large_replay/runs/*-seed? \\
        results/her_large_planner/runs/ddpg+her-seed? results/her_large_planner/runs/coe-*-seed? \\
        --json results/her_large_replay/failing_pairs.json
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
from coe_mj.experiments.sweep import folder_variant  # noqa: E402
from coe_mj.training.checkpoint import read_config  # noqa: E402


def summarise(won: np.ndarray, steps: np.ndarray, detour: np.ndarray) -> dict:
    """``won``: seeds × pairs successes of one group; the pairs every seed solves, none does, some do."""
    solved = won.sum(axis=0)
    n = won.shape[0]

    def part(mask: np.ndarray) -> dict:
        return {"pairs": int(mask.sum()), "detour": int(detour[mask].sum()),
                "true_steps_mean": float(steps[mask].mean()) if mask.any() else None}

    return {"seeds": n, "success_per_seed": won.mean(axis=1).tolist(),
            "solved_by_every_seed": part(solved == n), "solved_by_no_seed": part(solved == 0),
            "solved_by_some": part((solved > 0) & (solved < n)), "seeds_solving": solved.tolist()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from coe_mj.experiments.evaluate import evaluate_policy

    per_run, envs = {}, set()
    for run in args.runs:
        env = read_config(run)["env"]
        envs.add(env)
        r = evaluate_policy(env, str(run), straight_push=False)
        per_run[str(run)] = r
        print(f"{run}: {r['eval_success_rate']:.2f}", flush=True)
    if len(envs) != 1:
        raise SystemExit(f"failing_pairs.py: the runs must share one env, got {sorted(envs)}")
    first = next(iter(per_run.values()))
    steps, detour = np.array(first["eval_pair_true_steps"]), np.array(first["eval_pair_detour"])
    groups: dict[str, list] = {}
    for run, r in per_run.items():
        groups.setdefault(folder_variant(Path(run)), []).append(r["eval_success_per_pair"])
    out = {"env": envs.pop(), "pair_true_steps": steps.tolist(), "pair_detour": detour.tolist(),
           "groups": {g: summarise(np.array(w), steps, detour) for g, w in groups.items()},
           "runs": {run: r["eval_success_per_pair"] for run, r in per_run.items()}}
    for g, s in out["groups"].items():
        every, none, some = (s[k] for k in ("solved_by_every_seed", "solved_by_no_seed", "solved_by_some"))
        print(f"{g}: every seed {every['pairs']}, no seed {none['pairs']} (mean true steps "
              f"{none['true_steps_mean']}), some {some['pairs']}")
    if args.json:
        atomic_write_json(args.json, {**out, **provenance()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
