"""Compare DDPG+HER and COE-DDPG+HER with stable-baselines3's TD3 and SAC (each with HerReplayBuffer)
on one env and env-step budget, N seeds; each (variant, seed) is a job of one sweep in OUT
(:mod:`coe_mj.experiments.sweep`: on the local Ray, one job per CPU unless ``--max-parallel``, SB3's
runs too).

    .venv/bin/coe-mj compare --env PointMaze_UMaze-v3 --seeds 5 --steps 120000 \\
        --eval-every 6000 --out results/her_umaze
    .venv/bin/coe-mj compare --env coe_mj/ContinuousGrid-v0 --seeds 1 --steps 2000 \\
        --eval-every 1000 --preset smoke --out runs/her_smoke

Every run is scored every ``--eval-every`` env steps on the same fixed evaluation set of start-goal
pairs (``coe_mj.training.trainer.evaluate_fixed_set``: slot i reset with seed EVAL_SEED + i), with the
deterministic policy. Our agents use the env family's preset with ``her=future`` (k = 4); SB3's get
the same layer sizes, batch size, γ, τ, learning rate, replay capacity, exploration steps and HER
settings (TD3: Gaussian action noise with our exploration σ), and the same
number of gradient updates per env step (``--updates-per-step``, default the preset's
updates_per_epoch / steps_per_epoch: 0.25 for PointMaze ``fast``, i.e. SB3 ``train_freq=4``; SB3's own
default is 1).
Writes ``OUT/her.json`` (curves per run, final success, env steps to 50% and 90%), ``OUT/her.md`` and
``OUT/her_curves.png`` (mean and min-max over seeds, with the success of a policy that pushes straight at
the goal as a no-learning reference), and an mp4 of the best COE-DDPG+HER run (highest
final success) with its Generator subgoals drawn, on the first episodes of the evaluation set.

Rerunning a command reuses every run whose ``curve.json`` holds the same settings. A run of ours made
with other settings resumes from its checkpoint when the checkpoint fits the new config, and starts
again otherwise. So a longer ``--steps`` into a folder of finished runs extends them: the epochs after
the old end are added, and the result is the run trained to the longer budget from the start
(tests/test_agents.py). SB3's runs resume from the checkpoint they write after each evaluation
(:mod:`coe_mj.experiments.sb3_resume`: data only; the same run statistically, not bit for bit) when
the settings are the same, and start again otherwise. ``--summarise-only`` writes the outputs from the
runs finished so far and runs none (a comparison too long for one sitting): each variant with the seeds
it has, the missing runs named in ``her.json`` (``missing_runs``) and ``her.md``. With
``--keep-recorded`` it also keeps the runs that the folder's ``her.json`` already records and whose run
folders are gone (a machine lost, a fresh clone: run folders are not committed), where that ``her.json``
was written with the same settings: so seeds trained later are added to a committed comparison
(``recorded_runs`` names the kept ones, each with the revision that made it).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import shlex
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from agents import CONTINUOUS_ALGOS
from agents.protocol import is_user_algo
from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, clear_folder, folder_lock, provenance
from coe_mj.experiments.evaluate import sb3_act
from coe_mj.experiments.sb3_resume import SB3_CHECKPOINT, resume_sb3, save_sb3
from coe_mj.experiments.sweep import Job, job_done, run_jobs
from coe_mj.training.checkpoint import CHECKPOINT, read_metrics
from coe_mj.training.config import apply_overrides, preset_config
from coe_mj.training.trainer import EVAL_SEED, Trainer, evaluate_fixed_set, run_fixed_set
from coe_mj.training.variants import BEST_COE, FIELD_AGENTS, VARIANTS
from envs.adapter import make_adapter
from envs.robots import FETCH_IDS


def our_variants() -> dict[str, tuple[str, list[str]]]:
    """Our variants (:mod:`coe_mj.training.variants`) with HER: every named variant of a continuous-action
    algorithm, with the algorithm and config overrides on top of the preset (``--set`` applies to all)."""
    return {f"{v}+her": VARIANTS[v] for v in VARIANTS if VARIANTS[v][0] in CONTINUOUS_ALGOS}


#: the field's composition-aware agents with HER (:data:`coe_mj.training.variants.FIELD_AGENTS`)
FIELD = tuple(f"{v}+her" for v in FIELD_AGENTS)
#: SB3's agents with its HerReplayBuffer; TQC (Kuznetsov et al. 2020) is sb3-contrib's, RL Baselines3 Zoo's
#: choice for the Fetch tasks, and is left out of the default ``--variants``
SB3 = ("sb3-td3+her", "sb3-sac+her", "sb3-tqc+her")
#: what a comparison runs unless told: DDPG+HER, the best COE form, the field's agents, SB3's TD3 and SAC
DEFAULT_VARIANTS = ("ddpg+her", f"{BEST_COE}+her", *FIELD, "sb3-td3+her", "sb3-sac+her")


def ours(v: str) -> tuple[str, list[str]] | None:
    """The algorithm and overrides of our variant ``v`` (a name of :func:`our_variants`, or a user's agent
    class with HER, ``package.module:Class+her``); None for SB3's or an unknown name."""
    mine = our_variants()
    if v in mine:
        return mine[v]
    name = v.removesuffix("+her")
    return (name, []) if v.endswith("+her") and is_user_algo(name) else None


def n_evals(cfg, args) -> int:
    """Evaluations after exploration + k·eval_every env steps, k = 1..n, within the budget (both kinds
    of agent are scored at exactly these env steps)."""
    return max(1, (args.steps - cfg.exploration_steps) // args.eval_every)


def preset_updates_per_step(args) -> float:
    """The preset's gradient updates per env step (updates_per_epoch / steps_per_epoch): the default of
    ``--updates-per-step``."""
    cfg = preset_config(args.preset, env=args.env)
    return cfg.updates_per_epoch / cfg.steps_per_epoch


def sb3_schedule(ratio: float) -> dict[str, int]:
    """SB3's ``train_freq``/``gradient_steps`` for ``ratio`` updates per env step: ``gradient_steps``
    updates every ``train_freq`` steps, the nearest fraction with a denominator up to 64."""
    frac = Fraction(ratio).limit_denominator(64)
    if frac <= 0:
        raise ValueError(f"updates per step must be positive, got {ratio}")
    return {"train_freq": frac.denominator, "gradient_steps": frac.numerator}


def our_config(variant: str, args, seed: int):
    """The config of our variant's run for ``seed``: the preset with HER, an epoch per evaluation, the
    comparison's updates per env step, the variant's overrides and ``--set``."""
    algo, overrides = ours(variant)
    cfg = preset_config(args.preset, env=args.env, algo=algo, seed=seed, her="future")
    epochs = n_evals(cfg, args)
    updates = max(1, round(args.eval_every * args.updates_per_step))
    return apply_overrides(cfg, [f"steps_per_epoch={args.eval_every}", f"epochs={epochs}",
                                 f"updates_per_epoch={updates}", *overrides, *args.set]).validate()


def run_ours(variant: str, args, seed: int, run_dir: Path) -> dict[str, Any]:
    start = time.perf_counter()
    cfg = our_config(variant, args, seed)
    tr = Trainer(cfg, run_dir, progress_bar=sys.stderr.isatty())
    earlier = 0.0  # the epochs' wall time before this process (a resumed or extended run)
    if (run_dir / CHECKPOINT).is_file():
        try:  # a run interrupted mid-way (a killed sweep worker) resumes from its checkpoint ...
            tr.restore()
            earlier = float(sum(r["wall_seconds"] for r in tr.state.metrics))
        except ConfigError:  # ... unless it was made with other settings: then it starts again
            clear_folder(run_dir)
            tr = Trainer(cfg, run_dir, progress_bar=sys.stderr.isatty())
    tr.run()
    m = tr.state.metrics
    out = {"wall_seconds": earlier + time.perf_counter() - start,
           "curve": [(r["env_steps"], r["eval_success_rate"]) for r in m],
           "detour_curve": [(r["env_steps"], r.get("eval_success_detour")) for r in m],
           "values": [{"env_steps": r["env_steps"], "values": r.get("values")} for r in m]}
    out.update(alternate_records(m))  # the same evaluations another way (escapes, the average)
    if m and "eval_detour_set_success_rate" in m[-1]:  # the around-the-wall set, at every evaluation
        out["detour_set_curve"] = [(r["env_steps"], r["eval_detour_set_success_rate"]) for r in m]
    return out


def detour_rate(adapter, success: np.ndarray, starts: np.ndarray, goals: np.ndarray) -> float | None:
    """Success on the evaluation pairs that must go around a wall (None on open grids)."""
    detour = adapter.detour(starts, goals)
    return float(success[detour].mean()) if detour.any() else None


def sb3_options(args, variant: str) -> dict[str, Any]:
    """The settings an SB3 agent gets beyond the shared ones (JSON-able, recorded with each run): our
    update schedule, replay capacity and layer sizes, and for TD3 Gaussian action noise with our
    exploration σ (SB3's TD3 explores with no noise by default; SAC explores through its entropy, and
    so does TQC, whose quantile critics keep sb3-contrib's defaults: 2 critics of 25 quantiles, the top
    2 per critic dropped from the target)."""
    cfg = preset_config(args.preset, env=args.env)
    opts: dict[str, Any] = {**sb3_schedule(args.updates_per_step), "buffer_size": cfg.replay_capacity,
                            "net_arch": {"pi": [cfg.net.hidden] * cfg.net.actor_layers,
                                         "qf": [cfg.net.hidden] * cfg.net.critic_layers}}
    if variant == "sb3-td3+her":
        opts["action_noise_std"] = cfg.explore.exploration_noise
    if args.sb3_continuing:
        opts["continuing_task"] = True
    return opts


def run_sb3(variant: str, args, seed: int, run_dir: Path, settings: dict[str, Any]) -> dict[str, Any]:
    """Train SB3's ``variant`` for ``seed``, scored on the fixed evaluation set every ``--eval-every`` env
    steps; after each evaluation its state goes to ``run_dir/sb3_checkpoint.pt``
    (:mod:`coe_mj.experiments.sb3_resume`), from which a rerun with the same ``settings`` resumes."""
    from stable_baselines3 import SAC, TD3, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    cfg = preset_config(args.preset, env=args.env, seed=seed, her="future")
    adapter = make_adapter(args.env)
    opts = sb3_options(args, variant)
    # SB3's HerReplayBuffer keeps a relabelled transition's stored done; on an episodic PointMaze it
    # then bootstraps through relabelled successes, so its users train on the continuing task
    # (Fetch: its native task, never terminal, is how SB3's users run it, so SB3 always gets that there)
    if args.env in FETCH_IDS:
        env = adapter.make_env(episodic=False)
    else:
        env = adapter.make_env(**({"continuing_task": True} if opts.get("continuing_task") else {}))
    if variant == "sb3-tqc+her":  # sb3-contrib's (run() checks it is there); its defaults beyond these
        from sb3_contrib import TQC as cls
    else:
        cls = TD3 if variant == "sb3-td3+her" else SAC
    extra = {}
    if "action_noise_std" in opts:
        n = env.action_space.shape[0]
        extra["action_noise"] = NormalActionNoise(np.zeros(n), np.full(n, opts["action_noise_std"]))
    model = cls("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"n_sampled_goal": cfg.her_k, "goal_selection_strategy": "future"},
                learning_rate=cfg.net.lr_critic, batch_size=cfg.batch_size, gamma=cfg.gamma, tau=cfg.tau,
                learning_starts=cfg.exploration_steps, seed=seed, device="cpu",
                train_freq=opts["train_freq"], gradient_steps=opts["gradient_steps"],
                buffer_size=opts["buffer_size"], policy_kwargs={"net_arch": opts["net_arch"]}, **extra)
    # SB3 otherwise makes a logger of its own at every learn(), and with it an empty folder in the
    # temporary folder (tempdir/SB3-<date>) that nothing removes; the curve is this run's record
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
    eval_batch = adapter.make_batch(cfg.eval_episodes)

    act = sb3_act(model, adapter)
    ckpt = run_dir / SB3_CHECKPOINT
    saved = resume_sb3(ckpt, model, settings)
    if saved is None:  # a run made with other settings, or none: start again
        run_dir.mkdir(parents=True, exist_ok=True)
        clear_folder(run_dir)
        saved = {"curve": [], "detour_curve": [], "env_steps": 0, "wall_seconds": 0.0}
    else:
        print(f"  {variant} seed {seed}: resuming at {saved['env_steps']} env steps from {ckpt}", flush=True)
    curve, detour, done = saved["curve"], saved["detour_curve"], saved["env_steps"]
    start = time.perf_counter()

    def wall() -> float:  # this run's wall time, across its resumes
        return saved["wall_seconds"] + time.perf_counter() - start

    for k in range(len(curve), n_evals(cfg, args)):
        chunk = cfg.exploration_steps + args.eval_every if k == 0 else args.eval_every
        model.learn(total_timesteps=chunk, reset_num_timesteps=k == 0, progress_bar=False)
        done += chunk
        success, starts, goals = run_fixed_set(adapter, eval_batch, act)
        curve.append((done, float(success.mean())))
        detour.append((done, detour_rate(adapter, success, starts, goals)))
        save_sb3(ckpt, model, settings, {"curve": curve, "detour_curve": detour, "env_steps": done,
                                         "wall_seconds": wall()})
        print(f"  {variant} seed {seed}: {done} steps, eval {curve[-1][1]:.2f}", flush=True)
    result = {"curve": curve, "detour_curve": detour, "wall_seconds": wall()}
    return result | ({"resumed_at_env_steps": saved["env_steps"]} if saved["env_steps"] else {})


def run_dir_of(out: Path, v: str, seed: int) -> Path:
    """The folder of variant ``v``'s run for ``seed`` in the comparison folder ``out``."""
    return out / "runs" / f"{v}-seed{seed}"


def run_or_reuse(v: str, args, seed: int, settings: dict[str, Any]) -> dict[str, Any]:
    """Run variant ``v`` for ``seed`` and save its record (curve, settings, wall time, git revision) as
    ``OUT/runs/V-seedS/curve.json``; a record saved earlier with the same settings is reused instead, so
    an interrupted comparison resumes run by run."""
    run_dir = run_dir_of(args.out, v, seed)
    path = run_dir / "curve.json"
    if path.exists():
        saved = json.loads(path.read_text())
        if saved["settings"] == settings:
            print(f"  {run_dir.name}: finished earlier, reusing {path}", flush=True)
            return saved
    with folder_lock(run_dir, f"coe-mj compare's run {run_dir.name}"):  # one writer per run folder
        result = (run_sb3(v, args, seed, run_dir, settings) if v in SB3 else run_ours(v, args, seed, run_dir))
        # both count a resumed run's wall time across its resumes (ours from its epochs' record)
        record = {"settings": settings, "wall_seconds": result.pop("wall_seconds"), **result, **provenance()}
        atomic_write_json(path, record)
    return record


def run_settings_of(v: str, args, settings: dict[str, Any]) -> dict[str, Any]:
    """What a run of ``v`` is reused by: the shared settings, our variant's overrides or SB3's options."""
    if v in SB3:
        return {**settings, "sb3": sb3_options(args, v)}
    overrides = ours(v)[1]
    return {**settings, "overrides": overrides} if overrides else settings


def job_of(v: str, seed: int, args, settings: dict[str, Any]) -> Job:
    """Variant ``v``, ``seed`` as a sweep job (:mod:`coe_mj.experiments.sweep`): a call of
    :func:`job_entry` in a worker, done when its ``curve.json`` holds these settings."""
    plain = {k: str(x) if isinstance(x, Path) else x for k, x in vars(args).items() if not callable(x)}
    run_settings = run_settings_of(v, args, settings)
    return Job(f"{v}-seed{seed}", run_dir_of(args.out, v, seed), {},
               call={"module": "coe_mj.experiments.compare",
                     "function": "job_entry", "done_file": "curve.json", "done_settings": run_settings,
                     "kwargs": {"variant": v, "seed": seed, "args": plain, "settings": run_settings}})


def job_entry(run_dir: str, variant: str, seed: int, args: dict[str, Any], settings: dict[str, Any]) -> dict:
    """A sweep worker's side of :func:`job_of`: the run, its record saved as ``curve.json``."""
    ns = argparse.Namespace(**{**args, "out": Path(args["out"])})
    record = run_or_reuse(variant, ns, seed, settings)
    return {"final_success": record["curve"][-1][1]}


def summarise(curves: list[list[tuple[int, float]]], runs: list[dict[str, Any]]) -> dict[str, Any]:
    walls = [r["wall_seconds"] for r in runs]
    detour = [r.get("final_detour_success") for r in runs]
    known = [d for d in detour if d is not None]
    return {"final_success_mean": float(np.mean([c[-1][1] for c in curves])),
            "final_last3_per_seed": [last_three(c) for c in curves],
            "final_last3_mean": float(np.mean([last_three(c) for c in curves])),
            **detour_set_summary(runs),
            "final_detour_success_per_seed": detour,
            "final_detour_success_mean": float(np.mean(known)) if known else None,
            "min_after_90": [min_after(c, 0.9) for c in curves],
            "final_success_per_seed": [c[-1][1] for c in curves],
            "mean_over_evals": float(np.mean([np.mean([v for _, v in c]) for c in curves])),
            "steps_to_50": [steps_to(c, 0.5) for c in curves],
            "steps_to_90": [steps_to(c, 0.9) for c in curves],
            "wall_seconds_mean": None if None in walls else float(np.mean(walls)),
            **{k: v for kind in ALTERNATES for k, v in alternate_summary(runs, kind).items()}}


def recorded_runs(args: argparse.Namespace, settings: dict[str, Any]
                  ) -> dict[tuple[str, int], tuple[list[tuple[int, float]], dict[str, Any]]]:
    """``--keep-recorded``: the runs ``OUT/her.json`` records, as ``(variant, seed) → (curve, run
    entry)``, where it was written by a comparison with these ``settings`` (env, preset, budget,
    evaluation interval, updates per env step and ``--set``, read from its recorded command); {} without
    one; a ``her.json`` made with other settings is a :class:`ConfigError` (its runs are not these)."""
    path = args.out / "her.json"
    if not path.is_file():
        return {}
    d = json.loads(path.read_text())
    words = shlex.split(d.get("command", ""))
    parser = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    add_arguments(parser)
    try:
        then = parser.parse_args(words[words.index("compare") + 1:])
    except (ValueError, argparse.ArgumentError, SystemExit):
        raise ConfigError(f"--keep-recorded: cannot read the command recorded in {str(path)!r}: "
                          f"{d.get('command')!r}") from None
    was = {"env": then.env, "preset": then.preset, "steps": then.steps, "eval_every": then.eval_every,
           "updates_per_step": d.get("updates_per_step"), "set": sorted(then.set)}
    now = {**{k: settings[k] for k in ("env", "preset", "steps", "eval_every", "updates_per_step")},
           "set": sorted(settings["set"])}
    if was != now:
        differ = ", ".join(f"{k} {was[k]!r} there, {now[k]!r} here" for k in now if was[k] != now[k])
        raise ConfigError(f"--keep-recorded: {str(path)!r} was written with other settings ({differ})")
    return {(v, int(entry["seed"])): ([tuple(p) for p in curve], entry)
            for v, entries in d["runs"].items() for entry, curve in zip(entries, d["curves"][v], strict=True)}


def last_three(curve: list[tuple[int, float]]) -> float:
    """The mean of a curve's last three evaluations (OGBench's final: one noisy evaluation does not
    decide it); of all of them where it has fewer."""
    return float(np.mean([v for _, v in curve[-3:]]))


def detour_set_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Where every run scored the around-the-wall set (``detour_set_pairs``): its final and the mean of
    its last three evaluations, per seed and mean; else {}."""
    if not runs or any("detour_set_curve" not in r for r in runs):
        return {}
    curves = [[tuple(p) for p in r["detour_set_curve"]] for r in runs]
    return {"detour_set_final_per_seed": [c[-1][1] for c in curves],
            "detour_set_final_mean": float(np.mean([c[-1][1] for c in curves])),
            "detour_set_last3_per_seed": [last_three(c) for c in curves],
            "detour_set_last3_mean": float(np.mean([last_three(c) for c in curves]))}


#: the same evaluations of a run another way, beside the plain ones: the key prefix of their curves and
#: numbers → (the experimental field that turns them on, the table's words, the plot's label and line)
ALTERNATES = {
    "escape": ("eval_stall_escape_steps", "with act-time stall escapes", "with stall escapes", "--"),
    "average": ("eval_actor_average_updates", "with the averaged actor, a moving average of its weights",
                "averaged actor", "-."),
}
#: the curves a run records of its :data:`ALTERNATES` evaluations
ALTERNATE_KEYS = tuple(f"{kind}_{c}" for kind in ALTERNATES for c in ("curve", "detour_set_curve"))


def alternate_records(metrics: list[dict[str, Any]]) -> dict[str, list[tuple[int, float]]]:
    """The :data:`ALTERNATE_KEYS` curves of a run's epochs (its ``metrics.jsonl``), those it logged in
    every epoch: ``{kind}_curve`` from ``eval_{kind}_success_rate`` and ``{kind}_detour_set_curve`` from
    ``eval_{kind}_detour_set_success_rate``."""
    out = {}
    for kind in ALTERNATES:
        for curve, key in (("curve", f"eval_{kind}_success_rate"),
                           ("detour_set_curve", f"eval_{kind}_detour_set_success_rate")):
            if metrics and all(key in r for r in metrics):
                out[f"{kind}_{curve}"] = [(r["env_steps"], r[key]) for r in metrics]
    return out


def alternate_curves(runs: list[dict[str, Any]], kind: str, curve: str = "curve"
                     ) -> list[list[tuple[int, float]]] | None:
    """The runs' ``{kind}_{curve}`` (:data:`ALTERNATES`; ``curve`` or ``detour_set_curve``), if every run
    of the variant has one; else None."""
    if not runs or any(f"{kind}_{curve}" not in r for r in runs):
        return None
    return [[tuple(p) for p in r[f"{kind}_{curve}"]] for r in runs]


def alternate_summary(runs: list[dict[str, Any]], kind: str) -> dict[str, Any]:
    """Where every run of the variant was also evaluated the ``kind`` way (:data:`ALTERNATES`): those
    evaluations' final success, lowest after 90%, steps to 90% and last three, and where they scored
    the around-the-wall set its last three, as ``{kind}_*``; else {}."""
    curves = alternate_curves(runs, kind)
    if curves is None:
        return {}
    out = {f"{kind}_final_success_per_seed": [c[-1][1] for c in curves],
           f"{kind}_final_success_mean": float(np.mean([c[-1][1] for c in curves])),
           f"{kind}_min_after_90": [min_after(c, 0.9) for c in curves],
           f"{kind}_steps_to_90": [steps_to(c, 0.9) for c in curves],
           f"{kind}_final_last3_per_seed": [last_three(c) for c in curves],
           f"{kind}_final_last3_mean": float(np.mean([last_three(c) for c in curves]))}
    walled = alternate_curves(runs, kind, "detour_set_curve")
    if walled is not None:
        out[f"{kind}_detour_set_last3_per_seed"] = [last_three(c) for c in walled]
        out[f"{kind}_detour_set_last3_mean"] = float(np.mean([last_three(c) for c in walled]))
    return out


def alternate_markdown(rows: dict[str, dict[str, Any]], kind: str) -> list[str]:
    """The table of the variants evaluated the ``kind`` way too (:func:`alternate_summary`); the columns
    of the last three only where every such row has them; [] where none was."""
    field, words, _, _ = ALTERNATES[kind]
    done = {v: r for v, r in rows.items() if f"{kind}_final_success_mean" in r}
    if not done:
        return []
    extra = [(f"{kind}_final_last3_mean", "last 3 (mean)"),
             (f"{kind}_detour_set_last3_mean", "around-the-wall set, last 3 (mean)")]
    extra = [(k, title) for k, title in extra if all(k in r for r in done.values())]
    md = ["", f"The same evaluations {words} (`{field}`):", "",
          "| variant | final success (mean) | per seed | env steps to 90% | lowest after 90% |"
          + "".join(f" {title} |" for _, title in extra),
          "| --- | ---: | --- | --- | --- |" + " ---: |" * len(extra)]
    for v, r in done.items():
        cells = [f"{r[f'{kind}_final_success_mean']:.2f}", per_seed(r[f"{kind}_final_success_per_seed"]),
                 per_seed(r[f"{kind}_steps_to_90"], "{:,}"), per_seed(r[f"{kind}_min_after_90"]),
                 *(f"{r[k]:.2f}" for k, _ in extra)]
        md.append(f"| {v} | " + " | ".join(cells) + " |")
    return md


def per_seed(values: list, spec: str = "{:.2f}") -> str:
    """Per-seed values for a table cell: ``0.98, 1.00``; ``—`` for a seed without one (never reached)."""
    return ", ".join("—" if x is None else spec.format(x) for x in values)


def summary_markdown(rows: dict[str, dict[str, Any]], straight: float | None,
                     oracle: dict[str, float] | None = None) -> list[str]:
    """The comparison's table (one row per variant: final success, around the wall, env steps to 50% and
    90%, minutes per run) and the straight push's reference, as markdown lines (``her.md`` and the docs'
    results pages, from ``her.json``)."""
    md = ["| variant | final success (mean) | per seed | around-the-wall pairs, final (mean) "
          "| mean over evaluations | env steps to 50% | env steps to 90% | lowest after 90% "
          "| minutes per run |",
          "| --- | ---: | --- | ---: | ---: | --- | --- | --- | ---: |"]
    for v, r in rows.items():
        wall = "—" if r["wall_seconds_mean"] is None else f"{r['wall_seconds_mean'] / 60:.1f}"
        det = "—" if r.get("final_detour_success_mean") is None else f"{r['final_detour_success_mean']:.2f}"
        lowest = per_seed(r["min_after_90"]) if "min_after_90" in r else "—"
        md.append(f"| {v} | {r['final_success_mean']:.2f} | {per_seed(r['final_success_per_seed'])} | "
                  f"{det} | {r['mean_over_evals']:.2f} | {per_seed(r['steps_to_50'], '{:,}')} | "
                  f"{per_seed(r['steps_to_90'], '{:,}')} | {lowest} | {wall} |")
    walled = {v: r for v, r in rows.items() if "detour_set_final_mean" in r}
    if walled or any("final_last3_mean" in r for r in rows.values()):
        md += ["", "Finals as the mean of the last three evaluations (OGBench's convention), on the fixed "
                   "set and on the around-the-wall set (`detour_set_pairs` pairs that must go around a "
                   "wall):", "",
               "| variant | fixed set, last 3 (mean) | per seed | around-the-wall set, final (mean) "
               "| around-the-wall set, last 3 (mean) | per seed |",
               "| --- | ---: | --- | ---: | ---: | --- |"]
        for v, r in rows.items():
            if "final_last3_mean" not in r:
                continue
            per = per_seed(r["final_last3_per_seed"])
            if v in walled:
                wper = per_seed(r["detour_set_last3_per_seed"])
                wall_cells = f"{r['detour_set_final_mean']:.2f} | {r['detour_set_last3_mean']:.2f} | {wper}"
            else:
                wall_cells = "— | — | —"
            md.append(f"| {v} | {r['final_last3_mean']:.2f} | {per} | {wall_cells} |")
    for kind in ALTERNATES:
        md += alternate_markdown(rows, kind)
    if straight is not None:
        md += ["", f"Reference, no learning: pushing straight at the goal succeeds on {straight:.2f} of the "
                   f"same evaluation set."]
    if oracle is not None:
        md += ["", f"Ceiling: a controller that knows the maze (`coe-mj evaluate --policy oracle`) "
                   f"succeeds on {oracle['fixed_set']:.2f} of the fixed set and "
                   f"{oracle['detour_set']:.2f} of the around-the-wall set."]
    return md


def rank(curve: list[tuple[int, float]]) -> tuple[float, float]:
    """How runs are ranked for the video: final success, then the mean over evaluations."""
    return curve[-1][1], float(np.mean([v for _, v in curve]))


def best_video(curves: dict[str, list[list[tuple[int, float]]]], runs: dict[str, list[dict[str, Any]]],
               args) -> dict[str, Any] | None:
    """An mp4 of the best COE-DDPG+HER run's final policy (over the COE variants compared), its
    Generator subgoals drawn; DDPG+HER's best when no COE variant ran. Only runs whose folder is here
    (not those ``--keep-recorded`` kept) can be filmed."""
    from coe_mj.training.video import record_video

    def folder(v: str, i: int) -> Path:
        return run_dir_of(args.out, v, runs[v][i]["seed"])

    here = {v: [i for i in range(len(curves[v])) if folder(v, i).is_dir()]
            for v in curves if v not in SB3 and curves.get(v)}
    ran = [v for v, seeds in here.items() if seeds]
    coe = [v for v in ran if ours(v)[0] == "coe-ddpg"]
    pool = coe or ran
    if not pool:
        return None
    variant, i = max(((v, i) for v in pool for i in here[v]), key=lambda vi: rank(curves[vi[0]][vi[1]]))
    seed = runs[variant][i]["seed"]
    out = args.out / ("coe_ddpg_her_best.mp4" if coe else "ddpg_her_best.mp4")
    summary = record_video(args.env, str(folder(variant, i)), args.video_episodes, out, seed=EVAL_SEED,
                           progress=sys.stderr.isatty())
    return {**summary, "variant": variant, "seed": seed}


def steps_to(curve: list[tuple[int, float]], level: float) -> int | None:
    return next((s for s, r in curve if r >= level), None)


def min_after(curve: list[tuple[int, float]], level: float) -> float | None:
    """The lowest evaluation once ``level`` was first reached (None if never): the size of the dips."""
    first = next((i for i, (_, r) in enumerate(curve) if r >= level), None)
    return None if first is None else float(min(r for _, r in curve[first:]))


def straight_line_success(args) -> float | None:
    """A reference that learns nothing: push straight at the goal at full speed (the adapter's
    ``straight_action``; None where the action does not move the goal, e.g. FetchPush), on the same
    evaluation set. On a maze it fails exactly where a wall is in the way."""
    cfg = preset_config(args.preset, env=args.env)
    adapter = make_adapter(args.env)
    if not adapter.action_moves_goal:
        return None
    return evaluate_fixed_set(adapter, adapter.make_batch(cfg.eval_episodes), adapter.straight_action)


def oracle_success(args) -> dict[str, float] | None:
    """The ceiling (:class:`envs.oracle.MazeOracle`, a PD controller along the maze geodesic) on the
    fixed evaluation set and on the around-the-wall set; None off the mazes."""
    cfg = preset_config(args.preset, env=args.env)
    adapter = make_adapter(args.env)
    if adapter.free_cells is None:
        return None
    from envs.oracle import MazeOracle
    from envs.pair_sets import detour_pairs

    oracle = MazeOracle(adapter)
    walled = run_fixed_set(adapter, adapter.make_batch(cfg.detour_set_pairs), oracle,
                           pairs=detour_pairs(adapter, cfg.detour_set_pairs))[0]
    return {"fixed_set": evaluate_fixed_set(adapter, adapter.make_batch(cfg.eval_episodes), oracle),
            "detour_set": float(walled.mean())}


def plot(curves: dict[str, list[list[tuple[int, float]]]], path: Path, title: str,
         reference: float | None = None,
         alternates: dict[str, dict[str, list[list[tuple[int, float]]]]] | None = None,
         ceiling: float | None = None) -> None:
    """Mean and min-max over seeds of each variant's evaluation success, with the straight push; a
    variant in ``alternates[kind]`` (its runs' ``{kind}_curve``, :data:`ALTERNATES`) also has its mean
    evaluated that way, in its colour (escapes dashed, the averaged actor dash-dotted)."""
    from coe_mj.training.plots import colour, pyplot, save_png

    def mean_of(runs):
        n = min(len(r) for r in runs)
        return (np.array([s for s, _ in runs[0][:n]]), np.array([[v for _, v in r[:n]] for r in runs]))

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=90)
    for name, runs in curves.items():
        if not runs:
            continue
        x, y = mean_of(runs)
        (line,) = ax.plot(x, y.mean(0), label=f"{name} (n={len(runs)})", color=colour(name))
        ax.fill_between(x, y.min(0), y.max(0), alpha=0.2, color=line.get_color())
        for kind, (_, _, label, style) in ALTERNATES.items():
            if (other := (alternates or {}).get(kind, {}).get(name)):
                x, y = mean_of(other)
                ax.plot(x, y.mean(0), ls=style, color=line.get_color(), label=f"{name}, {label}")
    if reference is not None:
        ax.axhline(reference, color="0.4", ls="--", lw=1, label="straight at the goal (no learning)")
    if ceiling is not None:
        ax.axhline(ceiling, color="0.1", ls=":", lw=1.2, label="oracle (knows the maze)")
    ax.set(xlabel="env steps", ylabel="success on the fixed evaluation set", ylim=(-0.03, 1.03), title=title)
    ax.legend(fontsize=8)
    save_png(fig, path)
    plt.close(fig)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj compare``."""
    ap.add_argument("--env", default="PointMaze_UMaze-v3")
    ap.add_argument("--preset", default="fast", choices=("smoke", "fast", "paper"))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--report-reps", type=int, default=2000, help="bootstrap draws of the rliable summary")
    ap.add_argument("--seed-start", type=int, default=0,
                    help="first seed (default 0): seeds S..S+N-1; a later call over more seeds reuses the "
                         "finished runs")
    ap.add_argument("--max-parallel", type=int, default=None,
                    help="runs at once on the local Ray (default: one per CPU)")
    ap.add_argument("--steps", type=int, default=120_000, help="env-step budget per run")
    ap.add_argument("--eval-every", type=int, default=6_000, help="env steps between evaluations")
    ap.add_argument("--updates-per-step", type=float, default=None,
                    help="gradient updates per env step for every agent (default: the preset's ratio)")
    ap.add_argument("--variants", default=",".join(DEFAULT_VARIANTS),
                    help="comma-separated: our variants with HER, SB3's sb3-td3+her and sb3-sac+her, "
                         "sb3-contrib's sb3-tqc+her, or a user agent package.module:Class+her (default: "
                         "DDPG+HER, the best COE form, QRL, MRN, CRL, TRL and SB3's TD3 and SAC)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="config override for our agents")
    ap.add_argument("--sb3-continuing", action="store_true",
                    help="train SB3's agents on PointMaze's default continuing task (reaching the goal never "
                         "ends an episode), as its users do; scored on the same episodic evaluation set")
    ap.add_argument("--video-episodes", type=int, default=3,
                    help="episodes in the video of the best COE-DDPG+HER run (0: no video)")
    ap.add_argument("--summarise-only", action="store_true",
                    help="write the outputs from the runs finished so far, running none: each variant "
                         "with its finished seeds, the others listed as missing (a comparison still "
                         "running, or stopped half-way)")
    ap.add_argument("--keep-recorded", action="store_true",
                    help="with --summarise-only: also keep the runs OUT/her.json records whose run folders "
                         "are gone, where it was written with the same settings (seeds added later to a "
                         "committed comparison)")
    ap.add_argument("--out", type=Path, default=Path("results/her_umaze"))


def run(args: argparse.Namespace) -> int:
    """``coe-mj compare``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    variants = [v for v in args.variants.split(",") if v]
    errors = [f"unknown --variants {v!r}; variants: {', '.join([*our_variants(), *SB3])}, or a user agent "
              f"package.module:Class+her" for v in variants if v not in SB3 and ours(v) is None]
    if "sb3-tqc+her" in variants and importlib.util.find_spec("sb3_contrib") is None:
        errors.append("--variants sb3-tqc+her needs sb3-contrib, which is not installed "
                      "(pip install -e '.[sb3]')")
    errors += [f"{flag} must be >= {low}, got {value}" for flag, value, low in (
        ("--seeds", args.seeds, 1), ("--seed-start", args.seed_start, 0), ("--steps", args.steps, 1),
        ("--eval-every", args.eval_every, 1),
        ("--video-episodes", args.video_episodes, 0)) if value < low]
    ups = args.updates_per_step
    if ups is not None and not (math.isfinite(ups) and ups > 0):
        errors.append(f"--updates-per-step must be a finite number > 0, got {args.updates_per_step}")
    if errors:
        raise ConfigError("; ".join(errors))
    if args.updates_per_step is None:
        args.updates_per_step = preset_updates_per_step(args)
    prov = provenance()  # at the start: the code that runs is the code loaded now
    with folder_lock(args.out, "coe-mj compare"):  # one writer per output folder
        curves: dict[str, list[list[tuple[int, float]]]] = {v: [] for v in variants}
        runs: dict[str, list[dict[str, Any]]] = {v: [] for v in variants}  # which code made each run
        settings = {"env": args.env, "preset": args.preset, "steps": args.steps,
                    "eval_every": args.eval_every,
                    "updates_per_step": args.updates_per_step, "set": args.set}
        seeds = range(args.seed_start, args.seed_start + args.seeds)
        jobs = {(v, seed): job_of(v, seed, args, settings) for seed in seeds for v in variants}
        recorded: dict[tuple[str, int], tuple[list[tuple[int, float]], dict[str, Any]]] = {}
        if args.keep_recorded and not args.summarise_only:
            raise ConfigError("--keep-recorded goes with --summarise-only (it keeps runs it cannot rerun)")
        if args.summarise_only:  # the runs finished so far; nothing is run
            done = {k for k, job in jobs.items() if job_done(job)}
            if args.keep_recorded:
                recorded = {k: r for k, r in recorded_runs(args, settings).items()
                            if k in jobs and k not in done}
            missing = [k for k in jobs if k not in done and k not in recorded]
            variants = [v for v in variants if any((v, s) not in missing for s in seeds)]
            if not variants:
                raise ConfigError(f"--summarise-only: no run in {str(args.out)!r} is finished with these "
                                  f"settings")
        else:
            states = run_jobs(list(jobs.values()), args.out, {"kind": "compare_her", **settings},
                              max_parallel=args.max_parallel, progress=sys.stderr.isatty(), adopt=True)
            failed = {k: s["error"] for k, s in states.items() if s["state"] != "done"}
            if failed:
                print(f"coe-mj compare: jobs failed: {failed}", file=sys.stderr)
                return 1
            missing = []
        curves, runs = {v: curves[v] for v in variants}, {v: runs[v] for v in variants}
        for seed in seeds:
            for v in variants:
                if (v, seed) in missing:
                    continue
                if (v, seed) in recorded:
                    curve, entry = recorded[v, seed]
                    curves[v].append(curve)
                    runs[v].append(entry)
                    continue
                record = json.loads((jobs[v, seed].run_dir / "curve.json").read_text())
                if not any(k in record for k in ALTERNATE_KEYS):  # a record written before compare kept them
                    record.update(alternate_records(read_metrics(jobs[v, seed].run_dir)))
                curves[v].append([tuple(p) for p in record["curve"]])
                detour = record.get("detour_curve") or [(None, None)]
                runs[v].append({"seed": seed, "git_revision": record["git_revision"],
                                "wall_seconds": record.get("wall_seconds"),
                                "final_detour_success": detour[-1][1],
                                **{k: record[k] for k in ("detour_set_curve", *ALTERNATE_KEYS)
                                   if k in record}})
        rows = {v: summarise(curves[v], runs[v]) for v in variants}
        video = best_video(curves, runs, args) if args.video_episodes > 0 else None
        straight = straight_line_success(args)
        oracle = oracle_success(args)
        atomic_write_json(args.out / "her.json", {"env": args.env, "steps": args.steps,
                                                  "eval_every": args.eval_every,
                                                  "updates_per_step": args.updates_per_step,
                                                  "sb3_schedule": sb3_schedule(args.updates_per_step),
                                                  "curves": curves, "runs": runs, "summary": rows,
                                                  "straight_line_success": straight,
                                                  "oracle_success": oracle,
                                                  "video": video,
                                                  "missing_runs": [jobs[k].id for k in missing],
                                                  "recorded_runs": [jobs[k].id for k in recorded], **prov})
        md = summary_markdown(rows, straight, oracle)
        if missing:
            md += ["", f"Partial (`--summarise-only`): {len(missing)} of {len(jobs)} runs were not finished "
                       f"when this was written: {', '.join(jobs[k].id for k in missing)}."]
        if recorded:
            md += ["", f"Kept from this folder's earlier `her.json` (`--keep-recorded`; their run folders "
                       f"are not here): {', '.join(jobs[k].id for k in recorded)}."]
        if video:
            md += ["", f"Video: `{Path(video['out']).name}`, {video['variant']} seed {video['seed']} "
                       f"(the best run), {video['successes']}/{video['episodes']} episodes reached the goal."]
        # the same curves as the field reports them (coe_mj.experiments.report, rliable), SB3's runs included
        from coe_mj.experiments.report import build_report, runs_from_curves
        from coe_mj.experiments.report import markdown as report_markdown

        # DDPG+HER, then its twin-critic form and TQC+HER, the strongest HER baseline compared here, then
        # the field's composition-aware agents: every variant's probability of improvement over each
        base = [v for v in ("ddpg+her", "ddpg-twin+her", "sb3-tqc+her", *FIELD) if v in variants]
        report = build_report([], args.out, baseline=base, reps=args.report_reps, stem="her_report",
                              runs=runs_from_curves(args.env, curves, args.eval_every, name=str(args.out)))
        md += ["", "## As the field reports it (rliable)", "", report_markdown(report).split("\nMade by")[0]]
        md += ["", f"Made by `{prov['command']}`."]
        atomic_write_bytes(args.out / "her.md", ("\n".join(md) + "\n").encode())
        others = {kind: {v: c for v in variants if (c := alternate_curves(runs[v], kind)) is not None}
                  for kind in ALTERNATES}
        plot(curves, args.out / "her_curves.png", f"{args.env}: success vs env steps", straight, others,
             None if oracle is None else oracle["fixed_set"])
        print("\n".join(md))
        return 0
