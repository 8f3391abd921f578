#!/usr/bin/env python
"""The landmark planner's settings on finished runs: each run folder's checkpoint (agent and replay
buffer) evaluated on its fixed set with the actor alone and through planners of several settings
(landmarks K, the cut in learned steps, replanning every step or SoRB's follow-until-reached), and,
with ``--graph``, how the landmark graph's kept edges compare with the true steps (wormholes: kept
edges whose true distance is over twice the cut; missed: truly short pairs the cut removes).
``--draws N`` repeats every setting with N landmark draws (draw 0 is the one the run's own last
evaluation used, :meth:`Trainer.refresh_planner`), so the spread a draw alone makes is measured.
``--audit`` also says how the failing episodes of the actor and of each setting's draw 0 end
(``coe_mj.experiments.audit_policy.end_rows``: the fraction stalled — pinned — and the true steps
left), from the same episodes.

    .venv/bin/python scripts/planner_settings.py results/planner_large_pilot/runs/ddpg+her \\
        --json results/planner_large_pilot/settings_ddpg+her.json --graph
    .venv/bin/python scripts/planner_settings.py RUN --json OUT.json --settings 100:40:step,50:40:step \\
        --draws 3
    .venv/bin/python scripts/planner_settings.py --table DIR    # DIR/settings_*.json → settings.md/.json

``--table`` groups the runs of ``DIR/settings_*.json`` by variant (their folder names without
``-seedN``) and writes, per variant and setting, the mean success over seeds (each seed the mean over
its draws), the per-seed means, and the mean spread (max − min) the landmark draw alone makes.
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
import torch  # noqa: E402

from agents.planner import LandmarkPlanner, steps_of  # noqa: E402
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.checkpoint import read_config  # noqa: E402
from coe_mj.training.config import TrainConfig  # noqa: E402
from coe_mj.training.trainer import Trainer, fixed_set_metrics, make_planner  # noqa: E402

SETTINGS = [(100, 40.0, "step"), (100, 20.0, "step"), (100, 80.0, "step"), (200, 40.0, "step"),
            (50, 40.0, "step"), (100, 40.0, "reach"), (50, 40.0, "reach"), (100, 80.0, "reach"),
            (100, 20.0, "reach")]


def parse_setting(text: str) -> tuple[int, float, str]:
    """``K:CUT:REPLAN`` (e.g. ``50:40:step``) → (landmarks, max steps, replan)."""
    try:
        k, cut, replan = text.split(":")
        out = int(k), float(cut), replan
    except ValueError:
        raise SystemExit(f"planner_settings.py: --settings takes K:CUT:REPLAN items, got {text!r}") from None
    if out[0] < 2 or not out[1] > 0 or replan not in ("step", "reach"):
        raise SystemExit(f"planner_settings.py: {text!r}: K >= 2, CUT > 0, REPLAN step or reach")
    return out


def graph_truth(tr: Trainer, planner: LandmarkPlanner, cut: float) -> dict:
    k = len(planner.goals)
    i, j = (a.ravel() for a in np.meshgrid(np.arange(k), np.arange(k), indexing="ij"))
    with torch.no_grad():
        learned = steps_of(tr.agent.v_t(planner.states[i], planner.goals[j]), tr.cfg.gamma).numpy()
    s = planner.states.numpy()[i][:, :2]
    true = tr.adapter.true_steps(s, planner.goals.numpy().astype(np.float64)[j]).astype(float)
    off = i != j
    kept, short = off & (learned <= cut), off & (true <= cut)
    return {"cut": cut, "kept_edges": int(kept.sum()), "true_short_pairs": int(short.sum()),
            "wormholes": int((kept & (true > 2 * cut)).sum()),
            "missed_short_fraction": float((short & ~kept).sum() / max(short.sum(), 1)),
            "median_learned_over_true_kept": float(np.median(learned[kept] / np.maximum(true[kept], 1)))}


def _pins(row: dict) -> dict | None:
    """The ``all`` group of a row's ``episode_ends`` (``--audit``): failures, stalled fraction, steps left."""
    if "episode_ends" not in row:
        return None
    (r,) = [x for x in row["episode_ends"] if x["group"] == "all"]
    return {k: r[k] for k in ("failures", "stalled_fraction", "steps_left")}


def table(folder: Path) -> int:
    """``--table``: the settings of every ``settings_*.json`` in ``folder``, per variant."""
    import json

    from coe_mj.artifacts import atomic_write_bytes
    from coe_mj.experiments.planning import settings_markdown
    from coe_mj.experiments.sweep import variant_of

    files = sorted(folder.glob("settings_*.json"))
    if not files:
        raise SystemExit(f"planner_settings.py: no settings_*.json in {str(folder)!r}")
    groups: dict[str, dict] = {}
    for f in files:
        d = json.loads(f.read_text())
        g = groups.setdefault(variant_of(Path(d["run"]).name), {"actor": [], "settings": {}, "runs": []})
        g["runs"].append(Path(d["run"]).name)
        g["actor"].append(d["actor"]["success"])
        g.setdefault("pins", {}).setdefault("actor alone", []).append(_pins(d["actor"]))
        per: dict[str, list[float]] = {}
        for r in d["settings"]:
            key = f"{r['landmarks']}:{r['max_steps']:g}:{r['replan']}"
            per.setdefault(key, []).append(r["success"])
            if "episode_ends" in r:
                g["pins"].setdefault(key, []).append(_pins(r))
        for key, xs in per.items():
            g["settings"].setdefault(key, []).append(xs)
    out = {}
    for v, g in groups.items():
        out[v] = {"runs": g["runs"], "actor": g["actor"], "actor_mean": float(np.mean(g["actor"])),
                  "settings": {}, "pins": g["pins"]}
        for key, per_seed in g["settings"].items():
            means = [float(np.mean(x)) for x in per_seed]
            out[v]["settings"][key] = {"per_seed_draws": per_seed, "per_seed": means,
                                       "mean": float(np.mean(means)),
                                       "draw_spread": float(np.mean([max(x) - min(x) for x in per_seed]))}
    prov = provenance()
    text = settings_markdown(out, prov["command"], len(files))
    atomic_write_json(folder / "settings.json", {"variants": out, "files": len(files), **prov})
    atomic_write_bytes(folder / "settings.md", text.encode())
    print(text)
    return 0


def main() -> int:
    if sys.argv[1:2] == ["--table"]:
        if len(sys.argv) != 3:
            raise SystemExit("planner_settings.py --table DIR")
        return table(Path(sys.argv[2]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--json", type=Path, required=True)
    ap.add_argument("--graph", action="store_true", help="also the graph against the true steps (slow)")
    ap.add_argument("--settings", default=None, metavar="K:CUT:REPLAN,...",
                    help="the settings to run (default: the pilot's nine)")
    ap.add_argument("--draws", type=int, default=1, help="landmark draws per setting (default 1)")
    ap.add_argument("--audit", action="store_true",
                    help="how the failures end (stalled or moving), for the actor and each draw 0")
    args = ap.parse_args()
    settings = SETTINGS if args.settings is None else [parse_setting(x) for x in args.settings.split(",")]
    if args.draws < 1:
        ap.error(f"--draws must be >= 1, got {args.draws}")
    torch.set_num_threads(1)
    cfg = TrainConfig.from_dict(read_config(args.run)).validate()
    tr = Trainer(cfg, args.run)
    tr.restore()
    edges = tr.probe.edges if tr.probe else None
    truth = None

    def evaluate(policy, audit: bool) -> dict:
        """Success and around-the-wall success of ``policy`` on the fixed set; with ``audit``, from
        the audit's own run of the same episodes, with how the failures end."""
        nonlocal truth
        if audit:
            from coe_mj.experiments.audit_policy import end_rows, episode_ends

            ends = episode_ends(tr.adapter, policy, tr.eval_envs, tr.agent.value, cfg.gamma)
            det = ends["detour"]
            return {"success": float(ends["success"].mean()),
                    "detour": float(ends["success"][det].mean()) if det.any() else None,
                    "episode_ends": end_rows(ends, tr.adapter.cell_size)}
        m, truth = fixed_set_metrics(tr.adapter, tr.eval_envs, policy, edges, truth)
        return {"success": m["eval_success_rate"], "detour": m.get("eval_success_detour")}

    t = time.perf_counter()
    actor = evaluate(tr.agent.act, args.audit)
    out = {"run": str(args.run), "env_steps": tr.state.env_steps,
           "actor": {**actor, "seconds": time.perf_counter() - t}, "settings": [], "graph": []}
    print("actor", out["actor"], flush=True)
    for k, cut, replan in settings:
        for draw in range(args.draws):
            p = make_planner(dataclasses.replace(cfg, planner_landmarks=k, planner_max_steps=cut,
                                                 planner_replan=replan), tr.agent)
            tr.refresh_planner(tr.state.env_steps, p, draw)
            t = time.perf_counter()
            m = evaluate(p.policy(tr.agent.act), args.audit and draw == 0)
            row = {"landmarks": k, "max_steps": cut, "replan": replan, "draw": draw, **m,
                   "seconds": time.perf_counter() - t,
                   "planner_seconds_per_step": p.cost()["planner_seconds_per_step"]}
            print(row, flush=True)
            out["settings"].append(row)
            if args.graph and replan == "step" and k == 100 and draw == 0:
                out["graph"].append(graph_truth(tr, p, cut))
                print(out["graph"][-1], flush=True)
    atomic_write_json(args.json, {**out, **provenance()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
