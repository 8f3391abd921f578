"""Agents with the landmark planner (``planner=landmarks``, :mod:`agents.planner`): every evaluation runs
the fixed set with the actor alone and through the planner's waypoints, so each run says, epoch by
epoch, what planning over its own learned distances adds. The same planner on DDPG+HER's critic is
Search on the Replay Buffer (Eysenbach et al. 2019): the comparison is then whether COE's values make
better plans than Bellman's.

    .venv/bin/coe-mj plan --env PointMaze_Large-v3 --seeds 5 --epochs 20 \\
        --set steps_per_epoch=20000 --set updates_per_epoch=5000 --out results/planner_large
    .venv/bin/coe-mj plan --summarise results/planner_large_pilot/runs/* --out results/planner_large_pilot

The runs are the jobs of one sweep in ``OUT`` (:mod:`coe_mj.experiments.sweep`: finished runs are not
run again, interrupted ones resume); ``--summarise RUN…`` only reads finished run folders. Variants are
HER variants (``NAME+her``: ``ddpg+her``, ``coe-ddpg-insample-twin-junction+her``, …). Writes
``OUT/planner.json`` (per run and epoch: the actor's and the planner's success, around the wall, mean
steps of the successes, the evaluation's seconds with and without the planner, the planner's cost per
refresh and per planned step; command, git revision, machine), ``OUT/planner.md`` and
``OUT/planner_curves.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, folder_lock, provenance, short_revision
from coe_mj.experiments.sweep import variant_of
from coe_mj.training.variants import variant

ROW_KEYS = ("env_steps", "eval_success_rate", "eval_planner_success_rate", "eval_success_detour",
            "eval_planner_success_detour", "eval_mean_steps_success", "eval_planner_mean_steps_success",
            "eval_seconds_actor", "eval_seconds_planner", "planner_seconds_per_step",
            "planner_seconds_per_refresh")


def run_summary(run_dir: Path) -> dict[str, Any]:
    """One finished run with the planner: its config's name, seed and its per-epoch rows."""
    from coe_mj.training.checkpoint import read_config, read_metrics

    cfg = read_config(run_dir)
    if not (run_dir / "metrics.jsonl").is_file():
        raise ConfigError(f"{str(run_dir)!r} has no metrics.jsonl: no finished epoch yet")
    rows = read_metrics(run_dir)
    if not rows or "eval_planner_success_rate" not in rows[-1]:
        raise ConfigError(f"{str(run_dir)!r} was not evaluated with the planner (set planner=landmarks)")
    made = json.loads((run_dir / "config.json").read_text())
    return {"run": run_dir.name, "algo": cfg["algo"], "env": cfg["env"], "seed": cfg["seed"],
            "command": made.get("command"), "git_revision": made.get("git_revision"),
            "planner_landmarks": cfg["planner_landmarks"], "planner_max_steps": cfg["planner_max_steps"],
            "planner_collect": cfg["planner_collect"],
            "rows": [{k: r.get(k) for k in ROW_KEYS} for r in rows],
            "wall_seconds": float(sum(r["wall_seconds"] for r in rows))}


def _planned(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows evaluated through the planner too (``planner_eval_every`` thins them)."""
    return [x for x in rows if x.get("eval_planner_success_rate") is not None]


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per run: the final and best evaluation with the actor and with the planner, around the wall,
    and the planner's cost beside the actor's (means over the evaluations that ran both)."""
    def best(rows: list[dict[str, Any]], key: str) -> float | None:
        vals = [x[key] for x in rows if x.get(key) is not None]
        return max(vals) if vals else None

    out = {}
    for r in runs:
        rows, both = r["rows"], _planned(r["rows"])
        last = rows[-1]
        out[r["run"]] = {
            "env_steps": last["env_steps"], "epochs": len(rows), "planned_epochs": len(both),
            "final_actor": last["eval_success_rate"], "final_planner": last["eval_planner_success_rate"],
            "final_actor_detour": last["eval_success_detour"],
            "final_planner_detour": last["eval_planner_success_detour"],
            "best_actor": best(rows, "eval_success_rate"),
            "best_planner": best(rows, "eval_planner_success_rate"),
            "mean_actor": float(np.mean([x["eval_success_rate"] for x in rows])),
            "mean_planner": float(np.mean([x["eval_planner_success_rate"] for x in both])),
            "eval_seconds_actor": float(np.mean([x["eval_seconds_actor"] for x in both])),
            "eval_seconds_planner": float(np.mean([x["eval_seconds_planner"] for x in both])),
            "planner_seconds_per_step": last["planner_seconds_per_step"],
            "planner_seconds_per_refresh": last["planner_seconds_per_refresh"],
        }
    return out


def by_variant(table: dict[str, Any], reps: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Per variant (the runs' folder names without ``-seedN``): the per-seed finals of the actor and of
    the planner and their means; with two or more variants of two or more seeds each, rliable's
    probability of improvement (95% interval) of every ``VARIANT/planner`` and ``VARIANT/actor`` over
    the baseline's (``ddpg+her`` where present, else the first variant) and of each variant's planner
    over its own actor."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for name, t in table.items():
        groups.setdefault(variant_of(name), []).append(t)
    out: dict[str, Any] = {"variants": {}, "baseline": None, "probability_of_improvement": {}}
    for v, ts in groups.items():
        row = {"runs": len(ts)}
        for k in ("final_actor", "final_planner", "final_actor_detour", "final_planner_detour"):
            row[k] = [t[k] for t in ts]
            row[f"mean_{k}"] = float(np.mean([x for x in row[k] if x is not None])) if any(
                x is not None for x in row[k]) else None
        out["variants"][v] = row
    if len(groups) < 2 or min(len(ts) for ts in groups.values()) < 2:
        return out
    from coe_mj.experiments.report import improvement_over

    base = "ddpg+her" if "ddpg+her" in groups else next(iter(groups))
    scores = {f"{v}/{mode}": {"final_success": np.array(out["variants"][v][f"final_{mode}"], dtype=float)}
              for v in groups for mode in ("actor", "planner")}
    better = {"final_success": True}
    poi: dict[str, Any] = {}
    for mode in ("planner", "actor"):
        ref = f"{base}/{mode}"
        same = {k: x for k, x in scores.items() if k.endswith(f"/{mode}")}
        for k, r in improvement_over(ref, same, better, ["final_success"], reps, seed).items():
            poi[f"{k} over {ref}"] = r["final_success"]
    for v in groups:
        pair = {f"{v}/planner": scores[f"{v}/planner"], f"{v}/actor": scores[f"{v}/actor"]}
        for k, r in improvement_over(f"{v}/actor", pair, better, ["final_success"], reps, seed).items():
            poi[f"{k} over {v}/actor"] = r["final_success"]
    out["baseline"], out["probability_of_improvement"] = base, poi
    return out


def _f(x: float | None, digits: int = 2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _trained_by(command: str | None) -> str:
    """A run's recorded command, or where a sweep's job ran on a Ray worker (whose command line is the
    worker's), what names it: the sweep's ``sweep.json``."""
    if command and command.startswith("default_worker.py"):
        return "a job of its folder's sweep (its command: `sweep.json`, or `her.json` for a comparison)"
    return f"`{command or '—'}`"


def _seeds(xs: list[float | None]) -> str:
    """Per-seed numbers for a table cell: ``0.74, 0.58, —`` (no brackets: they would read as a list, or
    beside a mean as an interval)."""
    return ", ".join(_f(x) for x in xs)


def markdown(env: str, runs: list[dict[str, Any]], table: dict[str, Any], command: str,
             variants: dict[str, Any] | None = None) -> str:
    lines = [f"# The landmark planner on {env}", "",
             "Every evaluation runs the fixed set twice: with the actor alone, and with the actor pursuing "
             "the planner's waypoints (landmarks from the replay buffer, learned distances from the agent's "
             "target value, shortest paths by (min,+) squaring). Success on the fixed evaluation set:",
             "", "| run | env steps | actor, final | planner, final | actor around the wall | planner "
             "around the wall | actor, best | planner, best | eval seconds: actor / planner | planner ms "
             "per step |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, t in table.items():
        lines.append(f"| {name} | {t['env_steps']:,} | {_f(t['final_actor'])} | {_f(t['final_planner'])} "
                     f"| {_f(t['final_actor_detour'])} | {_f(t['final_planner_detour'])} "
                     f"| {_f(t['best_actor'])} | {_f(t['best_planner'])} "
                     f"| {t['eval_seconds_actor']:.1f} / {t['eval_seconds_planner']:.1f} "
                     f"| {1e3 * t['planner_seconds_per_step']:.3f} |")
    if variants and any(v["runs"] > 1 for v in variants["variants"].values()):
        lines += ["", "Per variant, final evaluation (the mean, then each seed):", "",
                  "| variant | runs | actor, final | planner, final | actor around the wall | planner around "
                  "the wall |", "| --- | ---: | --- | --- | ---: | ---: |"]
        for name, v in variants["variants"].items():
            lines.append(f"| {name} | {v['runs']} | {_f(v['mean_final_actor'])} ({_seeds(v['final_actor'])}) "
                         f"| {_f(v['mean_final_planner'])} ({_seeds(v['final_planner'])}) "
                         f"| {_f(v['mean_final_actor_detour'])} | {_f(v['mean_final_planner_detour'])} |")
        if variants["probability_of_improvement"]:
            lines += ["", "Probability of improvement in final success (rliable, 95% stratified bootstrap "
                      "interval; an interval that includes 0.5 is no evidence either way):", "",
                      "| comparison | P(improvement) [95% CI] |", "| --- | ---: |"]
            lines += [f"| {k} | {p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}] |"
                      for k, p in variants["probability_of_improvement"].items()]
    lines += ["", "Per evaluation (actor → planner, where planned):", ""]
    for r in runs:
        seq = ", ".join(f"{x['env_steps'] // 1000}k {_f(x['eval_success_rate'])}→"
                        f"{_f(x['eval_planner_success_rate'])}" for x in _planned(r["rows"]))
        lines.append(f"- {r['run']}: {seq}")
    lines += ["", "The runs were trained by:", ""]
    by: dict[tuple[str, str], list[str]] = {}  # one line per command and revision, naming its runs
    for r in runs:
        key = (_trained_by(r.get("command")), short_revision(r.get("git_revision")))
        by.setdefault(key, []).append(r["run"])
    lines += [f"- {', '.join(names)}: {cmd} at {rev}" for (cmd, rev), names in by.items()]
    lines += ["", f"Made by `{command}`.", ""]
    return "\n".join(lines)


def settings_markdown(variants: dict[str, Any], command: str, files: int) -> str:
    """``scripts/planner_settings.py --table``'s page, from its ``settings.json``: per variant the actor
    and each setting (mean over seeds, each seed the mean over its landmark draws, the draw's spread)
    and, where ``--audit`` ran, how the failures end."""
    lines = ["# Planner settings on the final checkpoints", "",
             "Success on the fixed evaluation set; a setting is `landmarks:cut:replan`; each seed's number "
             "is the mean over its landmark draws; spread: the mean over seeds of (best − worst draw).", "",
             "| variant | setting | seeds | mean | per seed | draws | draw spread |",
             "| --- | --- | ---: | ---: | --- | ---: | ---: |"]
    for v, g in variants.items():
        lines.append(f"| {v} | actor alone | {len(g['actor'])} | {g['actor_mean']:.2f} "
                     f"| {_seeds(g['actor'])} | — | — |")
        for key, t in g["settings"].items():
            lines.append(f"| {v} | {key} | {len(t['per_seed'])} | {t['mean']:.2f} | {_seeds(t['per_seed'])} "
                         f"| {len(t['per_seed_draws'][0])} | {t['draw_spread']:.2f} |")
    pins = [(v, key, [x for x in xs if x is not None]) for v, g in variants.items()
            for key, xs in g.get("pins", {}).items()]
    if any(xs for _, _, xs in pins):
        lines += ["", "How the failures end (`--audit`: the actor's episodes and each setting's draw 0; "
                  "failures out of the fixed set's pairs, and the fraction of them stalled — the ball moved "
                  "under 0.1 cell over its last 50 steps: a pin), mean over seeds:", "",
                  "| variant | policy | failures | stalled fraction | true steps left |",
                  "| --- | --- | ---: | ---: | ---: |"]
        for v, key, xs in pins:
            if xs:
                mean = {k: np.mean([x[k] for x in xs if x[k] is not None] or [np.nan]) for k in xs[0]}
                lines.append(f"| {v} | {key} | {mean['failures']:.1f} | {mean['stalled_fraction']:.2f} "
                             f"| {mean['steps_left']:.0f} |")
    lines += ["", f"Made by `{command}` from {files} files.", ""]
    return "\n".join(lines)


def plot(env: str, runs: list[dict[str, Any]], path: Path) -> None:
    from coe_mj.training.plots import pyplot, save_png

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for i, r in enumerate(runs):
        x = [row["env_steps"] for row in r["rows"]]
        color = f"C{i}"
        ax.plot(x, [row["eval_success_rate"] for row in r["rows"]], color=color, label=f"{r['run']}: actor")
        both = _planned(r["rows"])
        ax.plot([row["env_steps"] for row in both], [row["eval_planner_success_rate"] for row in both],
                color=color, ls="--", marker=".", label=f"{r['run']}: planner")
    ax.set_xlabel("env steps")
    ax.set_ylabel("success on the fixed evaluation set")
    ax.set_ylim(0, 1.02)
    ax.set_title(f"{env}: the actor alone and through the landmark planner")
    ax.legend(fontsize=7)
    save_png(fig, path)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj plan``."""
    ap.add_argument("--env", default="PointMaze_Large-v3")
    ap.add_argument("--preset", default="fast", choices=("smoke", "fast", "paper"))
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--variants", default="ddpg+her,coe-ddpg-insample-twin-junction+her",
                    help="comma-separated HER variants, NAME+her")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="config override for every run (planner=landmarks is always set)")
    ap.add_argument("--max-parallel", type=int, default=None, help="jobs at once (default: one per CPU)")
    ap.add_argument("--summarise", nargs="+", type=Path, metavar="RUN",
                    help="run nothing: summarise these finished run folders (trained with the planner)")
    ap.add_argument("--out", type=Path, default=Path("results/planner"))


def train_all(args: argparse.Namespace, names: list[str]) -> list[Path]:
    from coe_mj.experiments.sweep import Grid, Variant, run_sweep

    variants = []
    for name in names:
        if not name.endswith("+her"):
            raise ConfigError(f"--variants takes HER variants NAME+her, got {name!r}")
        algo, sets = variant(name.removesuffix("+her"), "--variants")
        variants.append(Variant(name, algo, [*sets, "her=future"]))
    grid = Grid(envs=[args.env], variants=variants, seeds=list(range(args.first_seed,
                                                                      args.first_seed + args.seeds)),
                preset=args.preset, epochs=args.epochs, overrides=["planner=landmarks", *args.set])
    states = run_sweep(grid, args.out, max_parallel=args.max_parallel, progress=sys.stderr.isatty())
    failed = {k: v["error"] for k, v in states.items() if v["state"] != "done"}
    if failed:
        raise RuntimeError(f"jobs failed: {failed}")
    env = args.env.split("/")[-1]
    return [args.out / "runs" / env / f"{v.name}-seed{s}" for v in variants for s in grid.seeds]


def run(args: argparse.Namespace) -> int:
    """``coe-mj plan``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    if args.seeds < 1 or args.epochs < 1:
        raise ConfigError(f"--seeds and --epochs must be >= 1, got {args.seeds} and {args.epochs}")
    prov = provenance()
    with folder_lock(args.out, "coe-mj plan"):
        run_dirs = list(args.summarise) if args.summarise else train_all(args, names)
        runs = [run_summary(p) for p in run_dirs]
        envs = sorted({r["env"] for r in runs})
        if len(envs) != 1:
            raise ConfigError(f"the runs are on {len(envs)} envs ({', '.join(envs)}); summarise one env at a "
                              f"time")
        table = summarise(runs)
        variants = by_variant(table)
        atomic_write_json(args.out / "planner.json", {"env": envs[0], "runs": runs, "summary": table,
                                                      "by_variant": variants, **prov})
        text = markdown(envs[0], runs, table, prov["command"], variants)
        atomic_write_bytes(args.out / "planner.md", text.encode())
        plot(envs[0], runs, args.out / "planner_curves.png")
        print(text)
    return 0
