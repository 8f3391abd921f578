"""Training configuration: one dataclass, three presets, ``key=value`` overrides, validation.

Every choice the paper leaves open is a field here with its default stated; ``paper`` is §6.2's setup.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from agents import BUILTIN, DISCRETE_ALGOS
from agents.her import STRATEGIES as HER_STRATEGIES
from agents.protocol import is_user_algo, load_agent_class
from coe_base.errors import ConfigError
from coe_mj.training.stall import ESCAPE_ACTIONS

ALGOS = tuple(BUILTIN)
PRESETS = ("smoke", "fast", "paper")
GENERATOR_OBJECTIVES = ("paper", "consistent")
GENERATOR_TRAINING = ("auto", "always")
PLANNERS = ("none", "landmarks")
PLANNER_SELECTIONS = ("farthest", "uniform")
PLANNER_REPLANS = ("step", "reach")
GROUNDING_MODES = ("separate", "joint", "none")
CRITIC_BOUNDS = ("one", "gamma")
CRITIC_ARCHS = ("mlp", "mrn")
SUBGOAL_SOURCES = ("generator", "in-sample", "mixed")
COMPOSITIONS = ("replace", "max", "expectile")
TARGET_CAPS = ("none", "speed")
JUNCTIONS = ("free", "radius")
SECOND_FACTORS = ("policy", "stored")


@dataclass
class TrainConfig:
    """One training run. Fields marked (paper) are §6.2's numbers; the others are open in the paper."""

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
    hidden: int = 512
    """Width of every hidden layer (paper: 512)."""
    actor_layers: int = 3
    """Hidden layers of the actor μ(s, g) (paper: 3)."""
    critic_layers: int = 4
    """Hidden layers of the critic Q(s, a, g) (paper: 4)."""
    generator_layers: int = 3
    """Hidden layers of the Generator G(s, a, g) (paper: 3)."""
    lr_actor: float = 1e-5
    """Adam learning rate of the actor (paper: 1e-5)."""
    lr_critic: float = 1e-5
    """Adam learning rate of the critic (paper: 1e-5)."""
    lr_generator: float = 1e-5
    """Adam learning rate of the Generator (paper: 1e-5)."""
    batch_size: int = 256
    """Transitions per update (open in the paper)."""
    tau: float = 0.005
    """Polyak factor of the target networks: θ_t ← (1 − τ) θ_t + τ θ (open)."""
    gamma: float = 0.98
    """Discount; values are γ^(steps to the goal) (open)."""
    exploration_noise: float = 0.2
    """Std of the Gaussian noise added to the actor's action while collecting; for DQN agents the ε
    of ε-greedy exploration (open)."""
    random_action_prob: float = 0.0
    """Probability that a collected action is replaced by one drawn uniformly from the action box,
    HER's ε-random exploration (Andrychowicz et al. 2017 use 0.3 on Fetch; 0: off, the paper's
    Algorithm 3 and the default). Continuous-action agents only."""
    stall_escape_steps: int = 0
    """Data collected from stall states (#24; :mod:`coe_mj.training.stall`): when a collecting
    episode's achieved goal has stayed within ``stall_distance`` cells of each of its last
    ``stall_window`` positions, its next this many actions are drawn uniformly from the action box
    (0: off, the default; not in the paper). Continuous-action agents only."""
    stall_escape_action: str = "held"
    """Stall escapes: ``held``, one action drawn uniformly from the action box when the stall is seen
    and held for the escape (a random heading; the default), ``uniform``, a fresh draw every step
    (moves a resting PointMaze ball about a third as far in 20 steps), or ``across``, the policy's
    own push at the stall turned a quarter turn to a random side, at full force, held (slides a
    pinned ball along its wall; 2-D actions only)."""
    stall_window: int = 50
    """Stall escapes: the steps over which a stall is judged (the policy audit's window, 50)."""
    stall_distance: float = 0.1
    """Stall escapes: the largest movement, in cells, that still counts as stalled (the policy
    audit's, a tenth of a cell)."""
    eval_stall_escape_steps: int = 0
    """Evaluation only (#24): every evaluation also runs the fixed set with act-time stall escapes of
    this many actions (:func:`coe_mj.training.stall.escaping_policy`, with ``stall_window``,
    ``stall_distance`` and ``stall_escape_action``), logged as ``eval_escape_*``. The escapes draw from
    their own generator (seeded by the run's seed and env steps), so training is bit for bit the same
    as without (0: off, the default)."""
    action_l2: float = 0.0
    """Weight of HER's action penalty on the actor (Andrychowicz et al. 2017; baselines' ``action_l2``):
    the actor's loss adds ``action_l2·mean(((μ(s, g) − centre)/halfwidth)²)``, the squared action in
    units of the action box. HER uses 1.0 against returns on the scale ``1/(1 − γ)``; on this Q ∈ (0, 1)
    scale the same pull is ``1.0·(1 − γ)``: 0.02 at γ = 0.98, 0.01 at PointMaze's γ = 0.99. Against a
    saturated tanh head, whose slope vanishes (#24). 0: off, the paper's and the default. DDPG and
    COE-DDPG."""
    preact_l2: float = 0.0
    """Weight of a penalty ``preact_l2·mean(x²)`` on the actor's tanh input ``x``: unlike
    ``action_l2`` its gradient does not vanish once the head is saturated, so it can bring a
    saturated actor back. 0: off, the default; not the paper's nor HER's. DDPG and COE-DDPG."""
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
    generator_init_steps: int = 500
    """COE agents: steps fitting G(s, a, g) ≈ achieved goal of s' before the first COE update (§5.4)."""
    generator_training: str = "auto"
    """COE agents: ``always`` trains the Generator every update (Algorithms 2-3); ``auto`` only when the
    critic's target reads it (``subgoals`` = ``generator`` or ``mixed``). With ``in-sample`` subgoals
    the Generator feeds nothing that learns, so ``auto`` skips its ascent step (a quarter of such a
    run's time, ``results/bench_runs.json``); it still gets its Bellman initialisation (§5.4), so the
    random draws, and every critic and actor weight, are bit for bit those of ``always``, and the
    subgoals a video draws are then the next-state model's. Not the paper's choice (it has no
    in-sample subgoals)."""
    generator_objective: str = "paper"
    """COE agents: ``paper`` maximises Q_t(s', a, m)·V_t(m, g) as §5.2 and Algorithms 2-3 write it;
    ``consistent`` uses Q_t(s, a, m), the first factor of the critic's target."""
    grounding: str = "separate"
    """COE agents: ``separate`` takes the grounding step Q(s, a, s') → γ as its own Adam step after the
    critic step (Algorithm 3, line 20); ``joint`` adds both losses into one step (cheaper); ``none``
    leaves the grounding update out (an ablation)."""
    critic_bound: str = "one"
    """Upper bound of the critic's sigmoid head: ``one`` (paper §6.2, Q ∈ (0, 1)) or ``gamma``
    (Q ∈ (0, γ): every goal is at least one step away; :mod:`agents.networks`)."""
    critic_arch: str = "mlp"
    """DDPG and COE-DDPG: the critic's network. ``mlp`` — the paper's dense network on ``(s, a, g)``
    (§6.2); ``mrn`` — a Metric Residual Network (Liu et al. 2022, :class:`agents.quasimetric.MRNCritic`):
    ``Q = bound·γ^D`` with ``D`` a symmetric l2 distance plus an asymmetric max-residual one between
    embeddings of ``(s, a)`` and ``(s, g)``, so ``D`` obeys the triangle inequality by construction.
    Not the paper's."""
    critics: int = 1
    """DDPG and COE-DDPG: ``1`` (the paper's one critic) or ``2``: clipped double Q learning (TD3,
    Fujimoto et al. 2018) — both critics fit the same target, and every value read from the critic is
    the smaller estimate: the Bellman target, the actor's objective and, under COE, both factors of
    ``Q_t(s, a, m)·V_t(m, g)`` and the Generator's objective. Against the maximisation bias that the
    composition audit measures (docs/findings.md, "where the in-sample over-estimation comes from")."""
    subgoals: str = "generator"
    """COE agents: where the critic's target takes its subgoal m. ``generator`` — ``m = G_t(s, a, g)``
    on every row (Algorithms 2-3); ``in-sample`` — for a row whose goal was relabelled to the achieved
    goal of a later step j of its episode, m = the achieved goal of ``s'_k`` for k uniform in the
    steps from the transition's up to j − 1 and m's state the stored ``s'_k`` (Transitive RL, Park et
    al. 2026); rows without one keep the Bellman target (needs ``her`` ≠ ``none``); ``mixed`` — both."""
    composition: str = "replace"
    """COE agents: how the composed value enters the target. ``replace`` — it is the target (paper);
    ``max`` — ``max(Bellman target, composed values)``, never below the Bellman target;
    ``expectile`` — the composed value is the target, fitted with the expectile loss of level
    ``expectile`` on composed rows (TRL's soft max over in-sample subgoals)."""
    junction: str = "free"
    """COE agents: what joining two legs at a subgoal costs. ``free`` — nothing (paper §4:
    ``V(s, g) = max_m V(s, m)·V(m, g)``, exact for point goals); ``radius`` — every composed value is
    multiplied by ``γ^c``, ``c`` = the success radius over the most one step covers
    (:attr:`envs.adapter.StateGoalAdapter.junction_steps`). Goals are regions: the first leg ends
    anywhere within the radius of m, the second starts from m's own state, so a free junction can
    skip up to ``c`` steps, and the max over subgoals finds those that do (docs/findings.md, "the junction
    gap"). Open in the paper."""
    second_factor: str = "policy"
    """COE agents with in-sample subgoals: the value from the subgoal on. ``policy`` —
    ``V_t(s'_k, g) = Q_t(s'_k, μ_t(s'_k, g), g)``, through the target policy (the paper's ``V_t(m, g)``);
    ``stored`` — ``Q_t(s'_k, a_{k+1}, g)`` with the action the episode took next from ``s'_k``, as
    Transitive RL does, so that no maximisation over actions enters the composed value (it is then
    fully in-sample; the actor's maximum, and the over-estimate it can pick, stays in the Bellman
    target). Rows with a Generator subgoal always use ``policy``. Open in the paper."""
    expectile: float = 0.7
    """COE agents with ``composition=expectile``: the expectile level τ in (0.5, 1): under-estimates
    are weighted τ, over-estimates 1 − τ (a τ of 0.5 would be the plain mean)."""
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
    planner: str = "none"
    """``landmarks``: plan over landmarks from the replay buffer with the agent's learned distances at
    act time (:mod:`agents.planner`: Search on the Replay Buffer, Eysenbach et al. 2019; shortest
    paths by COE's (min,+) squaring). Every evaluation then runs the fixed set twice, with the actor
    (``eval_success_rate``, as always) and with the planner (``eval_planner_*``). ``none``: the paper's
    agents. Not the paper's."""
    planner_landmarks: int = 100
    """Planner: landmarks K (SoRB's replay-buffer graph size)."""
    planner_max_steps: float = 40.0
    """Planner: edges of more learned steps than this are cut (SoRB's MaxDist); the goal is pursued
    directly once it is nearer. 40 steps: about two PointMaze cells at its top speed."""
    planner_selection: str = "farthest"
    """Planner: ``farthest`` (farthest-point over the achieved goals) or ``uniform`` landmarks."""
    planner_tolerance: float = 1.0
    """Planner: paths within this many learned steps of the best count as best; their first landmark
    farthest from the state is the waypoint (so a landmark the agent stands on is passed)."""
    planner_replan: str = "step"
    """Planner: ``step`` — a new best path at every step (the waypoint: the first landmark of it);
    ``reach`` — SoRB's way: a path per goal, followed landmark by landmark, each passed once the agent is
    within one learned step of it (replanned if a landmark is not reached within ``2·planner_max_steps``
    steps)."""
    planner_collect: bool = False
    """Planner: also act through the planner while collecting data (refreshed every
    ``planner_refresh`` env steps); false: the planner is used for evaluation only."""
    planner_refresh: int = 10_000
    """Planner with ``planner_collect``: env steps between refreshes of the landmark graph (it is
    always refreshed before an evaluation)."""
    planner_eval_every: int = 1
    """Planner: run the fixed set through the planner at every this many-th evaluation and at the last
    epoch (1: at every one). A planned evaluation costs ~10x the actor's on PointMaze_Large; an
    evaluation-only planner changes no training, so this only thins the ``eval_planner_*`` rows."""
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
    fused_adam: bool = True
    """PyTorch's fused Adam: the same algorithm as its per-tensor loop (the default on CPU, and what
    runs made before this field used: set false to repeat them bit for bit), ~5x faster per optimiser
    step here; results differ from the loop's in the last bits."""
    device: str = "cpu"
    """Torch device: ``cpu``, ``cuda`` or ``auto``."""
    tensorboard: bool = True
    """Write every epoch's scalars (success rates, losses, value diagnostics, steps/s) as TensorBoard
    event files in the run folder (``tensorboard --logdir runs/``); logging only, training is the same."""

    def validate(self) -> TrainConfig:
        from envs.adapter import SUPPORTED_IDS

        if self.env not in SUPPORTED_IDS:
            raise ConfigError(f"unknown env {self.env!r}; allowed: {', '.join(SUPPORTED_IDS)}")
        if is_user_algo(self.algo):
            discrete = bool(getattr(load_agent_class(self.algo), "discrete", False))
        else:
            _choice("algo", self.algo, ALGOS)
            discrete = self.algo in DISCRETE_ALGOS
        _choice("preset", self.preset, PRESETS)
        _choice("generator_objective", self.generator_objective, GENERATOR_OBJECTIVES)
        _choice("generator_training", self.generator_training, GENERATOR_TRAINING)
        _choice("planner", self.planner, PLANNERS)
        _choice("planner_selection", self.planner_selection, PLANNER_SELECTIONS)
        _choice("planner_replan", self.planner_replan, PLANNER_REPLANS)
        if not isinstance(self.planner_landmarks, int) or self.planner_landmarks < 2:
            raise ConfigError(f"planner_landmarks must be an integer >= 2, got {self.planner_landmarks!r}")
        if not self.planner_max_steps > 0 or not self.planner_tolerance >= 0:
            raise ConfigError(f"planner_max_steps must be > 0 and planner_tolerance >= 0, got "
                              f"{self.planner_max_steps!r} and {self.planner_tolerance!r}")
        if not isinstance(self.planner_refresh, int) or self.planner_refresh < 1:
            raise ConfigError(f"planner_refresh must be an integer >= 1 (env steps), got "
                              f"{self.planner_refresh!r}")
        if not isinstance(self.planner_eval_every, int) or self.planner_eval_every < 1:
            raise ConfigError(f"planner_eval_every must be an integer >= 1 (evaluations), got "
                              f"{self.planner_eval_every!r}")
        _choice("grounding", self.grounding, GROUNDING_MODES)
        _choice("her", self.her, HER_STRATEGIES)
        _choice("critic_bound", self.critic_bound, CRITIC_BOUNDS)
        _choice("critic_arch", self.critic_arch, CRITIC_ARCHS)
        if self.critic_arch != "mlp" and self.algo not in ("ddpg", "coe-ddpg", "trl"):
            raise ConfigError(f"critic_arch={self.critic_arch!r} is a critic for the DDPG family (ddpg, "
                              f"coe-ddpg, trl); algo {self.algo!r} takes critic_arch='mlp'")
        agent_config(self)
        _choice("subgoals", self.subgoals, SUBGOAL_SOURCES)
        if self.critics not in (1, 2):
            raise ConfigError(f"critics must be 1 or 2, got {self.critics!r}")
        _choice("composition", self.composition, COMPOSITIONS)
        _choice("junction", self.junction, JUNCTIONS)
        _choice("second_factor", self.second_factor, SECOND_FACTORS)
        if self.second_factor == "stored" and self.subgoals == "generator":
            raise ConfigError("second_factor='stored' reads the action taken after an in-sample subgoal, so "
                              "it needs subgoals='in-sample' or 'mixed' (got subgoals='generator')")
        _choice("target_cap", self.target_cap, TARGET_CAPS)
        if not isinstance(self.target_cap_slack, int) or self.target_cap_slack < 0:
            raise ConfigError(f"target_cap_slack must be an integer >= 0, got {self.target_cap_slack!r}")
        if not (0.0 < self.expectile < 1.0):
            raise ConfigError(f"expectile must be in (0, 1), got {self.expectile}")
        if self.subgoals != "generator" and self.her == "none":
            raise ConfigError(f"subgoals={self.subgoals!r} takes subgoals between a transition and its "
                              f"relabelled goal, so it needs hindsight relabelling; set her=future "
                              f"(got her='none')")
        if self.her_k < 0:
            raise ConfigError(f"her_k must be >= 0, got {self.her_k}")
        for name in ("epochs", "hidden", "actor_layers", "critic_layers", "generator_layers", "batch_size",
                     "replay_capacity", "steps_per_epoch", "num_envs", "eval_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in ("exploration_steps", "updates_per_epoch", "generator_init_steps"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("lr_actor", "lr_critic", "lr_generator"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if not (0.0 < self.gamma < 1.0):
            raise ConfigError(f"gamma must be in (0, 1), got {self.gamma}")
        if not (0.0 < self.tau <= 1.0):
            raise ConfigError(f"tau must be in (0, 1], got {self.tau}")
        if self.exploration_noise < 0:
            raise ConfigError(f"exploration_noise must be >= 0, got {self.exploration_noise}")
        for name in ("action_l2", "preact_l2"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.random_action_prob <= 1.0:
            raise ConfigError(f"random_action_prob must be in [0, 1], got {self.random_action_prob}")
        if not isinstance(self.detour_set_pairs, int) or self.detour_set_pairs < 0:
            raise ConfigError(f"detour_set_pairs must be an integer >= 0 (pairs; 0: off), got "
                              f"{self.detour_set_pairs!r}")
        if not isinstance(self.eval_stall_escape_steps, int) or self.eval_stall_escape_steps < 0:
            raise ConfigError(f"eval_stall_escape_steps must be an integer >= 0 (actions; 0: off), got "
                              f"{self.eval_stall_escape_steps!r}")
        if self.stall_escape_steps < 0 or self.stall_window < 1 or not self.stall_distance > 0:
            raise ConfigError(f"stall escapes need stall_escape_steps >= 0, stall_window >= 1 and "
                              f"stall_distance > 0, got {self.stall_escape_steps}, {self.stall_window} "
                              f"and {self.stall_distance}")
        _choice("stall_escape_action", self.stall_escape_action, ESCAPE_ACTIONS)
        from envs.robots import ROBOT_IDS

        if self.stall_escape_action == "across" and self.env in ROBOT_IDS:
            raise ConfigError(f"stall_escape_action='across' turns 2-D actions (the mazes and grids); "
                              f"{self.env} has more")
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
                                         or self.junction != "free"):
            raise ConfigError(f"{self.env} has no ground-truth distance (envs/robots.py says why), so "
                              f"value_diagnostics={self.value_diagnostics} / target_cap={self.target_cap!r} "
                              f"/ junction={self.junction!r} cannot run; set value_diagnostics=false, "
                              f"target_cap=none and junction=free")
        from envs import DISCRETE_IDS

        if discrete != (self.env in DISCRETE_IDS):
            kind = "a discrete-action env (…Discrete-v0)" if discrete else "a continuous-action env"
            raise ConfigError(f"algo {self.algo!r} needs {kind}, got env {self.env!r}")
        for name in ("stall_escape_steps", "eval_stall_escape_steps"):
            if getattr(self, name) and discrete:
                raise ConfigError(f"{name} is for continuous actions (random escapes from the action "
                                  f"box); {self.algo} has discrete actions")
        for name in ("action_l2", "preact_l2"):
            if getattr(self, name) and discrete:
                raise ConfigError(f"{name} penalises a continuous actor; {self.algo} has none")
        if self.random_action_prob and discrete:
            raise ConfigError(f"random_action_prob is for continuous actions; {self.algo} explores by "
                              f"ε-greedy already (exploration_noise = ε)")
        if self.critics == 2 and discrete:
            raise ConfigError(f"critics=2 (clipped double Q) is built for the DDPG family; "
                              f"algo {self.algo!r} takes critics=1")
        if self.exploration_steps < self.batch_size:
            raise ConfigError(f"exploration_steps ({self.exploration_steps}) must be at least batch_size "
                              f"({self.batch_size}) so the first update has a batch")
        return self

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        d = {RENAMED.get(k, k): v for k, v in d.items()}
        known = {f.name for f in dataclasses.fields(cls)}
        extra = sorted(set(d) - known)
        if extra:
            raise ConfigError(f"unknown config field(s) {extra}")
        # a config saved before a field existed ran as that field's old behaviour
        return cls(**{**LEGACY_DEFAULTS, **d})


#: fields that change what a run logs or how fast, never its critic and policy (``generator_training``:
#: only an unused Generator's weights; ``eval_stall_escape_steps``: an extra evaluation)
LOGGING_FIELDS = ("tensorboard", "generator_training", "planner_eval_every", "eval_stall_escape_steps",
                  "detour_set_pairs")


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
    _choice("preset", preset, PRESETS)
    env = fields.get("env", TrainConfig.env)
    family = _FAMILY.get(env_family(env), {}).get(preset, {})
    return TrainConfig(**{**_PRESETS[preset], **family, "preset": preset, **fields})


def apply_overrides(cfg: TrainConfig, items: list[str]) -> TrainConfig:
    """Apply ``key=value`` strings; values are parsed as the field's type (JSON for dicts)."""
    types = {f.name: f.type for f in dataclasses.fields(TrainConfig)}
    updates: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep:
            raise ConfigError(f"override {item!r} must look like key=value")
        if key not in types:
            raise ConfigError(f"unknown config field {key!r}; fields: {', '.join(types)}")
        updates[key] = _parse(key, raw.strip(), str(types[key]))
    return dataclasses.replace(cfg, **updates)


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


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"unknown {name} {value!r}; allowed: {', '.join(allowed)}")
