"""The ``coe-mj`` command. ``coe-mj --help`` lists the subcommands.

Bad input ends with one line on stderr, ``coe-mj: error: …``, and exit status 2; a file the disk refuses
to write (full, over quota, read-only, failing, no permission) with one line and exit status 3; failed
jobs of a sweep or comparison with exit status 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from coe_base.errors import ConfigError, WriteError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


class _DocstringFormatter(argparse.RawDescriptionHelpFormatter):
    """A module docstring as a description: its prose paragraphs and bullets wrapped to the terminal's
    width, its indented blocks (commands, examples) kept as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        import re
        import textwrap

        out = []
        for para in re.split(r"\n\s*\n", textwrap.dedent(text).strip("\n")):
            lines = para.splitlines()
            if all(line.startswith(" ") for line in lines):
                out.append("\n".join(indent + line for line in lines))
                continue
            items = re.split(r"\n(?=[*-] )", para) if para.startswith(("* ", "- ")) else [para]
            hang = "  " if len(items) > 1 or para.startswith(("* ", "- ")) else ""
            out += [textwrap.fill(" ".join(item.split()), width, initial_indent=indent,
                                  subsequent_indent=indent + hang, break_on_hyphens=False,
                                  break_long_words=False) for item in items]
            if len(items) > 1:  # the bullets of one list stay together
                out[-len(items):] = ["\n".join(out[-len(items):])]
        return "\n\n".join(out)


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
    from coe_mj.experiments.demo import solved_words

    print(f"{cfg.algo} on {cfg.env}, seed {cfg.seed}: success {s['final_success_rate']:.2f} in the last "
          f"epoch, {s['final_eval_success_rate']:.2f} on the fixed evaluation set; "
          f"{solved_words(s['solved_epoch'])}; {s['env_steps']} env steps, {s['updates']} updates, "
          f"{s['wall_seconds']:.0f} s -> {run_dir}")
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
    p.add_argument("--alternates", action="store_true",
                   help="also report each run's second readings of the same agent, where it logged them "
                        "(the averaged actor, eval_actor_average_updates; act-time stall escapes), as "
                        "VARIANT~average and VARIANT~escape")
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from coe_mj.experiments.report import build_report, markdown, split_tag

    out = args.out or split_tag(args.dirs[0])[1]
    report = build_report(args.dirs, out, baseline=args.baseline, env=args.env, reps=args.reps,
                          seed=args.seed, alternates=args.alternates)
    print(markdown(report), end="")
    print(f"wrote {out / 'report.md'}, report.json and {len(report.get('plots', []))} plot(s)")
    return 0


#: the experiment layer's commands: name, module (with ``add_arguments`` and ``run``), one-line help
EXPERIMENTS = (
    ("demo", "coe_mj.experiments.demo", "the main job: brief COE-DDPG and DDPG runs, curves and a video"),
    ("values", "coe_mj.experiments.values_report",
     "value truth: the critic's distance error by true distance (deep Table 1)"),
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
    p = sub.add_parser(name, help=help_, description=mod.__doc__, formatter_class=_DocstringFormatter)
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
                       description=site.__doc__, formatter_class=_DocstringFormatter)
    site.add_arguments(p)
    p.set_defaults(func=lambda args: site.run(args, build_parser))


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="coe-mj", description="coe-mj: goal-reaching RL with the Compositional "
                                                "Optimality Equation. Each subcommand has its own --help.")
    from coe_mj import __version__

    parser.add_argument("--version", action="version", version=f"coe-mj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser, required=True)
    _module_command(sub, "tabular", "coe_mj.tabular.command",
                    "Table 1: COE value iteration vs Bellman VI on a gridworld (paper §4.2, §6.1)")
    _add_train(sub)
    _module_command(sub, "video", "coe_mj.training.video",
                    "render rollouts offscreen to an mp4 (goal and subgoal drawn)")
    _add_sweep(sub)
    _add_report(sub)
    for name, module, help_ in EXPERIMENTS:
        _module_command(sub, name, module, help_)
    _add_audit(sub)
    _add_site(sub)
    _module_command(sub, "upgrade-checkpoint", "coe_mj.training.upgrade_command",
                    "convert a checkpoint made before format 2 (data only)")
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
        from coe_mj.artifacts import path_error_status

        code = path_error_status(e)
        if code is None:
            raise
        where = f" ({e.filename})" if e.filename else ""
        print(f"coe-mj: error: {e.strerror or e}{where}", file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
