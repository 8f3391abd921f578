"""For training run folders: the critic's learned distance log_γ Q(s, π(s,g), g) against the true number
of steps, by distance bucket, on the env's fixed probe pairs (recorded each epoch in metrics.jsonl, or
computed from the checkpoint for runs without it); across epochs, the first epoch at which each bucket's
mean absolute error falls under --threshold steps (the deep Table 1). ``coe-mj values``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from coe_base.errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj values``."""
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="training run folder(s)")
    p.add_argument("--epoch", type=int, default=None, help="the epoch to report (default: the last)")
    p.add_argument("--threshold", type=float, default=1.0,
                   help="steps of mean absolute error that count as 'right' for the deep Table 1 (default 1)")
    p.add_argument("--json", type=Path, help="write the rows (one per run and bucket) as a JSON list here")
    p.add_argument("--out", type=Path,
                   help="write pictures here: V(·, g) for fixed goals beside the true steps (from each "
                        "run's checkpoint) and the value error by bucket over epochs")



def _run_values(run: Path, epoch: int | None) -> tuple[dict, list[dict], list[dict], int]:
    """A run's config, metrics, the chosen epoch's value rows and that epoch."""
    from coe_mj.training.checkpoint import agent_from_checkpoint, read_config, read_metrics

    cfg = read_config(run)
    file = run / "metrics.jsonl"
    if not file.is_file():
        raise ConfigError(f"{str(run)!r} has no metrics.jsonl: it has no finished epoch yet")
    metrics = read_metrics(run)
    if not metrics:
        raise ConfigError(f"{str(file)!r} holds no finished epoch")
    epochs = [m["epoch"] for m in metrics]
    chosen = epochs[-1] if epoch is None else epoch
    if chosen not in epochs:
        raise ConfigError(f"--epoch {epoch} is not in {str(run)!r}; its epochs are {epochs[0]}..{epochs[-1]}")
    row = metrics[epochs.index(chosen)]
    if row.get("values"):
        return cfg, metrics, row["values"], chosen
    if chosen != epochs[-1]:
        raise ConfigError(f"{str(run)!r} recorded no value diagnostics; only its last epoch ({epochs[-1]}) "
                          f"can be computed, from its checkpoint")
    from coe_mj.training.values import ValueProbe

    agent, _ = agent_from_checkpoint(run)
    return cfg, metrics, ValueProbe.for_adapter(agent.adapter).report(agent, agent.adapter), chosen


def run_group(run: Path) -> str:
    """A run folder's name without its ``-seedN`` suffix: the variant it is a seed of."""
    from coe_mj.experiments.sweep import variant_of

    return variant_of(run.name)


def deep_table1(rows: list[dict], threshold: float) -> str:
    """Per run group (variant) and bucket: each seed's first epoch with mean |error| under the
    threshold (— never), the deep-RL form of Table 1."""
    groups = list(dict.fromkeys(r["group"] for r in rows))
    buckets = list(dict.fromkeys((r["distance_low"], r["distance_high"]) for r in rows))
    lines = [f"deep Table 1: first epoch with mean |log_γ V − d| < {threshold:g} steps, per seed",
             "| distance | " + " | ".join(groups) + " |", "| --- |" + " --- |" * len(groups)]
    for lo, hi in buckets:
        cells = []
        for g in groups:
            firsts = [r["first_epoch_under"] for r in rows
                      if r["group"] == g and (r["distance_low"], r["distance_high"]) == (lo, hi)]
            cells.append(", ".join("—" if f is None else str(f) for f in firsts))
        lines.append(f"| {lo}-{hi - 1} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from coe_mj.artifacts import atomic_write_json
    from coe_mj.training.values import first_epoch_under

    if args.threshold <= 0:
        raise ConfigError(f"--threshold must be > 0 steps, got {args.threshold}")
    out_rows, curves, labels, envs = [], {}, [], set()
    table1: dict[str, list[dict]] = {}
    for run in args.runs:
        cfg, metrics, rows, epoch = _run_values(run, args.epoch)
        envs.add(cfg["env"])
        label = f"{cfg['algo']} seed {cfg['seed']} ({run.name})"
        labels.append(label)
        curves[label] = metrics
        table1[label] = first_epoch_under(metrics, args.threshold)
        firsts = {(t["distance_low"], t["distance_high"]): t["first_epoch_under"] for t in table1[label]}
        print(f"{label}, {cfg['env']}, epoch {epoch}:")
        print("  distance   pairs  mean error  mean |error|  over bound  first epoch |error| < "
              f"{args.threshold:g}")
        for r in rows:
            first = firsts.get((r["distance_low"], r["distance_high"]))
            err = "—" if r["mean_error_steps"] is None else f"{r['mean_error_steps']:+.2f}"
            mae = "—" if r["mean_abs_error_steps"] is None else f"{r['mean_abs_error_steps']:.2f}"
            ob = "—" if r["over_bound_fraction"] is None else f"{r['over_bound_fraction']:.2f}"
            span = f"{r['distance_low']:>3}-{r['distance_high'] - 1:<4}"
            print(f"  {span} {r['pairs']:>6}  {err:>10}  {mae:>12}"
                  f"  {ob:>10}  {'—' if first is None else first}")
            out_rows.append({**r, "run": str(run), "group": run_group(run), "algo": cfg["algo"],
                             "seed": cfg["seed"], "env": cfg["env"], "epoch": epoch,
                             "first_epoch_under": first, "threshold_steps": args.threshold})
    if len(envs) > 1:
        print(f"note: the runs are on different envs ({', '.join(sorted(envs))}); buckets differ")
    elif len({r["group"] for r in out_rows}) < len(args.runs):
        print(deep_table1(out_rows, args.threshold))
    if args.json:
        atomic_write_json(args.json, out_rows)
        print(f"wrote {args.json}")
    if args.out:
        from coe_mj.training.checkpoint import agent_from_checkpoint
        from coe_mj.training.plots import plot_value_error, plot_value_maps
        from coe_mj.training.values import map_goals, value_maps

        args.out.mkdir(parents=True, exist_ok=True)
        for run, label in zip(args.runs, labels, strict=True):
            agent, cfg = agent_from_checkpoint(run)
            maps = value_maps(agent, agent.adapter, map_goals(agent.adapter))
            plot_value_maps(maps, args.out / f"{run.name}_values.png", f"{label}, {cfg.env}")
        if any(m.get("values") for ms in curves.values() for m in ms):
            groups: dict[str, list] = {}
            for run, label in zip(args.runs, labels, strict=True):
                groups.setdefault(run_group(run), []).append(curves[label])
            plot_value_error(groups, args.out / "value_error.png")
        print(f"wrote pictures to {args.out}")
    return 0
