"""Any policy on an env's evaluation protocol (``coe-mj evaluate``): the numbers a training run logs.

    .venv/bin/coe-mj evaluate --env PointMaze_UMaze-v3 --policy straight --json runs/straight.json
    .venv/bin/coe-mj evaluate --env PointMaze_UMaze-v3 --policy results/her_umaze_twin/runs/ddpg+her-seed0
    .venv/bin/coe-mj evaluate --env PointMaze_UMaze-v3 --policy mypkg.policies:make_policy
    .venv/bin/coe-mj evaluate --env PointMaze_UMaze-v3 --policy td3.zip --trusted

The protocol (:func:`coe_mj.training.trainer.run_fixed_set`): the env's fixed evaluation set, slot i
reset with seed ``EVAL_SEED + i`` (the same start-goal pairs and noise for every policy and run), one
episode per slot with the policy as given (a trained agent acts deterministically). It reports
(:func:`coe_mj.training.trainer.fixed_set_metrics`) the success rate, the success by bucket of true
distance (:mod:`envs.distances`), on the pairs that must go around a wall, and the mean steps of the
successful episodes, and in ``--json`` each pair's success with its true steps and detour flag (the
same pairs in the same order for every policy, so two policies' failures can be matched pair by pair);
and beside them the same numbers for the straight push (full force straight at
the goal, no learning), where an action moves the goal.

A policy ``P`` is one of:

* a training run folder (or its ``checkpoint.pt``): the agent of its last epoch;
* a stable-baselines3 model ``.zip`` (TD3, SAC, DDPG, PPO, A2C, DQN). SB3's ``load`` unpickles parts of
  the file, which runs any code a crafted file carries, so it needs ``--trusted``;
* ``random`` (uniform on the action box, seeded by ``--seed``) or ``straight``;
* ``package.module:name``: a callable ``policy(obs) -> action`` with ``obs`` the GoalEnv dict
  (``observation``: the adapter's state, ``achieved_goal``, ``desired_goal``; for every env but AntMaze
  that is the env's own observation), or a factory, a class or a function of no arguments, that
  returns one. The module is imported as it is, or else from the current folder.

``--planner`` (a run folder only) scores the run's agent acting through the landmark planner
(:mod:`agents.planner`: Search on the Replay Buffer over the agent's own learned distances), its
landmarks drawn from the checkpoint's replay buffer as the run's own last planned evaluation would draw
them, its settings the run's ``planner_*`` fields with ``--set planner_KEY=VALUE`` on top; the actor
alone is scored beside it on the same pairs.

    .venv/bin/coe-mj evaluate --env PointMaze_Large-v3 --policy results/her_large_field/runs/qrl+her-seed3 \
        --planner --set planner_landmarks=50
"""

from __future__ import annotations

import argparse
import inspect
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from agents.protocol import import_user_module
from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_json, provenance

Act = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: the module of an SB3 model's policy class, as its ``.zip`` names it, and the algorithm that loads it
#: (TQC: sb3-contrib's)
SB3_ALGOS = {"td3": "TD3", "sac": "SAC", "ddpg": "TD3", "ppo": "PPO", "a2c": "A2C", "dqn": "DQN",
             "tqc": "TQC"}


def goal_obs(adapter, states: np.ndarray, goals: np.ndarray) -> dict[str, np.ndarray]:
    """The GoalEnv dict observation of adapter states and goals (what SB3's policies and a user's
    ``policy(obs)`` read)."""
    return {"observation": states, "achieved_goal": adapter.state_to_goal(states), "desired_goal": goals}


def sb3_act(model, adapter) -> Act:
    """A stable-baselines3 model as ``act(states, goals)``: its deterministic action."""
    def act(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        return model.predict(goal_obs(adapter, states, goals), deterministic=True)[0]

    return act


def load_sb3(path: Path, trusted: bool):
    """The SB3 model in ``path``; the algorithm is read from the file's JSON part before anything is
    unpickled, and loading needs ``trusted``."""
    if not trusted:
        raise ConfigError(f"--policy {str(path)!r} is a stable-baselines3 model: SB3's load unpickles parts "
                          f"of it, which runs any code the file carries; add --trusted if you made it or "
                          f"trust who did")
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        module = data["policy_class"]["__module__"]
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError) as e:
        raise ConfigError(f"--policy {str(path)!r} is not a stable-baselines3 model .zip "
                          f"({type(e).__name__}: "
                          f"{e})") from None
    name = next((SB3_ALGOS[k] for k in SB3_ALGOS if f".{k}." in f".{module}."), None)
    if name is None:
        raise ConfigError(f"--policy {str(path)!r}: its policy class comes from {module!r}; supported: "
                          f"{', '.join(sorted(set(SB3_ALGOS.values())))}")
    if name == "TQC":  # sb3-contrib's
        import sb3_contrib as library
    else:
        import stable_baselines3 as library
    return getattr(library, name).load(str(path), device="cpu")


def load_callable(spec: str, adapter) -> Act:
    """``package.module:name``: a ``policy(obs) -> action`` or a factory of one, as ``act``."""
    module_name, _, attr = spec.partition(":")
    try:
        module = import_user_module(module_name)
    except Exception as e:
        raise ConfigError(f"--policy {spec!r}: cannot import {module_name!r}: {type(e).__name__}: {e}"
                          ) from None
    obj = getattr(module, attr, None)
    if not callable(obj):
        raise ConfigError(f"--policy {spec!r}: {module_name!r} has no callable {attr!r}")
    if inspect.isclass(obj) or _required_args(obj) == 0:
        try:
            obj = obj()  # a factory
        except Exception as e:
            raise ConfigError(f"--policy {spec!r}: the factory {attr}() failed: {type(e).__name__}: {e}"
                              ) from None
        if not callable(obj):
            raise ConfigError(f"--policy {spec!r}: the factory returned a {type(obj).__name__}, not a "
                              f"policy(obs) -> action")
    elif _required_args(obj) != 1:
        raise ConfigError(f"--policy {spec!r}: {attr} takes {_required_args(obj)} arguments; a policy takes "
                          f"one (obs), a factory none")
    low, high = adapter.action_low, adapter.action_high

    def act(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        obs = goal_obs(adapter, states, goals)
        out = [np.asarray(obj({k: v[i] for k, v in obs.items()}), dtype=np.float64)
               for i in range(len(states))]
        actions = np.stack(out)
        if actions.shape != (len(states), *np.shape(low)):
            raise ConfigError(f"--policy {spec!r} returned actions of shape {actions.shape[1:]}; the env's "
                              f"action is of shape {np.shape(low)}")
        return np.clip(actions, low, high)

    return act


def _required_args(fn) -> int:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return 1
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(p.default is p.empty and p.kind in positional for p in params)


def resolve_policy(spec: str, adapter, seed: int = 0, trusted: bool = False) -> tuple[Act, str, int | None]:
    """``(act, kind, eval_episodes)`` for a policy spec (module docstring); ``eval_episodes`` is a
    trained run's own evaluation-set size (None for the others)."""
    if spec == "straight":
        if not adapter.action_moves_goal:
            raise ConfigError(f"--policy straight: on {adapter.env_id} an action does not move the goal "
                              f"(there is no straight push)")
        return adapter.straight_action, "straight", None
    if spec == "oracle":
        if adapter.free_cells is None:
            raise ConfigError(f"--policy oracle follows a maze's cell graph; {adapter.env_id} has no maze "
                              f"(the PointMaze ids have)")
        from envs.oracle import MazeOracle

        return MazeOracle(adapter), "oracle", None
    if spec == "random":
        if adapter.n_actions:
            raise ConfigError("--policy random is for continuous actions; this env's actions are discrete")
        rng = np.random.default_rng(seed)
        return (lambda s, g: rng.uniform(adapter.action_low, adapter.action_high, (len(s), *np.shape(
            adapter.action_low)))), "random", None
    path = Path(spec)
    if path.suffix == ".zip":
        if not path.is_file():
            raise ConfigError(f"--policy {spec!r}: no such file")
        return sb3_act(load_sb3(path, trusted), adapter), "sb3", None
    if path.exists():
        from coe_mj.training.checkpoint import agent_from_checkpoint

        agent, cfg = agent_from_checkpoint(path, adapter)
        return agent.act, f"run ({cfg.algo})", cfg.eval_episodes
    if ":" in spec and not spec.startswith((".", "/")):
        return load_callable(spec, adapter), "callable", None
    raise ConfigError(f"--policy {spec!r} is none of: a run folder, a checkpoint, an SB3 .zip, random, "
                      f"straight, oracle, package.module:name")


def planned_policy(spec: str, adapter, sets: list[str]) -> tuple[Act, Act, dict[str, Any], Any, Any]:
    """A run's agent acting through the landmark planner, and alone: ``(planned, actor, settings,
    planner, cfg)``, the checkpoint read once. The planner is the trainer's
    (:func:`coe_mj.training.trainer.make_planner`) on the run's config with ``planner=landmarks`` and
    ``sets`` (``planner_*`` fields only) on top; its landmarks come from the checkpoint's replay buffer,
    drawn as the run's own evaluation at its last env step draws them
    (:func:`coe_mj.training.trainer.draw_landmarks`, draw 0)."""
    from coe_mj.training.checkpoint import agent_from_state, load_checkpoint
    from coe_mj.training.config import apply_overrides
    from coe_mj.training.trainer import draw_landmarks, make_planner

    path = Path(spec)
    if not path.exists() or path.suffix == ".zip":
        raise ConfigError(f"--planner plans over a training run's own buffer and values; --policy {spec!r} "
                          f"is not a run folder or checkpoint")
    keys = [s.partition("=")[0].strip().replace("-", "_") for s in sets]
    bad = [k for k in keys if not k.startswith("planner_") or k == "planner_collect"]
    if bad:
        raise ConfigError(f"--set {bad[0]!r}: with --planner only the planner's act-time fields may be set "
                          f"(planner_landmarks, planner_max_steps, planner_selection, planner_tolerance, "
                          f"planner_replan)")
    ckpt = load_checkpoint(path)
    agent, cfg = agent_from_state(ckpt, path, adapter)
    cfg = apply_overrides(cfg, ["planner=landmarks", *sets]).validate()
    replay = ckpt["replay"]
    planner = make_planner(cfg, agent)
    draw_landmarks(planner, replay, int(replay["size"]), cfg.seed, int(ckpt["progress"]["env_steps"]))
    p = cfg.planning
    settings = {"planner_landmarks": p.planner_landmarks, "planner_max_steps": p.planner_max_steps,
                "planner_selection": p.planner_selection, "planner_tolerance": p.planner_tolerance,
                "planner_replan": p.planner_replan,
                "landmarks_from_env_steps": int(ckpt["progress"]["env_steps"])}
    return planner.policy(agent.act), agent.act, settings, planner, cfg


def evaluate_policy(env_id: str, spec: str, episodes: int | None = None, preset: str = "fast",
                    seed: int = 0, trusted: bool = False, escape_steps: int = 0,
                    pairs_seed: int | None = None, straight_push: bool = True,
                    escape_action: str = "held", pairs: str = "fixed",
                    planner: list[str] | None = None) -> dict[str, Any]:
    """The protocol's numbers for policy ``spec`` on ``env_id`` and, beside them, the straight push's.
    ``escape_steps``: both act with stall escapes of that many random actions
    (:func:`coe_mj.training.stall.escaping_policy`, drawn from ``seed``; 0: off), of kind
    ``escape_action`` (``stall_escape_action``'s: ``held``, ``uniform``, ``across``); ``pairs_seed``: the
    pair set's reset seed (None: the fixed evaluation set's, ``EVAL_SEED``); ``straight_push=False``
    leaves the straight push out (a caller scoring many policies on one set scores it once); ``pairs``:
    ``fixed`` (the env's own draw, reset by ``pairs_seed``) or ``detour`` (the maze's around-the-wall
    set, :func:`envs.pair_sets.detour_pairs`, drawn by ``pairs_seed`` if given); ``planner``: None, or
    the ``planner_*=VALUE`` settings (``[]``: the run's own) to score a run's agent through the landmark
    planner (:func:`planned_policy`), the actor alone beside it (``actor_alone``)."""
    from coe_mj.training.config import preset_config
    from coe_mj.training.stall import ESCAPE_ACTIONS, escaping_policy
    from coe_mj.training.trainer import EVAL_SEED, fixed_set_metrics
    from coe_mj.training.values import bucket_edges
    from envs.adapter import SUPPORTED_IDS, make_adapter

    if env_id not in SUPPORTED_IDS:
        raise ConfigError(f"unknown env {env_id!r}; allowed: {', '.join(SUPPORTED_IDS)}")
    cfg = preset_config(preset, env=env_id)
    adapter = make_adapter(env_id, cfg.env_kwargs)
    if escape_action not in ESCAPE_ACTIONS:
        raise ConfigError(f"--stall-escape-action must be one of {', '.join(ESCAPE_ACTIONS)}, "
                          f"got {escape_action!r}")
    if escape_action == "across" and adapter.action_dim != 2:
        raise ConfigError(f"--stall-escape-action across turns 2-D actions (the mazes and grids); {env_id} "
                          f"has {adapter.action_dim}")
    if pairs not in ("fixed", "detour"):
        raise ConfigError(f"--pairs must be fixed or detour, got {pairs!r}")
    if pairs == "detour" and adapter.free_cells is None:
        raise ConfigError(f"--pairs detour is a maze's around-the-wall set; {env_id} has no maze")
    if planner is not None:
        act, actor, settings, the_planner, run_cfg = planned_policy(spec, adapter, planner)
        kind, own = f"run ({run_cfg.algo}), through the landmark planner", run_cfg.eval_episodes
    else:
        act, kind, own = resolve_policy(spec, adapter, seed, trusted)
    if pairs == "detour":
        own = cfg.detour_set_pairs
    n = episodes or own or cfg.eval_episodes
    if n < 1:
        raise ConfigError(f"--episodes must be >= 1, got {n}")
    if escape_steps < 0:
        raise ConfigError(f"--stall-escape-steps must be >= 0, got {escape_steps}")
    edges = bucket_edges(env_id) if adapter.has_truth else None
    batch = adapter.make_batch(n)
    placed = None
    if pairs == "detour":
        from envs.pair_sets import DETOUR_SEED, detour_pairs

        pairs_seed = DETOUR_SEED if pairs_seed is None else pairs_seed
        placed = detour_pairs(adapter, n, pairs_seed)
    pairs_seed = EVAL_SEED if pairs_seed is None else pairs_seed

    def scored(policy, truth=None):
        if escape_steps:  # a fresh escape state and draw per evaluation, so both start alike
            policy = escaping_policy(policy, adapter, n, escape_steps, np.random.default_rng(seed),
                                     kind=escape_action)
        return fixed_set_metrics(adapter, batch, policy, edges, truth, per_pair=True, seed=pairs_seed,
                                 pairs=placed)

    metrics, truth = scored(act)
    out: dict[str, Any] = {"env": env_id, "policy": spec, "kind": kind, "episodes": n, "seed": seed,
                           "stall_escape_steps": escape_steps, "stall_escape_action": escape_action,
                           "pairs_seed": pairs_seed, "pairs": pairs, **metrics}
    if planner is not None:
        out["planner"] = {**settings, **the_planner.cost()}
        out["actor_alone"], _ = scored(actor, truth)
    if kind == "straight":
        out["straight_push"] = metrics
    elif adapter.action_moves_goal and straight_push:
        out["straight_push"], _ = scored(adapter.straight_action, truth)
    return out


def lines(result: dict[str, Any]) -> list[str]:
    """The result as a short table: the policy beside the straight push."""
    def fmt(x, spec="{:.2f}") -> str:
        return "—" if x is None else spec.format(x)

    from coe_mj.training.trainer import EVAL_SEED

    ref = result.get("straight_push") or {}
    alone = result.get("actor_alone")
    rows = [("success", "eval_success_rate", "{:.2f}"), ("around the wall", "eval_success_detour", "{:.2f}"),
            ("mean steps of successes", "eval_mean_steps_success", "{:.1f}")]
    how = "" if not result.get("stall_escape_steps") else \
        f", with stall escapes of {result['stall_escape_steps']} steps " \
        f"({result.get('stall_escape_action', 'held')})"
    if result.get("planner"):
        p = result["planner"]
        how += f", the planner's {p['planner_landmarks']} landmarks, edges cut at " \
               f"{p['planner_max_steps']:g} learned steps, replan {p['planner_replan']}"
    if result.get("pairs") == "detour":
        how += f", the around-the-wall set (seed {result['pairs_seed']})"
    elif result.get("pairs_seed", EVAL_SEED) != EVAL_SEED:
        how += f", held-out pairs (reset seed {result['pairs_seed']})"
    out = [f"{result['policy']} ({result['kind']}) on {result['env']}, {result['episodes']} evaluation "
           f"episodes{how}",
           f"  {'':<26}{'policy':>8}" + (f"{'actor':>8}" if alone else "") + f"{'straight':>10}"]

    def row(label: str, values: list, spec: str) -> str:
        mid = f"{fmt(values[1], spec):>8}" if alone else ""
        return f"  {label:<26}{fmt(values[0], spec):>8}{mid}{fmt(values[2], spec):>10}"

    for label, key, spec in rows:
        if key in result:
            out.append(row(label, [result[key], (alone or {}).get(key), ref.get(key)], spec))

    def by_bucket(r: dict) -> dict:
        rows = (r or {}).get("eval_success_by_distance", [])
        return {(b["distance_low"], b["distance_high"]): b for b in rows}

    mine, actor, theirs = by_bucket(result), by_bucket(alone), by_bucket(ref)
    for (lo, hi), b in mine.items():
        out.append(row(f"true steps {lo}-{hi - 1} ({b['pairs']})",
                       [b["success_rate"], actor.get((lo, hi), {}).get("success_rate"),
                        theirs.get((lo, hi), {}).get("success_rate")], "{:.2f}"))
    return out


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj evaluate``."""
    from coe_mj.training.stall import ESCAPE_ACTIONS
    from envs.adapter import SUPPORTED_IDS

    ap.add_argument("--env", required=True, help=f"env id: {', '.join(SUPPORTED_IDS)}")
    ap.add_argument("--policy", required=True,
                    help="a run folder or checkpoint, an SB3 model .zip (with --trusted), random, straight, "
                         "oracle (the mazes: a PD controller along the maze geodesic, the ceiling), or "
                         "package.module:name (a policy(obs) -> action, or a factory of one)")
    ap.add_argument("--episodes", type=int, default=None,
                    help="evaluation episodes (default: a run's own set size, else the preset's: 50 on "
                         "PointMaze with fast)")
    ap.add_argument("--preset", default="fast", choices=("smoke", "fast", "paper"),
                    help="whose evaluation-set size and env settings (default fast)")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of --policy random and of the escapes (default 0)")
    ap.add_argument("--stall-escape-steps", type=int, default=0,
                    help="act with stall escapes: where the ball has moved under a tenth of a cell over 50 "
                         "steps, this many random actions, one heading held (the training switch "
                         "stall_escape_steps at act time; the straight push too; default 0: off)")
    ap.add_argument("--stall-escape-action", default="held", choices=ESCAPE_ACTIONS,
                    help="the escapes' actions: held, one uniform heading (default); uniform, a fresh draw "
                         "each step; across, the policy's push at the stall turned a quarter turn to a "
                         "random side, at full force (2-D actions)")
    ap.add_argument("--pairs-seed", type=int, default=None,
                    help="reset seed of the start-goal pairs (default: the fixed evaluation set's; another "
                         "value: a held-out set)")
    ap.add_argument("--pairs", default="fixed", choices=("fixed", "detour"),
                    help="fixed: the env's own start-goal draw (default); detour: the maze's around-the-wall "
                         "set, pairs that must go around a wall (100 unless --episodes)")
    ap.add_argument("--planner", action="store_true",
                    help="a run folder's agent acting through the landmark planner over its own buffer and "
                         "learned distances (Search on the Replay Buffer), the actor alone beside it")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="with --planner: one of its settings, e.g. --set planner_landmarks=50 (repeatable; "
                         "default the run's own)")
    ap.add_argument("--trusted", action="store_true",
                    help="allow loading an SB3 .zip (its load unpickles parts of the file, running any code "
                         "in it)")
    ap.add_argument("--json", type=Path, default=None, help="write every number and provenance here")


def run(args: argparse.Namespace) -> int:
    """``coe-mj evaluate``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    if args.episodes is not None and args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    if args.set and not args.planner:
        raise ConfigError(f"--set {args.set[0]!r}: evaluate takes settings only for --planner")
    result = evaluate_policy(args.env, args.policy, args.episodes, args.preset, args.seed, args.trusted,
                             args.stall_escape_steps, args.pairs_seed,
                             escape_action=args.stall_escape_action, pairs=args.pairs,
                             planner=args.set if args.planner else None)
    print("\n".join(lines(result)))
    if args.json:
        atomic_write_json(args.json, {**result, **provenance()})
        print(f"wrote {args.json}")
    return 0
