"""Reproduce Table 2 and Figure 1 of the paper: epochs until every episode of an epoch succeeds, for
DDPG and COE-DDPG over N seeds.

    .venv/bin/coe-mj table2 --seeds 8 --preset fast --out results/table2_fast
    .venv/bin/coe-mj table2 --seeds 2 --preset smoke --max-epochs 3 --out runs/t2_smoke

Each run stops at its first solved epoch (``stop_when_solved``) or after ``--max-epochs``; an unsolved
run counts as ``max_epochs + 1`` in the statistics (censored) and is reported as unsolved. The runs
are the jobs of one sweep in ``OUT`` (:mod:`coe_mj.experiments.sweep`, on Ray: one job per CPU,
``--max-parallel``
to cap): finished runs are not run again and interrupted ones resume from their checkpoints, so an
interrupted reproduction continues where it stopped.
Writes ``OUT/NAME.json`` (per-seed raw numbers, summary, p-values, command, git revision, machine),
``OUT/NAME.md`` and ``OUT/NAME_figure1.png`` (``--name``, default ``table2``); each run's own folder
is ``OUT/runs/ENV/VARIANT-seedS``; ``OUT/sweep.json`` is the sweep's manifest.

Variants (``--variants``, :mod:`coe_mj.training.variants`): ``ddpg``, ``coe-ddpg`` (the paper's form),
``coe-ddpg-consistent`` (``generator_objective=consistent``), ``coe-ddpg-insample`` (needs
``--set her=future``), and on a ``…Discrete-v0`` env the same for ``dqn``. Each COE variant is compared
with its Bellman counterpart.

    .venv/bin/coe-mj table2 --env coe_mj/ContinuousGridDiscrete-v0 --seeds 5 \\
        --variants dqn,coe-dqn --name table2_dqn --out results/table2_dqn_fast
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, folder_lock, provenance
from coe_mj.experiments.plots import plot_solved_histogram
from coe_mj.experiments.sweep import (
    MANIFEST,
    Grid,
    Variant,
    check_folder,
    job_done,
    plan,
    run_sweep,
    sweep_seconds,
)
from coe_mj.training.checkpoint import read_metrics
from coe_mj.training.variants import VARIANTS, variant

BASELINES = ("ddpg", "dqn")  # the Bellman counterpart each COE variant is compared with


def run_all(args: argparse.Namespace) -> dict[str, list[dict[str, Any]]]:
    """Every (variant, seed) as a job of one sweep in ``OUT`` (:mod:`coe_mj.experiments.sweep`: on the local
    Ray,
    one job per CPU unless ``--max-parallel``; finished jobs are skipped, unfinished ones resume)."""
    grid = Grid(envs=[args.env], variants=[Variant(v, *variant(v)) for v in args.variants],
                seeds=list(range(args.first_seed, args.first_seed + args.seeds)), preset=args.preset,
                epochs=args.max_epochs, overrides=["stop_when_solved=true", *args.set])
    if args.summarise_only:
        if not (args.out / MANIFEST).is_file():
            raise ConfigError(f"--summarise-only: {str(args.out)!r} holds no sweep ({MANIFEST})")
        check_folder(args.out, grid.to_dict(), adopt=False)
        # the seeds whose runs are finished for every variant: a partial table compares like with like
        jobs = {j.id: j for j in plan(grid, args.out)}
        seeds = [seed for seed in grid.seeds
                 if all(job_done(jobs[f"{args.env.split('/')[-1]}/{v}-seed{seed}"]) for v in args.variants)]
        if not seeds:
            raise ConfigError(f"--summarise-only: no seed of {str(args.out)!r} is finished for every variant")
    else:
        states = run_sweep(grid, args.out, max_parallel=args.max_parallel, progress=sys.stderr.isatty())
        failed = {k: v["error"] for k, v in states.items() if v["state"] != "done"}
        if failed:
            raise RuntimeError(f"jobs failed: {failed}")
        seeds = grid.seeds
    results: dict[str, list[dict[str, Any]]] = {v: [] for v in args.variants}
    for seed in seeds:
        for name in args.variants:
            run_dir = args.out / "runs" / args.env.split("/")[-1] / f"{name}-seed{seed}"
            summary_file = run_dir / "summary.json"
            s = json.loads(summary_file.read_text())
            rows = read_metrics(run_dir)
            made_at = json.loads((run_dir / "config.json").read_text()).get("git_revision")
            results[name].append({"seed": seed, "solved_epoch": s["solved_epoch"],
                                  "epochs_run": s["epochs_run"], "env_steps": s["env_steps"],
                                  "updates": s["updates"], "wall_seconds": s["wall_seconds"],
                                  "final_success_rate": s["final_success_rate"],
                                  "best_success_rate": max(r["success_rate"] for r in rows),
                                  "final_eval_success_rate": s["final_eval_success_rate"],
                                  "epochs_to_eval_90": next((r["epoch"] for r in rows
                                                             if r["eval_success_rate"] >= 0.9), None),
                                  "run_git_revision": made_at})
            print(f"{name:<20} seed {seed}: solved epoch {s['solved_epoch']} "
                  f"({s['wall_seconds']:.0f} s)", flush=True)
    return results


def summarise(results: dict[str, list[dict[str, Any]]], max_epochs: int) -> dict[str, Any]:
    from scipy.stats import mannwhitneyu

    censored = {v: np.array([r["solved_epoch"] or max_epochs + 1 for r in rows], dtype=float)
                for v, rows in results.items()}
    table = {v: {"mean": float(x.mean()), "min": float(x.min()), "max": float(x.max()),
                 "solved_runs": int(sum(r["solved_epoch"] is not None for r in results[v])),
                 "runs": len(x),
                 "mean_final_success": float(np.mean([r["final_success_rate"] for r in results[v]])),
                 "mean_best_success": float(np.mean([r["best_success_rate"] for r in results[v]]))}
             for v, x in censored.items()}
    out: dict[str, Any] = {"table": table, "unsolved_counted_as": max_epochs + 1, "comparisons": {}}
    for v in censored:
        base_name = next((b for b in BASELINES if b in censored and v.startswith("coe-" + b)), None)
        if base_name is None:
            continue
        base = table[base_name]
        gain = {k: (base[k] - table[v][k]) / base[k] for k in ("mean", "min", "max")}
        p = mannwhitneyu(censored[v], censored[base_name], alternative="less").pvalue
        out["comparisons"][v] = {"baseline": base_name, "relative_gain": gain,
                                 "mann_whitney_u_one_sided_p": float(p)}
    return out


def timing(out: Path, results: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """The sweep's wall time (summed over its invocations, from its manifest) beside the sum of the jobs'
    own wall times: what the same jobs take one after another in one process, give or take what the
    neighbouring jobs cost each other (each job ran on its own core)."""
    manifest = json.loads((out / MANIFEST).read_text())
    jobs = float(sum(r["wall_seconds"] for rows in results.values() for r in rows))
    wall = sweep_seconds(manifest.get("sessions", []))
    return {"sweep_wall_seconds": wall, "sweep_invocations": len(manifest.get("sessions", [])),
            "job_seconds_total": jobs, "speedup_over_one_after_another": jobs / wall if wall else None}


def markdown(summary: dict[str, Any], command: str) -> str:
    lines = ["| | Mean | Min | Max | solved runs | last-epoch success | best-epoch success |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for v, t in summary["table"].items():
        final, best = (f"{t[k]:.3f}" if k in t else "—" for k in ("mean_final_success", "mean_best_success"))
        lines.append(f"| {v} | {t['mean']:.3f} | {t['min']:g} | {t['max']:g} | "
                     f"{t['solved_runs']}/{t['runs']} | {final} | {best} |")
    for v, c in summary["comparisons"].items():
        g = c["relative_gain"]
        lines.append(f"| relative gain of {v} over {c.get('baseline', 'ddpg')} | {100 * g['mean']:.1f}% | "
                     f"{100 * g['min']:.1f}% | {100 * g['max']:.1f}% | "
                     f"p = {c['mann_whitney_u_one_sided_p']:.3g} | | |")
    lines += ["", "Success columns: the epoch's own episodes, mean over seeds (a run stops at its "
              "first solved epoch).",
              f"Unsolved runs count as {summary['unsolved_counted_as']} epochs. p: one-sided "
              f"Mann-Whitney U (the COE variant needs fewer epochs than its Bellman counterpart).", "",
              f"Made by `{command}`."]
    if not summary.get("complete", True):
        lines += ["", f"**Partial**: the seeds finished for every variant so far, {summary['seeds_done']} "
                      f"of {summary['seeds_asked']}; the sweep resumes with the same command."]
    t = summary.get("timing")
    if t and t["sweep_wall_seconds"]:
        lines += ["", f"Sweep wall time {t['sweep_wall_seconds'] / 60:.1f} min over "
                      f"{t['sweep_invocations']} invocation(s); the same jobs' own wall times add up to "
                      f"{t['job_seconds_total'] / 60:.1f} min (one after another), "
                      f"{t['speedup_over_one_after_another']:.2f}x."]
    return "\n".join(lines) + "\n"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj table2``."""
    ap.add_argument("--env", default="coe_mj/ContinuousGrid-v0")
    ap.add_argument("--preset", default="fast", choices=("smoke", "fast", "paper"))
    ap.add_argument("--seeds", type=int, default=8, help="seeds per variant (the paper: 32)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--max-epochs", type=int, default=30, help="give up on a run after this many epochs")
    ap.add_argument("--variants", default="ddpg,coe-ddpg",
                    help=f"comma-separated from {', '.join(VARIANTS)}, or a user agent package.module:Class")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="config override for every run")
    ap.add_argument("--out", type=Path, default=Path("results/table2_fast"))
    ap.add_argument("--name", default="table2", help="stem of the output files (default table2)")
    ap.add_argument("--max-parallel", type=int, default=None,
                    help="jobs at once on the local Ray (default: one per CPU)")
    ap.add_argument("--report-reps", type=int, default=2000, help="bootstrap draws of the rliable summary")
    ap.add_argument("--summarise-only", action="store_true",
                    help="run nothing: write the summary of the seeds the sweep in OUT has finished for "
                         "every variant (marked partial when some are missing)")


def run(args: argparse.Namespace) -> int:
    """``coe-mj table2``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    args.variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    for v in args.variants:
        variant(v, "--variants")  # an unknown name: one line
    if args.seeds < 1 or args.max_epochs < 1:
        raise ConfigError(f"--seeds and --max-epochs must be >= 1, got {args.seeds} and {args.max_epochs}")
    prov = provenance()  # at the start: the code that runs is the code loaded now
    with folder_lock(args.out, "coe-mj table2"):  # one writer per output folder
        results = run_all(args)
        summary = summarise(results, args.max_epochs)
        seeds_done = len(next(iter(results.values())))
        summary.update(seeds_asked=args.seeds, seeds_done=seeds_done, complete=seeds_done == args.seeds,
                       timing=timing(args.out, results))
        atomic_write_json(args.out / f"{args.name}.json", {
            "env": args.env, "preset": args.preset, "max_epochs": args.max_epochs, "overrides": args.set,
            "per_seed": results, **summary, **prov})
        # the same runs as the field reports them (coe_mj.experiments.report, rliable): IQM, intervals,
        # P(improvement)
        from coe_mj.experiments.report import build_report
        from coe_mj.experiments.report import markdown as report_markdown

        run_dirs = [args.out / "runs" / args.env.split("/")[-1] / f"{v}-seed{r['seed']}"
                    for v, rows in results.items() for r in rows]
        base = next((b for b in BASELINES if b in results), None)
        report = build_report(run_dirs, args.out, baseline=base, reps=args.report_reps,
                              stem=f"{args.name}_report")
        text = markdown(summary, prov["command"]) + "\n## As the field reports it (rliable)\n\n" + \
            report_markdown(report).split("\nMade by")[0] + "\n"
        atomic_write_bytes(args.out / f"{args.name}.md", text.encode())
        plot_solved_histogram({v: [r["solved_epoch"] for r in rows] for v, rows in results.items()},
                              args.out / f"{args.name}_figure1.png", f"{args.env}, preset {args.preset}",
                              args.max_epochs)
        print(text)
        return 0
