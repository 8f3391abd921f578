"""The ``coe-mj`` command. ``coe-mj --help`` lists the subcommands.

Bad input ends with one line on stderr, ``coe-mj: error: …``, and exit status 2; a file the disk refuses
to write (full, over quota, read-only, failing, no permission) with one line and exit status 3; failed
jobs of a sweep or comparison with exit status 1.
"""

from __future__ import annotations

import argparse
import errno
import sys
from collections.abc import Sequence
from pathlib import Path

from coe_base.errors import ConfigError, WriteError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _add_tabular(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tabular", help="Table 1: COE value iteration vs Bellman VI on a gridworld (paper §4.2, §6.1)",
        description="Run Bellman VI and COE-VI to convergence on a gridworld board, check both against "
                    "BFS distances, and print the paper's Table 1 for start-goal pairs grouped by distance.",
    )
    board = p.add_argument_group("board (a random board unless --board or --layout serpentine)")
    board.add_argument("--size", type=int, default=50, help="board side n for an n×n board (default 50)")
    board.add_argument("--wall-prob", type=float, default=0.3,
                       help="probability that a cell is a wall on a random board, in [0, 1) (default 0.3)")
    board.add_argument("--seed", type=int, default=0, help="seed of the random board and pair sample")
    board.add_argument("--layout", choices=("random", "serpentine"), default="random",
                       help="'serpentine': one long snaking corridor of side --size (distances ≈ size²/2)")
    board.add_argument("--board", type=Path, help="read the board from a text file ('#' wall, '.' floor)")
    p.add_argument("--gamma", type=float, default=0.99,
                   help="discount γ in (0, 1); values are γ^distance (default 0.99)")
    p.add_argument("--distances", type=str, default=None,
                   help="comma-separated distances for the rows (default: 2,10,25,50 and the longer "
                        "ones among 100,250,500,1000,2500,5000,10000 that the board has)")
    p.add_argument("--pairs-per-distance", type=int, default=200,
                   help="start-goal pairs sampled per distance row (default 200)")
    p.add_argument("--vi-init", choices=("zero", "grounded"), default="zero",
                   help="Bellman VI start: 'zero' (textbook, V=0 but V(g,g)=1: d sweeps, as Table 1) or "
                        "'grounded' (Algorithm 1's init: d-1 sweeps). COE-VI always starts grounded.")
    p.add_argument("--device", default="auto", help="torch device: auto (CUDA if present), cpu, cuda")
    p.add_argument("--json", type=Path, help="write the results as JSON here")
    p.add_argument("--frames", type=Path,
                   help="write V(·,g) after each sweep as PNGs and an animated GIF into this folder")
    p.add_argument("--frame-goal", type=str, default=None,
                   help="goal cell 'row,col' for --frames (default: an end of the longest shortest path)")
    p.set_defaults(func=cmd_tabular)


def _board_from_args(args: argparse.Namespace):
    from coe_mj.tabular import boards

    if args.board is not None:
        return boards.load_board(args.board)
    if args.layout == "serpentine":
        return boards.serpentine_board(args.size)
    return boards.random_board(args.size, args.wall_prob, args.seed)


def _frame_goal(board, text: str | None, dist) -> int:
    import numpy as np

    if text is None:
        return int(np.unravel_index(np.argmax(dist), dist.shape)[1])
    try:
        r, c = (int(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"--frame-goal must be 'row,col', got {text!r}") from None
    h, w = board.shape
    if not (0 <= r < h and 0 <= c < w) or board.walls[r, c]:
        raise ConfigError(f"--frame-goal {text!r} is not a floor cell of the {h}x{w} board")
    return int(board.state_index()[r, c])


def cmd_tabular(args: argparse.Namespace) -> int:
    from coe_mj.artifacts import atomic_write_json, provenance
    from coe_mj.tabular.boards import bfs_distances
    from coe_mj.tabular.table1 import format_table, parse_distances, run_table1

    if not (0.0 < args.gamma < 1.0):
        raise ConfigError(f"--gamma must be in (0, 1), got {args.gamma}")
    if args.board is None and args.size >= 2:  # before the board itself is drawn: it is size² cells
        from coe_mj.tabular.table1 import check_table_budget, estimated_floor_cells

        check_table_budget(estimated_floor_cells(args.size, args.layout, args.wall_prob),
                           f"a {args.size}x{args.size} {args.layout} board")
    board = _board_from_args(args)
    distances = parse_distances(args.distances) if args.distances else None
    goal = _frame_goal(board, args.frame_goal, bfs_distances(board)) if args.frames else None
    result = run_table1(board, distances=distances, pairs_per_distance=args.pairs_per_distance,
                        seed=args.seed, device=args.device, vi_init=args.vi_init, frame_goal=goal,
                        progress=sys.stderr.isatty())
    columns = result.pop("_columns", None)
    result["gamma"] = args.gamma
    print(format_table(result))
    if args.json:
        atomic_write_json(args.json, {**result, **provenance()})
        print(f"wrote {args.json}")
    if args.frames and columns is not None:
        from coe_mj.tabular.frames import write_propagation_frames

        paths = write_propagation_frames(board, columns, goal, args.gamma, args.frames)
        print(f"wrote {len(paths)} frames and {args.frames / 'propagation.gif'}")
    return 0


def _add_video(sub: argparse._SubParsersAction) -> None:
    from envs.adapter import SUPPORTED_IDS

    p = sub.add_parser("video", help="render rollouts offscreen to an mp4 (goal and subgoal drawn)",
                       description="Roll out a policy on an env and write an mp4 (MUJOCO_GL=egl unless set).")
    p.add_argument("--env", required=True, help=f"env id: {', '.join(SUPPORTED_IDS)}")
    p.add_argument("--policy", default="random", help="'random' or a training run folder / checkpoint file")
    p.add_argument("--episodes", type=int, default=3, help="episodes to record (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (then +1 each)")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("--out", type=Path, required=True, help="the .mp4 file to write")
    p.set_defaults(func=cmd_video)


def cmd_video(args: argparse.Namespace) -> int:
    from coe_mj.training.video import record_video

    s = record_video(args.env, args.policy, args.episodes, args.out, seed=args.seed, fps=args.fps,
                     progress=sys.stderr.isatty())
    print(f"wrote {s['out']}: {s['frames']} frames, "
          f"{s['successes']}/{s['episodes']} episodes reached the goal")
    return 0


def _add_train(sub: argparse._SubParsersAction) -> None:
    from coe_mj.training.config import ALGOS, PRESETS

    p = sub.add_parser("train", help="train DDPG or COE-DDPG (paper §5, §6.2, Algorithm 3)",
                       description="Train an agent; writes DIR/config.json, metrics.jsonl, checkpoint.pt "
                                   "(after every epoch), summary.json and learning_curve.png.")
    p.add_argument("--env", default="coe_mj/ContinuousGrid-v0", help="env id (see `coe-mj video --help`)")
    p.add_argument("--algo", default=None,
                   help=f"one of {', '.join(ALGOS)} (default coe-ddpg: the paper's form), or your own agent "
                        f"class package.module:Class (the protocol: agents/protocol.py)")
    p.add_argument("--variant", default=None,
                   help="a named configuration from coe_mj/training/variants.py instead of --algo, e.g. "
                        "coe-ddpg-insample (needs --her future) or coe-ddpg-bounded; --set applies on top")
    p.add_argument("--preset", default="fast", help=f"one of {', '.join(PRESETS)} (default fast)")
    p.add_argument("--epochs", type=int, default=None, help="epochs after exploration (preset's default)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default=None, help="cpu, cuda or auto (default cpu)")
    p.add_argument("--out", type=Path, help="run folder (default runs/ALGO-ENV-seedS)")
    p.add_argument("--her", default=None, help="hindsight relabelling: none, future, final, episode")
    p.add_argument("--no-tensorboard", action="store_true",
                   help="write no TensorBoard event files (metrics.jsonl is always written)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config field, e.g. --set batch_size=128 (repeatable)")
    p.add_argument("--resume", type=Path, metavar="DIR",
                   help="continue the run in DIR from its last complete epoch (--epochs may extend it)")
    p.set_defaults(func=cmd_train)


def cmd_train(args: argparse.Namespace) -> int:
    import dataclasses

    from coe_mj.training.checkpoint import read_config
    from coe_mj.training.config import TrainConfig, apply_overrides, preset_config
    from coe_mj.training.trainer import train

    if args.resume is not None:
        cfg = TrainConfig.from_dict(read_config(args.resume))
        if args.epochs is not None:
            cfg = dataclasses.replace(cfg, epochs=args.epochs)
        if args.no_tensorboard:
            cfg = dataclasses.replace(cfg, tensorboard=False)
        run_dir = args.resume
    else:
        from coe_mj.training.variants import variant

        overrides: list[str] = []
        algo = args.algo or "coe-ddpg"
        if args.variant is not None:
            algo, overrides = variant(args.variant)
            if args.algo is not None and args.algo != algo:
                raise ConfigError(f"--variant {args.variant} is an {algo} configuration, but --algo "
                                  f"{args.algo} was given; drop one")
        cfg = preset_config(args.preset, env=args.env, algo=algo, seed=args.seed)
        if args.epochs is not None:
            cfg = dataclasses.replace(cfg, epochs=args.epochs)
        if args.device is not None:
            cfg = dataclasses.replace(cfg, device=args.device)
        if args.her is not None:
            cfg = dataclasses.replace(cfg, her=args.her)
        if args.no_tensorboard:
            cfg = dataclasses.replace(cfg, tensorboard=False)
        cfg = apply_overrides(cfg, [*overrides, *args.set]).validate()
        name = cfg.algo.replace(":", ".")  # a user's package.module:Class
        run_dir = args.out or Path("runs") / f"{name}-{cfg.env.split('/')[-1]}-seed{cfg.seed}"
    s = train(cfg, run_dir, resume=args.resume is not None, progress_bar=sys.stderr.isatty())
    solved = f"solved at epoch {s['solved_epoch']}" if s["solved_epoch"] else "not solved"
    print(f"{cfg.algo} on {cfg.env}, seed {cfg.seed}: {solved}; last epoch success "
          f"{s['final_success_rate']:.2f}, eval {s['final_eval_success_rate']:.2f}; "
          f"{s['env_steps']} env steps, {s['updates']} updates, {s['wall_seconds']:.0f} s -> {run_dir}")
    return 0


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: brief COE-DDPG and DDPG runs, curves and a video",
                       description="Train COE-DDPG and DDPG briefly (fast preset) on the numpy continuous "
                                   "gridworld, side by side with one torch thread each where there are two "
                                   "cores, write their learning curves and a rollout video of COE-DDPG "
                                   "with its generated subgoals.")
    p.add_argument("--env", default="coe_mj/ContinuousGrid-v0")
    p.add_argument("--epochs", type=int, default=3,
                   help="epochs per algorithm (default 3: COE-DDPG solves the default task at epoch 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/demo"))
    p.set_defaults(func=cmd_demo)


def demo_config(env: str, algo: str, seed: int, epochs: int, **fields):
    """A demo run's config, checked: the ``fast`` preset with ``fields`` on top (``scripts/bench_demo.py``
    varies ``updates_per_epoch``)."""
    from coe_mj.training.config import preset_config

    return preset_config("fast", env=env, algo=algo, seed=seed, epochs=epochs, **fields).validate()


def _demo_run(env: str, algo: str, seed: int, epochs: int, run_dir: Path, progress: bool,
              threads: int | None) -> dict:
    """One of the demo's runs (resumed if its folder holds one); ``threads``: torch threads to use."""
    from coe_mj.training.trainer import train

    if threads is not None:
        import torch

        torch.set_num_threads(threads)
    cfg = demo_config(env, algo, seed, epochs)
    return train(cfg, run_dir, resume=(run_dir / "checkpoint.pt").is_file(), progress_bar=progress)


def _demo_runs(args: argparse.Namespace, algos: tuple[str, str], tty: bool) -> dict[str, dict]:
    """The demo's two runs: with two cores or more the second in a spawned process beside the first,
    one torch thread each (two processes of two threads on two cores slow each other down many
    times); else one after the other."""
    import os

    summaries: dict[str, dict] = {}
    if (os.cpu_count() or 1) >= 2:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
            beside = pool.submit(_demo_run, args.env, algos[1], args.seed, args.epochs, args.out / algos[1],
                                 False, 1)
            summaries[algos[0]] = _demo_run(args.env, algos[0], args.seed, args.epochs, args.out / algos[0],
                                            tty, 1)
            summaries[algos[1]] = beside.result()
    else:
        for algo in algos:
            summaries[algo] = _demo_run(args.env, algo, args.seed, args.epochs, args.out / algo, tty, None)
    return summaries


def cmd_demo(args: argparse.Namespace) -> int:
    """COE-DDPG and DDPG (:func:`_demo_runs`), their curves and a video of COE-DDPG. Both configs are
    checked before any run starts, so bad input is one line and no process is spawned."""
    from coe_mj.training.video import record_video

    if args.epochs < 1:
        raise ConfigError(f"--epochs must be >= 1, got {args.epochs}")
    tty = sys.stderr.isatty()
    algos = ("coe-ddpg", "ddpg")
    for algo in algos:
        demo_config(args.env, algo, args.seed, args.epochs)
    summaries = _demo_runs(args, algos, tty)
    lines = []
    for algo, s in summaries.items():
        solved = f"solved at epoch {s['solved_epoch']}" if s["solved_epoch"] else "not solved yet"
        lines.append(f"{algo:>8}: {solved}; last epoch success {s['final_success_rate']:.2f}, fixed eval "
                     f"{s['final_eval_success_rate']:.2f} -> {args.out / algo / 'learning_curve.png'}")
    video = record_video(args.env, str(args.out / "coe-ddpg"), 3, args.out / "coe-ddpg.mp4", seed=args.seed,
                         progress=tty)
    print("\n".join(lines))
    print(f"   video: {video['out']} ({video['successes']}/{video['episodes']} episodes reached the goal; "
          f"orange dot: the Generator's subgoal G(s, a, g))")
    return 0


def _add_values(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("values",
                       help="value truth: the critic's distance error by true distance (deep Table 1)",
                       description="For training run folders: the critic's learned distance "
                                   "log_γ Q(s, π(s,g), g) "
                                   "against the true number of steps, by distance bucket, on the env's fixed "
                                   "probe pairs (recorded each epoch in metrics.jsonl, or computed from the "
                                   "checkpoint for runs without it); across epochs, the first epoch at which "
                                   "each bucket's mean absolute error falls under --threshold steps.")
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="training run folder(s)")
    p.add_argument("--epoch", type=int, default=None, help="the epoch to report (default: the last)")
    p.add_argument("--threshold", type=float, default=1.0,
                   help="steps of mean absolute error that count as 'right' for the deep Table 1 (default 1)")
    p.add_argument("--json", type=Path, help="write the rows (one per run and bucket) as a JSON list here")
    p.add_argument("--out", type=Path,
                   help="write pictures here: V(·, g) for fixed goals beside the true steps (from each "
                        "run's checkpoint) and the value error by bucket over epochs")
    p.set_defaults(func=cmd_values)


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


def cmd_values(args: argparse.Namespace) -> int:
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


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="a grid of training runs (envs × algos × seeds) on Ray, resumable",
                       description="Run every env × algo/variant × seed of a grid as ordinary resumable run "
                                   "folders under OUT/runs/ENV/VARIANT-seedS, on an embedded local Ray (one "
                                   "CPU and one torch thread per job) or an existing cluster (--address). "
                                   "Rerunning the same command skips finished jobs and resumes the others "
                                   "from their checkpoints. OUT/sweep.json holds the grid and each job's "
                                   "state.")
    p.add_argument("--env", default="coe_mj/ContinuousGrid-v0", help="env id(s), comma-separated")
    p.add_argument("--algo", default="ddpg,coe-ddpg",
                   help="algorithms or named variants (coe_mj/training/variants.py), comma-separated")
    p.add_argument("--seeds", type=int, default=None, help="seeds per (env, algo): S..S+N-1")
    p.add_argument("--seed-start", type=int, default=0, help="first seed S (default 0)")
    p.add_argument("--preset", default="fast", help="smoke, fast or paper (default fast)")
    p.add_argument("--epochs", type=int, default=None, help="epochs per job (default: the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override for every job")
    p.add_argument("--spec", type=Path,
                   help="the grid from a TOML file instead (see coe_mj/experiments/sweep.py)")
    p.add_argument("--out", type=Path, required=True, help="the sweep folder")
    p.add_argument("--address", default=None, help="join this Ray cluster (HOST:PORT or auto) instead of a "
                                                   "local one")
    p.add_argument("--max-parallel", type=int, default=None, help="at most this many jobs at once "
                                                                 "(default: one per CPU)")
    p.add_argument("--ship-results", action="store_true",
                   help="on a cluster without a shared OUT: jobs run in a scratch folder on their node and "
                        "send their run folders home through Ray after every epoch (the driver writes OUT)")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    from coe_mj.experiments.sweep import load_spec, parse_grid, run_sweep

    if args.spec is not None:
        grid = load_spec(args.spec)
    else:
        if args.seeds is None:
            raise ConfigError("--seeds N is required (or a --spec file)")
        grid = parse_grid(args.env, args.algo, args.seeds, args.seed_start, args.preset, args.epochs,
                          args.set)
    states = run_sweep(grid, args.out, address=args.address, max_parallel=args.max_parallel,
                       progress=sys.stderr.isatty(), ship_results=args.ship_results)
    failed = {k: v for k, v in states.items() if v["state"] == "failed"}
    done = sum(v["state"] == "done" for v in states.values())
    print(f"sweep {args.out}: {done}/{len(states)} jobs done, {len(failed)} failed")
    for k, v in failed.items():
        print(f"  failed {k}: {v['error']}")
    return 1 if failed else 0


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="IQM with bootstrap intervals, probability of improvement (rliable)",
                       description="Group the run folders under DIR by (env, variant) and report, per env, "
                                   "the final evaluation success and the task's metric (epochs to solve for "
                                   "Table 2 runs, env steps to 50%% / 90%% evaluation success for the "
                                   "others) as interquartile means with 95%% stratified bootstrap "
                                   "intervals, the probability of improvement over --baseline, "
                                   "sample-efficiency curves and a performance profile (Agarwal et al. "
                                   "2021, through rliable). Writes OUT/report.md, OUT/report.json and "
                                   "OUT/report_ENV.png.")
    p.add_argument("dirs", nargs="+", type=Path,
                   help="sweep folders or folders of run folders; TAG=DIR names DIR's variants VARIANT@TAG "
                        "(the same variants in two folders, compared rather than pooled)")
    p.add_argument("--out", type=Path, default=None, help="where to write (default: the first DIR)")
    p.add_argument("--baseline", default=None,
                   help="variant to compare the others with, e.g. ddpg or ddpg+her; several, comma-separated "
                        "(ddpg+her,ddpg-twin+her): a probability-of-improvement table for each")
    p.add_argument("--env", default=None, help="only the runs of this env id")
    p.add_argument("--reps", type=int, default=2000, help="bootstrap draws (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from coe_mj.experiments.report import build_report, markdown, split_tag

    out = args.out or split_tag(args.dirs[0])[1]
    report = build_report(args.dirs, out, baseline=args.baseline, env=args.env, reps=args.reps,
                          seed=args.seed)
    print(markdown(report), end="")
    print(f"wrote {out / 'report.md'}, report.json and {len(report.get('plots', []))} plot(s)")
    return 0


def _add_upgrade(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("upgrade-checkpoint", help="convert a checkpoint made before format 2 (data only)",
                       description="Rewrite a checkpoint.pt written before checkpoint format 2 (which "
                                   "pickled numpy arrays) as format 2, which holds data only and loads "
                                   "without unpickling code. Reading the old file unpickles it, which runs "
                                   "any code a crafted file carries: do it only for checkpoints you made "
                                   "yourself.")
    p.add_argument("path", type=Path, help="a run folder or its checkpoint.pt")
    p.add_argument("--trusted", action="store_true",
                   help="required: you made this file yourself (reading it can run code it carries)")
    p.set_defaults(func=cmd_upgrade)


def cmd_upgrade(args: argparse.Namespace) -> int:
    from coe_mj.training.checkpoint import upgrade_checkpoint

    if not args.trusted:
        raise ConfigError("upgrade-checkpoint unpickles the old file, which runs any code it carries; add "
                          "--trusted if you made it yourself")
    print(f"upgraded {upgrade_checkpoint(args.path)} to checkpoint format 2")
    return 0


#: the experiment layer's commands: name, module (with ``add_arguments`` and ``run``), one-line help
EXPERIMENTS = (
    ("compare", "coe_mj.experiments.compare",
     "our agents with HER against SB3's TD3/SAC+HER on one env and budget, N seeds (resumable)"),
    ("table2", "coe_mj.experiments.table2",
     "the paper's Table 2 and Figure 1: epochs to solve, N seeds per variant, as one sweep"),
    ("evaluate", "coe_mj.experiments.evaluate",
     "any policy (run, SB3 .zip, callable, random, straight) on an env's fixed evaluation protocol"),
    ("plan", "coe_mj.experiments.planning",
     "agents evaluated with and without the landmark planner over their own learned distances"),
)
#: ``coe-mj audit KIND``: the audits of finished runs
AUDITS = (
    ("policy", "coe_mj.experiments.audit_policy",
     "PointMaze: first moves, how failures end, stall points, the critic as a policy"),
    ("composition", "coe_mj.experiments.audit_composition",
     "an in-sample COE critic's targets against the ground truth, factor by factor"),
    ("cap-gap", "coe_mj.experiments.cap_gap", "learned distances against the speed cap, per bucket"),
)


def _module_command(sub: argparse._SubParsersAction, name: str, module: str, help_: str) -> None:
    """A subcommand whose flags and work live in ``module`` (``add_arguments(parser)``, ``run(args)``);
    its description is the module's docstring."""
    import importlib

    mod = importlib.import_module(module)
    p = sub.add_parser(name, help=help_, description=mod.__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    mod.add_arguments(p)
    p.set_defaults(func=mod.run)


def _add_audit(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("audit", help="audits of finished runs: policy, composition, cap-gap",
                       description="Audit finished training runs. Each kind has its own --help.")
    kinds = p.add_subparsers(dest="audit", metavar="KIND", parser_class=_Parser, required=True)
    for name, module, help_ in AUDITS:
        _module_command(kinds, name, module, help_)


def _add_site(sub: argparse._SubParsersAction) -> None:
    from coe_mj.experiments import site

    p = sub.add_parser("site", help="rewrite (or --check) the pages made from the committed results",
                       description=site.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    site.add_arguments(p)
    p.set_defaults(func=lambda args: site.run(args, build_parser))


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="coe-mj", description="coe-mj: goal-reaching RL with the Compositional "
                                                "Optimality Equation. Each subcommand has its own --help.")
    from coe_mj import __version__

    parser.add_argument("--version", action="version", version=f"coe-mj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser, required=True)
    _add_tabular(sub)
    _add_train(sub)
    _add_video(sub)
    _add_demo(sub)
    _add_values(sub)
    _add_sweep(sub)
    _add_report(sub)
    for name, module, help_ in EXPERIMENTS:
        _module_command(sub, name, module, help_)
    _add_audit(sub)
    _add_site(sub)
    _add_upgrade(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        print(f"coe-mj: error: {e}", file=sys.stderr)
        return 2
    except WriteError as e:  # the disk is full, read-only or failing, or permission is denied
        print(f"coe-mj: error: {e}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("coe-mj: interrupted", file=sys.stderr)
        return 130
    except OSError as e:  # a path no check above foresaw: still one line, with the status of its kind
        code = path_error_status(e)
        if code is None:
            raise
        where = f" ({e.filename})" if e.filename else ""
        print(f"coe-mj: error: {e.strerror or e}{where}", file=sys.stderr)
        return code


def path_error_status(e: OSError) -> int | None:
    """The exit status of an ``OSError`` that a bad path or a refusing disk raised where no writer or
    reader turned it into a one-line error first: 2 for a path that is the wrong kind of thing (missing,
    a file where a folder goes, a loop, a name too long), 3 for a disk that refuses (full, read-only,
    permission); None for anything else (a bug: its traceback is shown)."""
    from coe_mj.artifacts import PATH_ERRNOS, WRITE_ERRNOS

    if e.errno in PATH_ERRNOS or e.errno in (errno.ENOENT, errno.ENODEV, errno.ENXIO):
        return 2
    if e.errno in WRITE_ERRNOS:
        return 3
    return None


if __name__ == "__main__":
    sys.exit(main())
