"""Where an in-sample COE critic's over-estimation comes from, read off its own targets.

For a finished run (any agent; the in-sample part for ``subgoals=in-sample`` runs such as
``coe-ddpg-insample+her``, the Bellman part for every run, DDPG+HER's as the reference), this restores
the run's checkpoint (networks and replay buffer), draws training batches as the run did, and for every
row that has an in-sample subgoal ``m`` (the achieved goal of ``s'_k``, ``k`` between the transition and its
relabelled goal) compares, in steps (``log_γ``), against the ground truth of ``envs.distances`` (a lower
bound on steps, so a value above ``γ^bound`` is impossible):

* the Bellman target ``γ·V_t(s', g)`` against ``γ^(1 + d(s', g))``;
* the first factor ``Q_t(s, a, m)`` against ``γ^(1 + d(s', m))`` and the second ``V_t(s'_k, g)`` against
  ``γ^d(s'_k, g)``;
* the composed value ``Q_t(s, a, m)·V_t(s'_k, g)`` and the target ``max(Bellman, composed)`` against the
  Bellman bound.

The true distance is to a *region*, within the success radius ``r`` of a goal, so its triangle
inequality has a gap: the first leg ends anywhere within ``r`` of ``m``, the second starts at ``s'_k``
itself, and the composition joins them for free — up to ``r`` over the most a step covers, per
junction (in PointMaze ``0.45 / 0.074 ≈ 6`` steps; on the numpy grid under half a step). The audit
measures that gap on the ground truth itself: ``truth_junction_gap`` is ``d(s', g) − d(s', m) −
d(s'_k, g)`` per row (positive: composing the true values already claims the goal nearer than it can
be). Beyond that, a composed value is impossible only when one of its factors is, and the max with
Bellman can only raise the target. The audit says how often the composition wins the max, how often
the value it brings is impossible where the Bellman target was not, and which factor carries the
excess.

    .venv/bin/coe-mj audit composition \\
        results/her_umaze_insample/runs/{ddpg+her,coe-ddpg-insample+her}-seed{0,1,2,3,4} \\
        --batches 20 --json results/her_umaze_insample/composition_audit.json
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.targets import bellman_target, composed_value
from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_json, provenance
from coe_mj.training.checkpoint import read_config
from coe_mj.training.config import TrainConfig
from coe_mj.training.trainer import Trainer
from coe_mj.training.values import learned_steps


def summary(learned: np.ndarray, bound: np.ndarray) -> dict[str, float]:
    """Mean signed error in steps (learned − bound: negative = over-estimated) and the fraction over the
    bound (a value no policy reaches)."""
    return {"mean_error_steps": float(np.mean(learned - bound)),
            "over_bound_fraction": float(np.mean(learned < bound - 1e-6))}


def share(flags: np.ndarray, rows: np.ndarray) -> float | None:
    """The fraction of ``rows`` with ``flags`` (None when there are no rows)."""
    return float(flags[rows].mean()) if rows.any() else None


def audit(run_dir: Path, batches: int, seed: int) -> dict[str, Any]:
    cfg = TrainConfig.from_dict(read_config(run_dir))
    tr = Trainer(cfg, run_dir)
    tr.restore()
    tr.rng = np.random.default_rng(seed)
    agent, a, gamma = tr.agent, tr.adapter, cfg.gamma
    cols: dict[str, list[np.ndarray]] = {}
    every: list[np.ndarray] = []
    for _ in range(batches):
        b = tr.sample()
        with torch.no_grad():
            bell = bellman_target(b["terminal"], agent.v_t(b["next_state"], b["goal"]), gamma)
        live = (~b["terminal"]).numpy()
        every.append(learned_steps(bell.numpy()[live], gamma)
                     - (1.0 + a.true_steps(b["next_achieved"].numpy()[live], b["goal"].numpy()[live])))
        if "subgoal" not in b:
            continue
        with torch.no_grad():
            to_m, from_m, _ = agent.factors(b["state"], b["action"], b["subgoal"], b["goal"],
                                            b["subgoal_state"], b.get("subgoal_action"))
            composed = composed_value(to_m, from_m, agent.join)
        keep = (b["has_subgoal"] & ~b["terminal"]).numpy()
        # "composed": the agent's own composed target value (junction cost included)
        np_ = {k: v.numpy()[keep] for k, v in {"bell": bell, "to_m": to_m, "from_m": from_m,
                                                "composed": composed}.items()}
        nxt, goal, m = (b[k].numpy()[keep] for k in ("next_achieved", "goal", "subgoal"))
        k_pos = a.state_to_goal(b["subgoal_state"].numpy()[keep])
        parts = {
            "bellman": learned_steps(np_["bell"], gamma), "first": learned_steps(np_["to_m"], gamma),
            "second": learned_steps(np_["from_m"], gamma),
            "composed": learned_steps(np_["composed"], gamma),
            "target": learned_steps(np.maximum(np_["bell"], np_["composed"]), gamma),
            "bound_target": 1.0 + a.true_steps(nxt, goal), "bound_first": 1.0 + a.true_steps(nxt, m),
            "bound_second": a.true_steps(k_pos, goal).astype(float),
        }
        for k, v in parts.items():
            cols.setdefault(k, []).append(np.asarray(v, dtype=np.float64))
    err = np.concatenate(every)
    out: dict[str, Any] = {"run": str(run_dir), "env": cfg.env, "algo": cfg.algo, "seed": cfg.seed,
                           "subgoals": cfg.coe.subgoals, "epoch": tr.state.epoch,
                           "bellman_target_all_rows": {"rows": int(len(err)),
                                                       "mean_error_steps": float(err.mean()),
                                                       "over_bound_fraction": float(np.mean(err < -1e-6))}}
    if not cols:
        return out
    c = {k: np.concatenate(v) for k, v in cols.items()}
    wins = c["composed"] < c["bellman"] - 1e-6  # the composition raises the target
    bell_ok = c["bellman"] >= c["bound_target"] - 1e-6
    impossible = c["composed"] < c["bound_target"] - 1e-6
    new_impossible = wins & bell_ok & impossible
    first_over = c["first"] < c["bound_first"] - 1e-6
    second_over = c["second"] < c["bound_second"] - 1e-6
    return {
        **out, "rows": int(len(wins)),
        "bellman_target": summary(c["bellman"], c["bound_target"]),
        "composed": summary(c["composed"], c["bound_target"]),
        "target": summary(c["target"], c["bound_target"]),
        "first_factor": summary(c["first"], c["bound_first"]),
        "second_factor": summary(c["second"], c["bound_second"]),
        "composition_wins_fraction": float(wins.mean()),
        "composition_makes_impossible_fraction": float(new_impossible.mean()),
        "of_those_first_factor_over": share(first_over, new_impossible),
        "of_those_second_factor_over": share(second_over, new_impossible),
        "mean_gain_steps_where_composition_wins": float(np.mean(c["bellman"][wins] - c["composed"][wins]))
        if wins.any() else None,
        "truth_junction_gap": junction_gap(c["bound_target"] - c["bound_first"] - c["bound_second"]),
    }


def junction_gap(gap: np.ndarray) -> dict[str, float]:
    """The ground truth's own composition gap ``d(s', g) − d(s', m) − d(s'_k, g)`` (steps): the fraction
    of rows where it is positive, its mean there, and its largest value."""
    pos = gap > 0
    return {"positive_fraction": float(pos.mean()), "mean_steps_where_positive": float(gap[pos].mean())
            if pos.any() else 0.0, "max_steps": float(gap.max())}


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj audit composition``."""
    ap.add_argument("runs", nargs="+", type=Path, help="run folders of subgoals=in-sample runs")
    ap.add_argument("--batches", type=int, default=20, help="training batches drawn per run (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the batch sampling (default 0)")
    ap.add_argument("--json", type=Path, default=None, help="write the rows and provenance here")


def run(args: argparse.Namespace) -> int:
    """``coe-mj audit composition``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    if args.batches < 1:
        raise ConfigError(f"--batches must be >= 1, got {args.batches}")
    torch.set_num_threads(1)
    rows = [audit(r, args.batches, args.seed) for r in args.runs]
    for r in rows:
        e = r["bellman_target_all_rows"]
        print(f"{r['run']} (epoch {r['epoch']}): Bellman target on every non-terminal row ({e['rows']}): "
              f"mean error {e['mean_error_steps']:+.2f} steps, over the bound {e['over_bound_fraction']:.2f}")
        if "rows" not in r:
            continue
        print(f"  {r['rows']} rows with an in-sample subgoal:")
        for k in ("bellman_target", "first_factor", "second_factor", "composed", "target"):
            print(f"  {k:<15} mean error {r[k]['mean_error_steps']:+7.2f} steps, "
                  f"over the bound {r[k]['over_bound_fraction']:.2f}")
        print(f"  the composition wins the max on {r['composition_wins_fraction']:.2f} of rows "
              f"(by {r['mean_gain_steps_where_composition_wins'] or 0:.2f} steps on average); it makes an "
              f"impossible target where Bellman's was possible on "
              f"{r['composition_makes_impossible_fraction']:.2f}; "
              f"of those, first factor over its bound {r['of_those_first_factor_over']}, "
              f"second {r['of_those_second_factor_over']}")
        j = r["truth_junction_gap"]
        print(f"  the true distances composed: nearer than the truth on {j['positive_fraction']:.2f} of rows "
              f"(by {j['mean_steps_where_positive']:.2f} steps there, at most {j['max_steps']:.0f})")
    if args.json:
        atomic_write_json(args.json, {"rows": rows, **provenance()})
        print(f"wrote {args.json}")
    return 0

