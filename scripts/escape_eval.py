#!/usr/bin/env python
"""Stall escapes at act time, on finished runs: each run's final actor scored as it is and with escapes
(:func:`coe_mj.training.stall.escaping_policy`: where the ball has moved under ``--distance`` cells
over ``--window`` steps, ``--steps`` random actions, one heading held), on the fixed evaluation set and
on a held-out set of start-goal pairs; the straight push beside them on both. Escapes change no
training: this measures the same checkpoints with a different act-time policy.

    .venv/bin/python scripts/escape_eval.py results/her_large_replay/runs/*-seed? \\
        --json results/her_large_replay/escape_eval.json --md results/her_large_replay/escape_eval.md

Runs group by ``FOLDER/VARIANT``. An escape draws its heading at random, so each run is scored with
``--draws`` escape seeds (0, 1, ...) and its score is their mean. Per group: the mean over runs, with
and without; rliable's probability that a run with escapes scores above a run without (each run against
the group's runs without, the usual unpaired estimate), with its 95% interval; and, per pair of groups
of one folder, the same between the groups with escapes.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from functools import cache
from itertools import combinations
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, provenance  # noqa: E402
from coe_mj.experiments.report import probability_of_improvement  # noqa: E402
from coe_mj.experiments.sweep import folder_variant  # noqa: E402
from coe_mj.training.checkpoint import read_config  # noqa: E402

HELD_OUT_OFFSET = 100_000
"""The held-out set's reset seed is the fixed set's plus this (pairs no committed number was made on)."""


def score(env: str, policy: str, args, pairs_seed: int, episodes: int | None) -> dict:
    """``policy``'s success without escapes and with each of ``args.draws`` escape seeds, with the
    straight push's on the same pairs (:func:`straight`)."""
    from coe_mj.experiments.evaluate import evaluate_policy

    plain = evaluate_policy(env, policy, episodes, pairs_seed=pairs_seed, straight_push=False)
    draws = [evaluate_policy(env, policy, episodes, seed=d, escape_steps=args.steps, pairs_seed=pairs_seed,
                             straight_push=False) for d in range(args.draws)]
    n = plain["episodes"]
    return {"without": plain["eval_success_rate"], "with": [d["eval_success_rate"] for d in draws],
            "with_mean": float(np.mean([d["eval_success_rate"] for d in draws])),
            "detour_without": plain.get("eval_success_detour"),
            "detour_with_mean": float(np.mean([d["eval_success_detour"] for d in draws]))
            if "eval_success_detour" in plain else None,
            "straight_without": straight(env, n, pairs_seed, 0, 0),
            "straight_with": [straight(env, n, pairs_seed, args.steps, d) for d in range(args.draws)]}


@cache
def straight(env: str, episodes: int, pairs_seed: int, escape_steps: int, draw: int) -> float:
    """The straight push's success on a pair set, with escapes of ``escape_steps`` (0: none) drawn
    from ``draw``: the same for every run of ``env``, so scored once."""
    from coe_mj.experiments.evaluate import evaluate_policy

    return evaluate_policy(env, "straight", episodes, seed=draw, escape_steps=escape_steps,
                           pairs_seed=pairs_seed)["eval_success_rate"]


def summarise(per_run: dict[str, dict], key: str) -> dict:
    groups: dict[str, list[dict]] = {}
    for run, r in per_run.items():
        groups.setdefault(folder_variant(Path(run)), []).append(r[key])
    out = {}
    for g, rs in groups.items():
        without = np.array([r["without"] for r in rs])
        with_ = np.array([r["with_mean"] for r in rs])
        out[g] = {"runs": len(rs), "without_mean": float(without.mean()), "with_mean": float(with_.mean()),
                  "without_per_run": without.tolist(), "with_per_run": with_.tolist(),
                  "with_over_without": probability_of_improvement(with_, without)}
    for a, b in combinations(list(out), 2):
        if a.split("/")[0] == b.split("/")[0]:  # the higher mean first
            a, b = (a, b) if out[a]["with_mean"] >= out[b]["with_mean"] else (b, a)
            x, y = np.array(out[a]["with_per_run"]), np.array(out[b]["with_per_run"])
            out[a].setdefault("with_over", {})[b] = probability_of_improvement(x, y)
    return out


def table(summary: dict, title: str) -> list[str]:
    def ci(p):
        return f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"

    rows = [f"**{title}**", "", "| runs | n | without | with escapes | P(with > without) |",
            "| --- | ---: | ---: | ---: | ---: |"]
    for g, s in summary.items():
        per = ", ".join(f"{x:.2f}" for x in s["with_per_run"])
        rows.append(f"| {g} | {s['runs']} | {s['without_mean']:.2f} | {s['with_mean']:.2f} [{per}] | "
                    f"{ci(s['with_over_without'])} |")
    pairs = [(a, b, p) for a, s in summary.items() for b, p in s.get("with_over", {}).items()]
    if pairs:
        rows += ["", "Between the groups of a folder, both with escapes: " +
                 "; ".join(f"P({a} > {b.split('/')[1]}) = {ci(p)}" for a, b, p in pairs)]
    return rows + [""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with a checkpoint.pt")
    ap.add_argument("--steps", type=int, default=40, help="escape actions per stall (training's 40)")
    ap.add_argument("--draws", type=int, default=3, help="escape seeds per run and pair set")
    ap.add_argument("--held-out", type=int, default=100, help="episodes of the held-out set (0: none)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--md", type=Path, default=None)
    ap.add_argument("--summarise-only", action="store_true",
                    help="re-write the summary and --md from the runs' scores already in --json")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.draws < 1 or args.held_out < 0:
        raise SystemExit(f"escape_eval.py: --steps and --draws must be >= 1 and --held-out >= 0, got "
                         f"{args.steps}, {args.draws}, {args.held_out}")
    from coe_mj.training.trainer import EVAL_SEED

    per_run: dict[str, dict] = {}
    done: dict = {}
    if args.summarise_only:
        if args.json is None or not args.json.is_file():
            raise SystemExit(f"escape_eval.py: --summarise-only reads --json, not a file: {args.json}")
        done = json.loads(args.json.read_text())
        per_run = {str(run): done["runs"][str(run)] for run in args.runs}
        args.steps, args.draws, args.held_out = done["steps"], done["draws"], done["held_out_episodes"]
    for run in [] if args.summarise_only else args.runs:
        env = read_config(run)["env"]
        r = {"env": env, "fixed": score(env, str(run), args, EVAL_SEED, None)}
        if args.held_out:
            r["held_out"] = score(env, str(run), args, EVAL_SEED + HELD_OUT_OFFSET, args.held_out)
        per_run[str(run)] = r
        print(run, {k: (v["without"], v["with_mean"]) for k, v in r.items() if k != "env"}, flush=True)
    sets = ["fixed"] + (["held_out"] if args.held_out else [])
    made_by = done.get("scores_made_by", done["command"]) if args.summarise_only else provenance()["command"]
    out = {"scores_made_by": made_by, "steps": args.steps, "draws": args.draws,
           "held_out_episodes": args.held_out, "held_out_seed": EVAL_SEED + HELD_OUT_OFFSET, "runs": per_run,
           "summary": {k: summarise(per_run, k) for k in sets}}
    md = [f"Stall escapes at act time ({args.steps} random actions, one heading held, after 50 steps "
          f"within a tenth of a cell; {args.draws} escape seeds per run), on the final checkpoints. "
          f"Scores made by `{made_by}`.", ""]
    md += table(out["summary"]["fixed"], "The fixed evaluation set")
    if args.held_out:
        md += table(out["summary"]["held_out"], f"A held-out set of {args.held_out} pairs (reset seed "
                                                f"{EVAL_SEED + HELD_OUT_OFFSET})")
    straight = {}
    for r in per_run.values():
        for k in sets:
            with_ = float(np.mean(r[k]["straight_with"]))
            straight.setdefault((r["env"], k.replace("_", "-")), (r[k]["straight_without"], with_))
    md += ["The straight push on the same pairs, without / with escapes: " +
           "; ".join(f"{env} {k}: {a:.2f} / {b:.2f}" for (env, k), (a, b) in straight.items())]
    print("\n".join(md))
    if args.json:
        atomic_write_json(args.json, {**out, **provenance()})
    if args.md:
        atomic_write_bytes(args.md, ("\n".join(md) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
