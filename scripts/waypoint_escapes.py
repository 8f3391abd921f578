#!/usr/bin/env python
"""Stall escapes toward a waypoint, on finished runs: where the ball stalls, instead of holding a random
heading, the actor pursues a landmark chosen with its own learned distances (issue #24's "waypoints
proposed where the ball stalls"). Each run's final checkpoint (agent and replay buffer) is scored on a
pair set four ways: the actor alone; random escapes (``escaping_policy``'s held heading, 40 steps);
``one``, the landmark ``l`` minimising the composition ``D(s, l) + D(l, g)`` (paper §3 in distance
form); ``graph``, the landmark on the best path through the landmark graph (Search on the Replay
Buffer's shortest paths, :meth:`agents.planner.LandmarkPlanner.escape_waypoints`). Landmarks are the
planner's (K farthest points of the run's replay buffer, edges cut at ``--cut`` learned steps).

    .venv/bin/python scripts/waypoint_escapes.py results/her_large_replay/runs/*-seed? \\
        --pairs validation --json results/her_large_replay/waypoint_escapes_validation.json

``--pairs``: ``validation`` (reset seed ``EVAL_SEED + 200,000``, the set escape lengths were chosen
on), ``held-out`` (``+ 100,000``, 100 pairs) or ``fixed`` (the evaluation set). Each escaping way is
scored with ``--draws`` draws (escape seed and landmark draw ``d``); a run's score is their mean. Per
``FOLDER/VARIANT`` group: the means and rliable's probability that each waypoint way beats the random
heading (unpaired over runs, with its 95% interval).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, provenance  # noqa: E402
from coe_mj.experiments.report import probability_of_improvement  # noqa: E402
from coe_mj.experiments.sweep import folder_variant  # noqa: E402

PAIR_SETS = {"fixed": (0, 50), "held-out": (100_000, 100), "validation": (200_000, 50)}
"""Pair set: (offset of its reset seed from ``EVAL_SEED``, episodes)."""
WAYS = ("random", "one", "graph", "after", "planner", "planner+random")
"""``random``: the held random heading; ``one`` / ``graph``: one waypoint per stall
(:meth:`~agents.planner.LandmarkPlanner.escape_waypoints`); ``after``: from a slot's first stall on,
the planner's waypoint at every step (Search on the Replay Buffer once the actor has pinned);
``planner``: the planner at every step, no escapes; ``planner+random``: the planner with random
escapes on top (the actor pursuing the planner's waypoint until it stalls)."""


def score_run(run: Path, args) -> dict:
    """One run's scores: the actor alone, then each escaping way over ``args.draws`` draws."""
    import torch

    from coe_mj.training.checkpoint import read_config
    from coe_mj.training.config import TrainConfig
    from coe_mj.training.stall import escaping_policy
    from coe_mj.training.trainer import EVAL_SEED, Trainer, fixed_set_metrics, make_planner

    torch.set_num_threads(1)
    cfg = TrainConfig.from_dict(read_config(run)).validate()
    tr = Trainer(cfg, run)
    tr.restore()
    offset, n = PAIR_SETS[args.pairs]
    batch, edges, truth = tr.adapter.make_batch(n), tr.probe.edges if tr.probe else None, None

    def rate(policy) -> dict:
        nonlocal truth
        t = time.perf_counter()
        m, truth = fixed_set_metrics(tr.adapter, batch, policy, edges, truth, seed=EVAL_SEED + offset)
        return {"success": m["eval_success_rate"], "detour": m.get("eval_success_detour"),
                "seconds": time.perf_counter() - t}

    out = {"env": cfg.env, "without": rate(tr.agent.act)}
    planner = make_planner(dataclasses.replace(cfg, planner_landmarks=args.landmarks,
                                               planner_max_steps=args.cut), tr.agent)
    for way in WAYS:
        rows = []
        for d in range(args.draws):
            if way != "random":
                tr.refresh_planner(tr.state.env_steps, planner, d)
            act, policy = None, tr.agent.act
            if way in ("one", "graph"):
                def toward(s, g, way=way):
                    return planner.escape_waypoints(s, g, args.min_steps, way)
            else:
                toward = None
            if way.startswith("planner"):
                policy = planner.policy(tr.agent.act)
            if way == "after":
                act = planning_after_stall(tr, planner, n)
            elif way != "planner":
                act = escaping_policy(policy, tr.adapter, n, args.steps, np.random.default_rng(d),
                                      cfg.stall_window, cfg.stall_distance, toward=toward)
            row = rate(act or policy)
            if act is not None:
                row["escapes_per_episode"] = float(act.escapes_begun.mean())
            rows.append(row)
        out[way] = {"draws": rows, "mean": float(np.mean([r["success"] for r in rows]))}
    return out


def planning_after_stall(tr, planner, n: int):
    """The actor pursues the goal until its ball first stalls, then the planner's waypoint at every
    step for the rest of the episode (``escapes_begun``: the slots that stalled)."""
    from coe_mj.training.stall import StallEscape

    a, cfg = tr.adapter, tr.cfg
    stall = StallEscape(n, a.goal_dim, a.action_dim, cfg.stall_window, cfg.stall_distance * a.cell_size,
                        steps=a.max_episode_steps)

    def act(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        planned, _ = stall.escaping(a.state_to_goal(states))
        goals = goals.copy()
        if planned.any():
            goals[planned] = planner.waypoints(states[planned], goals[planned])[0]
        return tr.agent.act(states, goals)

    act.escapes_begun = stall.begun
    return act


def summarise(per_run: dict[str, dict]) -> dict:
    groups: dict[str, list[dict]] = {}
    for run, r in per_run.items():
        groups.setdefault(folder_variant(Path(run)), []).append(r)
    out = {}
    for g, rs in groups.items():
        per = {"without": np.array([r["without"]["success"] for r in rs]),
               **{w: np.array([r[w]["mean"] for r in rs]) for w in WAYS}}
        out[g] = {"runs": len(rs), **{f"{k}_mean": float(v.mean()) for k, v in per.items()},
                  **{f"{k}_per_run": v.tolist() for k, v in per.items()},
                  **{f"{w}_over_random": probability_of_improvement(per[w], per["random"]) for w in WAYS[1:]}}
    return out


def markdown(summary: dict, head: str) -> list[str]:
    def ci(p):
        return f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"

    md = [head, "", "| runs | n | actor alone | random heading | waypoint, one hop | waypoint, graph "
          "| planner after the stall | planner | planner + random heading |",
          "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for g, s in summary.items():
        md.append(f"| {g} | {s['runs']} | {s['without_mean']:.2f} | "
                  + " | ".join(f"{s[f'{w}_mean']:.2f}" for w in WAYS) + " |")
    md += ["", "P(way > random heading), rliable, 95% intervals:", ""]
    md += [f"- {g}: " + "; ".join(f"{w} {ci(s[f'{w}_over_random'])}" for w in WAYS[1:])
           for g, s in summary.items()]
    return md


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--pairs", choices=tuple(PAIR_SETS), default="validation")
    ap.add_argument("--steps", type=int, default=40, help="escape steps (the random heading's 40)")
    ap.add_argument("--draws", type=int, default=2, help="escape seeds and landmark draws per way")
    ap.add_argument("--landmarks", type=int, default=100, help="K, the planner's default")
    ap.add_argument("--cut", type=float, default=40.0, help="edges over this many learned steps are cut")
    ap.add_argument("--min-steps", type=float, default=10.0,
                    help="a waypoint is at least this many learned steps from the stalled ball")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--md", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.steps < 1 or args.draws < 1 or args.landmarks < 2 or not args.cut > 0 or args.min_steps < 0:
        raise SystemExit(f"waypoint_escapes.py: --steps and --draws must be >= 1, --landmarks >= 2, "
                         f"--cut > 0 and --min-steps >= 0, got {args.steps}, {args.draws}, {args.landmarks}, "
                         f"{args.cut}, {args.min_steps}")
    from coe_mj.training.trainer import EVAL_SEED

    per_run = {}
    for run in args.runs:
        per_run[str(run)] = score_run(run, args)
        r = per_run[str(run)]
        print(run, r["without"]["success"], {w: r[w]["mean"] for w in WAYS}, flush=True)
    offset, n = PAIR_SETS[args.pairs]
    summary = summarise(per_run)
    prov = provenance()
    head = (f"Stall escapes toward a waypoint ({args.steps} steps, K = {args.landmarks} landmarks, cut "
            f"{args.cut:g}, waypoints at least {args.min_steps:g} learned steps away; {args.draws} draws), "
            f"{args.pairs} pairs ({n}, reset seed {EVAL_SEED + offset}). Made by `{prov['command']}`.")
    md = markdown(summary, head)
    print("\n".join(md))
    settings = {k: getattr(args, k) for k in ("pairs", "steps", "draws", "landmarks", "cut", "min_steps")}
    if args.json:
        atomic_write_json(args.json, {**settings, "pairs_seed": EVAL_SEED + offset, "episodes": n,
                                      "runs": per_run, "summary": summary, **prov})
    if args.md:
        atomic_write_bytes(args.md, ("\n".join(md) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
