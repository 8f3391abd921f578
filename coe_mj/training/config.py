"""Training configuration: the protocol and one group per component, three presets, ``key=value``
overrides, validation.

Every choice the paper leaves open is a field with its default stated; ``paper`` is §6.2's setup. The
protocol (env, budget, replay, HER, evaluation) is :class:`TrainConfig`'s top level; the networks, COE's
switches, exploration, the planner and the experimental switches are the groups of
:mod:`coe_mj.training.components`. Keys are flat everywhere a person or a file names them (``--set``,
``preset_config(..., hidden=64)``, ``config.json``): a key is a field's name, found in its group.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from agents import BUILTIN, DISCRETE_ALGOS
from agents.her import STRATEGIES as HER_STRATEGIES
from agents.protocol import is_user_algo, load_agent_class
from coe_base.errors import ConfigError
from coe_mj.training.components import COESwitches, Experimental, Exploration, Networks, Planning, choice

ALGOS = tuple(BUILTIN)
PRESETS = ("smoke", "fast", "paper")
TARGET_CAPS = ("none", "speed")
#: the groups of :class:`TrainConfig`: attribute → its dataclass (:mod:`coe_mj.training.components`)
GROUPS: dict[str, type] = {"net": Networks, "coe": COESwitches, "explore": Exploration, "planning": Planning,
                           "experimental": Experimental}
#: every grouped field's flat name → its group
GROUP_OF: dict[str, str] = {f.name: g for g, cls in GROUPS.items() for f in dataclasses.fields(cls)}


@dataclass
class TrainConfig:
    """One training run: the protocol at the top level, a group per component. Fields marked (paper) are
    §6.2's numbers; the others are open in the paper."""

    env: str = "coe_mj/ContinuousGrid-v0"
    """Gymnasium id of the env (see ``envs.adapter.SUPPORTED_IDS``)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Task overrides for the coe-mj grids (``half_size``, ``noise_std``, ``goal_radius``,
    ``max_episode_steps``), e.g. a small square for quick checks."""
    algo: str = "coe-ddpg"
    """A built-in algorithm (``agents.BUILTIN``): ``ddpg``, ``coe-ddpg``, ``qrl``, ``crl``, ``trl``
    (continuous actions) or ``dqn``, ``coe-dqn`` (the ``…Discrete-v0`` envs); or a user's agent class
    ``package.module:Class`` following :mod:`agents.protocol` (continuous actions unless the class sets
    ``discrete = True``)."""
    agent_kwargs: dict[str, Any] = field(default_factory=dict)
    """The agent's own hyperparameters, for agents that keep them in a config of their own (``qrl``,
    ``crl``, ``trl``: the ``Config`` dataclass in each agent's file, with every default and where it
    comes from), e.g. ``--set 'agent_kwargs={"latent": 64}'``; checked against that dataclass."""
    preset: str = "fast"
    """The preset the other fields started from: ``smoke``, ``fast`` or ``paper``."""
    seed: int = 0
    """Seeds torch, the exploration noise, replay sampling and every env reset."""
    epochs: int = 30
    """Training epochs after the exploration phase."""
    batch_size: int = 256
    """Transitions per update (open in the paper)."""
    tau: float = 0.005
    """Polyak factor of the target networks: θ_t ← (1 − τ) θ_t + τ θ (open)."""
    gamma: float = 0.98
    """Discount; values are γ^(steps to the goal) (open)."""
    exploration_steps: int = 50_000
    """Env steps collected with the untrained policy before the first epoch (paper: 50,000)."""
    replay_capacity: int = 50_000
    """Replay buffer size in transitions (paper: 50,000)."""
    steps_per_epoch: int = 5_000
    """Env steps per epoch (paper: 5,000)."""
    updates_per_epoch: int = 3_000
    """Gradient updates per epoch, spread evenly over its env steps (paper: 3,000)."""
    num_envs: int = 10
    """Episodes collected side by side (a batch of envs); env steps count all of them."""
    eval_episodes: int = 50
    """Size of the fixed evaluation set of start-goal pairs (the same for every run)."""
    target_cap: str = "none"
    """``speed``: cap every critic target at ``γ^(1 + max(0, L(s', g) − target_cap_slack))``, with
    ``L`` the straight-line distance from ``s'`` to ``g`` over the most one step can cover
    (:meth:`envs.adapter.StateGoalAdapter.reach_steps`: a speed limit, no map), a lower bound on the
    true steps, so the cap never cuts ``Q*``. It rules out the composition's trivial fixed point
    ``Q ≡ 1`` (docs/findings.md, "why seed 2 defeats every COE form"); it applies to every agent, DDPG
    too, so a comparison can give both the same prior. ``none``: the paper's targets. Open in the paper."""
    target_cap_slack: int = 1
    """``target_cap=speed``: steps taken off the bound for what it ignores (the numpy grid's action
    noise can add to a step)."""
    her: str = "none"
    """Hindsight relabelling of sampled goals: ``none``, ``future``, ``final`` or ``episode``
    (:mod:`agents.her`)."""
    her_k: int = 4
    """HER: relabelled goals per original one; a fraction k / (k + 1) of each batch is relabelled."""
    detour_set_pairs: int = 100
    """Evaluation only (#39): in the mazes, every evaluation also scores a second fixed set of this many
    start-goal pairs that must go around a wall (:func:`envs.pair_sets.detour_pairs`), logged as
    ``eval_detour_set_*`` (0: off). Draws nothing from the run's generators: training is the same."""
    value_diagnostics: bool = True
    """Record, after every epoch, the critic's value error by true distance on a fixed probe set and
    the evaluation success by distance (:mod:`coe_mj.training.values`); costs a few forward passes."""
    stop_when_solved: bool = False
    """End the run at the first solved epoch (every episode of the epoch succeeded): the paper's
    metric needs nothing after it. Reproductions set it; plain training runs all epochs."""
    device: str = "cpu"
    """Torch device: ``cpu``, ``cuda`` or ``auto``."""
    tensorboard: bool = True
    """Write every epoch's scalars (success rates, losses, value diagnostics, steps/s) as TensorBoard
    event files in the run folder (``tensorboard --logdir runs/``); logging only, training is the same."""

    net: Networks = field(default_factory=Networks)
    """The networks and their optimisers."""
    coe: COESwitches = field(default_factory=COESwitches)
    """COE's own switches (COE-DDPG, COE-DQN)."""
    explore: Exploration = field(default_factory=Exploration)
    """Exploration beyond the policy's noise."""
    planning: Planning = field(default_factory=Planning)
    """The landmark planner (experimental; off)."""
    experimental: Experimental = field(default_factory=Experimental)
    """Switches whose committed results are negative (off)."""

    def __getattr__(self, name: str) -> Any:
        group = GROUP_OF.get(name)  # only reached for a name that is not an attribute
        if group is not None:
            raise AttributeError(f"TrainConfig has no field {name!r} at its top level: it is "
                                 f"cfg.{group}.{name} (coe_mj.training.components)")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def validate(self) -> TrainConfig:
        """The protocol's checks here, each group's in its own ``validate``; the first problem found is a
        :class:`ConfigError` naming the bad value and what is allowed."""
        from envs.adapter import SUPPORTED_IDS

        if self.env not in SUPPORTED_IDS:
            raise ConfigError(f"unknown env {self.env!r}; allowed: {', '.join(SUPPORTED_IDS)}")
        if is_user_algo(self.algo):
            discrete = bool(getattr(load_agent_class(self.algo), "discrete", False))
        else:
            choice("algo", self.algo, ALGOS)
            discrete = self.algo in DISCRETE_ALGOS
        choice("preset", self.preset, PRESETS)
        choice("her", self.her, HER_STRATEGIES)
        if self.her_k < 0:
            raise ConfigError(f"her_k must be >= 0, got {self.her_k}")
        choice("target_cap", self.target_cap, TARGET_CAPS)
        if not isinstance(self.target_cap_slack, int) or self.target_cap_slack < 0:
            raise ConfigError(f"target_cap_slack must be an integer >= 0, got {self.target_cap_slack!r}")
        self.planning.validate()
        self.net.validate(self.algo, discrete)
        agent_config(self)
        self.coe.validate(self.her)
        for name in ("epochs", "batch_size", "replay_capacity", "steps_per_epoch", "num_envs",
                     "eval_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in ("exploration_steps", "updates_per_epoch"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not (0.0 < self.gamma < 1.0):
            raise ConfigError(f"gamma must be in (0, 1), got {self.gamma}")
        if not (0.0 < self.tau <= 1.0):
            raise ConfigError(f"tau must be in (0, 1], got {self.tau}")
        self.explore.validate(self.algo, discrete)
        if not isinstance(self.detour_set_pairs, int) or self.detour_set_pairs < 0:
            raise ConfigError(f"detour_set_pairs must be an integer >= 0 (pairs; 0: off), got "
                              f"{self.detour_set_pairs!r}")
        self.experimental.validate(self.algo, self.env, discrete)
        if self.batch_size > self.replay_capacity:
            raise ConfigError(f"batch_size ({self.batch_size}) exceeds replay_capacity "
                              f"({self.replay_capacity})")
        if self.steps_per_epoch % self.num_envs:
            raise ConfigError(f"steps_per_epoch ({self.steps_per_epoch}) must be a multiple of num_envs "
                              f"({self.num_envs})")
        if self.exploration_steps % self.num_envs:
            raise ConfigError(f"exploration_steps ({self.exploration_steps}) must be a multiple of num_envs "
                              f"({self.num_envs})")
        from envs.robots import NO_TRUTH_IDS

        if self.env in NO_TRUTH_IDS and (self.value_diagnostics or self.target_cap != "none"
                                         or self.coe.junction != "free"):
            raise ConfigError(f"{self.env} has no ground-truth distance (envs/robots.py says why), so "
                              f"value_diagnostics={self.value_diagnostics} / target_cap={self.target_cap!r} "
                              f"/ junction={self.coe.junction!r} cannot run; set value_diagnostics=false, "
                              f"target_cap=none and junction=free")
        from envs import DISCRETE_IDS

        if discrete != (self.env in DISCRETE_IDS):
            kind = "a discrete-action env (…Discrete-v0)" if discrete else "a continuous-action env"
            raise ConfigError(f"algo {self.algo!r} needs {kind}, got env {self.env!r}")
        if self.exploration_steps < self.batch_size:
            raise ConfigError(f"exploration_steps ({self.exploration_steps}) must be at least batch_size "
                              f"({self.batch_size}) so the first update has a batch")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Flat, as ``config.json`` holds it: every field by its name, the groups' included."""
        flat = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in GROUPS}
        for group in GROUPS:
            flat.update(dataclasses.asdict(getattr(self, group)))
        return copy.deepcopy(flat)

    def replace(self, **fields: Any) -> TrainConfig:
        """A copy with ``fields`` (flat names, grouped or not) changed; an unknown name is a
        :class:`ConfigError`."""
        return TrainConfig.from_dict({**self.to_dict(), **fields})


    @classmethod
    def from_dict(cls, d: dict[str, Any], legacy: bool = True) -> TrainConfig:
        """A config from its flat form (``config.json``, :meth:`to_dict`, ``preset_config``'s keywords; a
        group given as a dict of its own fields is read too), each field put in its group. ``legacy``: a
        field missing from ``d`` takes the value that runs saved before it existed ran with
        (:data:`LEGACY_DEFAULTS`), not today's default."""
        flat: dict[str, Any] = {}
        for k, v in d.items():
            if k in GROUPS and isinstance(v, dict):
                flat.update(v)
            else:
                flat[RENAMED.get(k, k)] = v
        extra = sorted(set(flat) - set(FIELD_TYPES))
        if extra:
            raise ConfigError(f"unknown config field(s) {extra}")
        if legacy:  # a config saved before a field existed ran as that field's old behaviour
            flat = {**LEGACY_DEFAULTS, **flat}
        groups = {g: group(**{k: v for k, v in flat.items() if GROUP_OF.get(k) == g})
                  for g, group in GROUPS.items()}
        return cls(**{k: v for k, v in flat.items() if k in FIELD_TYPES and k not in GROUP_OF}, **groups)


#: every field by its flat name (as ``--set``, ``config.json`` and ``preset_config`` name it) → its type
#: as written in the dataclass: the top level's first, then each group's
FIELD_TYPES: dict[str, str] = {
    **{f.name: str(f.type) for f in dataclasses.fields(TrainConfig) if f.name not in GROUPS},
    **{f.name: str(f.type) for group in GROUPS.values() for f in dataclasses.fields(group)},
}


#: fields that change what a run logs or how fast, never its critic and policy (``generator_training``:
#: only an unused Generator's weights; ``eval_stall_escape_steps``, ``eval_actor_average_updates``: an
#: extra evaluation)
LOGGING_FIELDS = ("tensorboard", "generator_training", "planner_eval_every", "eval_stall_escape_steps",
                  "detour_set_pairs", "eval_actor_average_updates")


def normalised(config: dict[str, Any]) -> dict[str, Any]:
    """A saved config as this version of the code reads it (fields added since take their default or
    legacy value), as plain JSON values."""
    import json

    return json.loads(json.dumps(TrainConfig.from_dict(config).to_dict()))


def config_differences(a: dict[str, Any], b: dict[str, Any], free: tuple[str, ...] = ()) -> list[str]:
    """The fields where two normalised configs differ, leaving out ``free`` ones and logging-only ones."""
    return sorted(k for k in set(a) | set(b)
                  if k not in (*free, *LOGGING_FIELDS) and a.get(k) != b.get(k))


#: fields renamed since a config could hold them: the old name reads as the new one
RENAMED: dict[str, str] = {"eval_detour_pairs": "detour_set_pairs"}

#: fields whose default changed behaviour when they were added: configs without them ran like this
LEGACY_DEFAULTS: dict[str, Any] = {"fused_adam": False, "generator_training": "always"}

_PRESETS: dict[str, dict[str, Any]] = {
    # §6.2 as written (batch size, τ, exploration σ and γ are this project's choices)
    "paper": {},
    # the same code, small and quick: solves coe_mj/ContinuousGrid-v0 in minutes on 2 CPU cores
    "fast": dict(hidden=128, actor_layers=2, critic_layers=3, generator_layers=2,
                 lr_actor=1e-3, lr_critic=1e-3, lr_generator=1e-3, batch_size=256, tau=0.01,
                 exploration_steps=5_000, replay_capacity=50_000, steps_per_epoch=5_000,
                 updates_per_epoch=1_500, epochs=30, eval_episodes=50, generator_init_steps=300),
    # seconds, for tests
    "smoke": dict(hidden=64, actor_layers=2, critic_layers=2, generator_layers=2,
                  lr_actor=1e-3, lr_critic=1e-3, lr_generator=1e-3, batch_size=128, tau=0.01,
                  exploration_steps=500, replay_capacity=10_000, steps_per_epoch=1_000,
                  updates_per_epoch=600, epochs=4, eval_episodes=20, generator_init_steps=100),
}


#: Per env family, on top of the preset: PointMaze episodes are 300-800 steps, its goals come from a
#: few cells and successes by chance are rare, so HER is on and γ is closer to 1.
_FAMILY: dict[str, dict[str, dict[str, Any]]] = {
    "pointmaze": {
        "paper": dict(her="future", gamma=0.99),
        "fast": dict(her="future", gamma=0.99, exploration_steps=6_000, steps_per_epoch=6_000,
                     updates_per_epoch=1_500, eval_episodes=50),
        "smoke": dict(her="future", gamma=0.99, exploration_steps=600, steps_per_epoch=600,
                      updates_per_epoch=100, eval_episodes=5),
    },
    # HER's own tasks (Andrychowicz et al. 2017 use γ = 0.98): 50-step episodes; a budget this machine
    # trains in minutes (FetchReach) or the better part of an hour (FetchPush, far below HER's)
    "fetchreach": {
        "paper": dict(her="future", gamma=0.98),
        "fast": dict(her="future", gamma=0.98, exploration_steps=1_000, steps_per_epoch=2_000,
                     updates_per_epoch=1_000, epochs=10, eval_episodes=50),
        "smoke": dict(her="future", gamma=0.98, exploration_steps=500, steps_per_epoch=500,
                      updates_per_epoch=100, eval_episodes=5),
    },
    "fetchpush": {
        "paper": dict(her="future", gamma=0.98, value_diagnostics=False),
        "fast": dict(her="future", gamma=0.98, exploration_steps=5_000, steps_per_epoch=5_000,
                     updates_per_epoch=2_000, epochs=20, eval_episodes=50, replay_capacity=200_000,
                     value_diagnostics=False),
        "smoke": dict(her="future", gamma=0.98, exploration_steps=500, steps_per_epoch=500,
                      updates_per_epoch=100, eval_episodes=5, value_diagnostics=False),
    },
    # AntMaze: 700-step episodes of a 105-dim ant; no ground truth (envs/robots.py)
    "antmaze": {
        "paper": dict(her="future", gamma=0.99, value_diagnostics=False),
        "fast": dict(her="future", gamma=0.99, exploration_steps=10_000, steps_per_epoch=10_000,
                     updates_per_epoch=2_500, epochs=10, eval_episodes=20, value_diagnostics=False),
        "smoke": dict(her="future", gamma=0.99, num_envs=1, exploration_steps=700, steps_per_epoch=700,
                      updates_per_epoch=50, epochs=2, eval_episodes=2, value_diagnostics=False),
    },
}


def env_family(env: str) -> str:
    """The preset family of an env id: ``grid``, ``pointmaze``, ``fetchreach``, ``fetchpush``, ``antmaze``."""
    for prefix, family in (("PointMaze_", "pointmaze"), ("FetchReach", "fetchreach"),
                           ("FetchPush", "fetchpush"), ("AntMaze_", "antmaze")):
        if env.startswith(prefix):
            return family
    return "grid"


def preset_config(preset: str, **fields: Any) -> TrainConfig:
    """The config of ``preset`` (with the overrides of the env's family) with ``fields`` on top."""
    choice("preset", preset, PRESETS)
    env = fields.get("env", TrainConfig.env)
    family = _FAMILY.get(env_family(env), {}).get(preset, {})
    return TrainConfig.from_dict({**_PRESETS[preset], **family, "preset": preset, **fields}, legacy=False)


def apply_overrides(cfg: TrainConfig, items: list[str]) -> TrainConfig:
    """Apply ``key=value`` strings; values are parsed as the field's type (JSON for dicts)."""
    updates: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep:
            raise ConfigError(f"override {item!r} must look like key=value")
        if key not in FIELD_TYPES:
            raise ConfigError(f"unknown config field {key!r}; fields: {', '.join(FIELD_TYPES)}")
        updates[key] = _parse(key, raw.strip(), FIELD_TYPES[key])
    return cfg.replace(**updates)


def _parse(key: str, raw: str, typ: str) -> Any:
    try:
        if typ == "bool":
            low = raw.lower()
            if low not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return low in ("true", "1", "yes")
        if typ == "int":
            return int(raw.replace("_", ""))
        if typ == "float":
            return float(raw)
        if typ.startswith("dict"):
            value = json.loads(raw)
            if not isinstance(value, dict):
                raise ValueError
            return value
        return raw
    except ValueError:
        raise ConfigError(f"{key}={raw!r} is not a valid {typ.split('[')[0]}") from None


def agent_config(cfg: TrainConfig):
    """``cfg.agent_kwargs`` as the agent's own ``Config`` dataclass (None for an agent without one, whose
    ``agent_kwargs`` must be empty); an unknown key or a bad value is a :class:`ConfigError`."""
    from agents import agent_class

    cls = getattr(agent_class(cfg.algo), "Config", None)
    if not isinstance(cfg.agent_kwargs, dict):
        raise ConfigError(f"agent_kwargs must be a dict, got {cfg.agent_kwargs!r}")
    if cls is None:
        if cfg.agent_kwargs:
            raise ConfigError(f"algo {cfg.algo!r} has no agent_kwargs of its own, got {cfg.agent_kwargs}")
        return None
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(cfg.agent_kwargs) - known)
    if unknown:
        raise ConfigError(f"agent_kwargs {unknown} unknown to {cfg.algo}; allowed: "
                          f"{', '.join(sorted(known))}")
    made = cls(**cfg.agent_kwargs)
    check = getattr(made, "validate", None)
    if callable(check):
        check()
    return made
