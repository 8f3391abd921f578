#!/usr/bin/env python
"""Ways out of a stall, on finished runs (issue #24: "waypoints proposed where the ball stalls").
Each run's final checkpoint (agent and replay buffer) is scored on a pair set with the actor alone
and with each ``--ways`` way (all by default):

* ``random``: act-time stall escapes as committed (``escaping_policy``: a held random heading, 40 steps);
* ``across``: the same, the heading the actor's own push turned a quarter turn to a random side;
* ``one``: the actor pursues, for the escape's steps, the landmark ``l`` minimising the composition
  ``D(s, l) + D(l, g)`` (paper §3 in distance form; :meth:`agents.planner.LandmarkPlanner.escape_waypoints`);
* ``graph``: the landmark on the best path through the landmark graph (Search on the Replay Buffer's
  shortest paths);
* ``after``: from a slot's first stall on, the planner's waypoint at every step;
* ``planner``: the planner at every step, no escapes; ``planner+random``: the planner with random
  escapes on top.

Landmarks are the planner's (K farthest points of the run's replay buffer, edges cut at ``--cut``
learned steps).

    .venv/bin/python scripts/escape_ways.py results/her_large_replay/runs/*-seed? \\
        --pairs validation --json results/her_large_replay/escape_ways_validation.json

``--pairs``: ``validation`` (reset seed ``EVAL_SEED + 200,000``, the set escape lengths were chosen
on), ``held-out`` (``+ 100,000``, 100 pairs) or ``fixed`` (the evaluation set). Each way is scored
with ``--draws`` draws (escape seed and landmark draw ``d``); a run's score is their mean. Per
``FOLDER/VARIANT`` group: the means and rliable's probability that each way beats the random heading
(unpaired over runs, with its 95% interval).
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
WAYS = ("random", "across", "one", "graph", "after", "planner", "planner+random")
"""The ways out of a stall (the module's docstring)."""
LABELS = {"random": "random heading", "across": "push turned", "one": "waypoint, one hop",
          "graph": "waypoint, graph", "after": "planner after the stall", "planner": "planner",
          "planner+random": "planner + random heading"}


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
    for way in args.ways:
        rows = []
        for d in range(args.draws):
            if way not in ("random", "across"):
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
                                      cfg.stall_window, cfg.stall_distance,
                                      "across" if way == "across" else "held", toward=toward)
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


def summarise(per_run: dict[str, dict], ways: list[str]) -> dict:
    groups: dict[str, list[dict]] = {}
    for run, r in per_run.items():
        groups.setdefault(folder_variant(Path(run)), []).append(r)
    out = {}
    for g, rs in groups.items():
        per = {"without": np.array([r["without"]["success"] for r in rs]),
               **{w: np.array([r[w]["mean"] for r in rs]) for w in ways}}
        out[g] = {"runs": len(rs), **{f"{k}_mean": float(v.mean()) for k, v in per.items()},
                  **{f"{k}_per_run": v.tolist() for k, v in per.items()}}
        if "random" in ways:
            out[g].update({f"{w}_over_random": probability_of_improvement(per[w], per["random"])
                           for w in ways if w != "random"})
    return out


def markdown(summary: dict, head: str, ways: list[str]) -> list[str]:
    def ci(p):
        return f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"

    md = [head, "", "| runs | n | actor alone | " + " | ".join(LABELS[w] for w in ways) + " |",
          "| --- | ---: | ---: | " + " | ".join("---:" for _ in ways) + " |"]
    md += [f"| {g} | {s['runs']} | {s['without_mean']:.2f} | "
           + " | ".join(f"{s[f'{w}_mean']:.2f}" for w in ways) + " |" for g, s in summary.items()]
    others = [w for w in ways if w != "random"]
    if "random" in ways and others:
        md += ["", "P(way > random heading), rliable, 95% intervals:", ""]
        md += [f"- {g}: " + "; ".join(f"{w} {ci(s[f'{w}_over_random'])}" for w in others)
               for g, s in summary.items()]
    return md


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--pairs", choices=tuple(PAIR_SETS), default="validation")
    ap.add_argument("--ways", default=",".join(WAYS), help=f"comma-separated, of {', '.join(WAYS)}")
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
        raise SystemExit(f"escape_ways.py: --steps and --draws must be >= 1, --landmarks >= 2, "
                         f"--cut > 0 and --min-steps >= 0, got {args.steps}, {args.draws}, {args.landmarks}, "
                         f"{args.cut}, {args.min_steps}")
    args.ways = [w for w in args.ways.split(",") if w]
    bad = [w for w in args.ways if w not in WAYS]
    if bad or not args.ways:
        raise SystemExit(f"escape_ways.py: --ways takes some of {', '.join(WAYS)}, got {bad or args.ways}")
    from coe_mj.training.trainer import EVAL_SEED

    per_run = {}
    for run in args.runs:
        per_run[str(run)] = score_run(run, args)
        r = per_run[str(run)]
        print(run, r["without"]["success"], {w: r[w]["mean"] for w in args.ways}, flush=True)
    offset, n = PAIR_SETS[args.pairs]
    summary = summarise(per_run, args.ways)
    prov = provenance()
    head = (f"Ways out of a stall ({args.steps} steps, K = {args.landmarks} landmarks, cut "
            f"{args.cut:g}, waypoints at least {args.min_steps:g} learned steps away; {args.draws} draws), "
            f"{args.pairs} pairs ({n}, reset seed {EVAL_SEED + offset}). Made by `{prov['command']}`.")
    md = markdown(summary, head, args.ways)
    print("\n".join(md))
    settings = {k: getattr(args, k)
                for k in ("pairs", "ways", "steps", "draws", "landmarks", "cut", "min_steps")}
    if args.json:
        atomic_write_json(args.json, {**settings, "pairs_seed": EVAL_SEED + offset, "episodes": n,
                                      "runs": per_run, "summary": summary, **prov})
    if args.md:
        atomic_write_bytes(args.md, ("\n".join(md) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
