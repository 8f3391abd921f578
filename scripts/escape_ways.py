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
import json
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
                  **{f"{k}_per_run": v.tolist() for k, v in per.items()},
                  **{f"{w}_draws_per_run": [[d["success"] for d in r[w]["draws"]] for r in rs]
                     for w in ways}}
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
        md += ["", "P(way > random heading), rliable, 95% intervals, over runs (one run: no interval, "
                   "its draws instead):", ""]
        def line(g: str, s: dict) -> str:
            if s["runs"] > 1:
                return f"- {g}: " + "; ".join(f"{w} {ci(s[f'{w}_over_random'])}" for w in others)
            return f"- {g}: one run; draws " + "; ".join(f"{w} {s[f'{w}_draws_per_run'][0]}" for w in ways)

        md += [line(g, s) for g, s in summary.items()]
    return md


SETTINGS = ("pairs", "ways", "steps", "draws", "landmarks", "cut", "min_steps")
"""What two score files must share to be merged."""


def merge(files: list[Path]) -> tuple[dict, dict[str, dict], list[dict]]:
    """Score files written by this script with the same settings, as one: (settings, per-run scores,
    each file's provenance). Runs scored twice, or settings that differ, are an error naming them."""
    settings, per_run, sources = None, {}, []
    for f in files:
        d = json.loads(f.read_text())
        mine = {k: d[k] for k in (*SETTINGS, "pairs_seed", "episodes")}
        if settings is not None and mine != settings:
            diff = [k for k in mine if mine[k] != settings[k]]
            raise SystemExit(f"escape_ways.py: --merge {f} differs from {files[0]} in {', '.join(diff)}")
        settings = mine
        twice = sorted(set(per_run) & set(d["runs"]))
        if twice:
            raise SystemExit(f"escape_ways.py: --merge {f} scores {', '.join(twice)} again")
        per_run.update(d["runs"])
        sources.append({"file": str(f), **{k: d.get(k) for k in ("command", "git_revision")}})
    return settings, per_run, sources


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path,
                    help="run folders with a checkpoint.pt (with --merge: score files of this script)")
    ap.add_argument("--merge", action="store_true",
                    help="summarise the score files given as one (same settings, other runs); score nothing")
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
    if args.merge:
        return write(*merge(args.runs), args)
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
    settings = {**{k: getattr(args, k) for k in SETTINGS}, "pairs_seed": EVAL_SEED + offset, "episodes": n}
    return write(settings, per_run, None, args)


def write(settings: dict, per_run: dict[str, dict], sources: list[dict] | None, args) -> int:
    """The summary of ``per_run`` as a table (printed, ``--md``) and with every score (``--json``);
    ``sources``: the merged files' provenance."""
    ways = settings["ways"]
    summary = summarise(per_run, ways)
    prov = provenance()
    head = (f"Ways out of a stall ({settings['steps']} steps, K = {settings['landmarks']} landmarks, cut "
            f"{settings['cut']:g}, waypoints at least {settings['min_steps']:g} learned steps away; "
            f"{settings['draws']} draws), {settings['pairs']} pairs ({settings['episodes']}, reset seed "
            f"{settings['pairs_seed']}). Made by `{prov['command']}`"
            + ("" if not sources else ", from " + ", ".join(f"`{s['command']}`" for s in sources)) + ".")
    md = markdown(summary, head, ways)
    print("\n".join(md))
    if args.json:
        atomic_write_json(args.json, {**settings, "runs": per_run, "summary": summary,
                                      **({"sources": sources} if sources else {}), **prov})
    if args.md:
        atomic_write_bytes(args.md, ("\n".join(md) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
