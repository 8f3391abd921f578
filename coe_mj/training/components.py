"""The parts of a training run's config, one small dataclass each, validated where it is defined.

:class:`coe_mj.training.config.TrainConfig` holds the protocol (env, budget, replay, HER, evaluation) at its
top level and one of these per component: ``net`` (the networks and their optimisers), ``coe`` (COE's own
switches), ``explore`` (how data is collected), ``planning`` (the landmark planner, off by default) and
``experimental`` (research switches whose committed results are negative, kept so that those results
reproduce; docs/findings.md says what each found). A field's name is the same at every level: ``--set
hidden=256`` and a saved ``config.json`` (flat, as before these groups) both name ``cfg.net.hidden``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from coe_base.errors import ConfigError
from coe_mj.training.stall import ESCAPE_ACTIONS

GENERATOR_OBJECTIVES = ("paper", "consistent")
GENERATOR_TRAINING = ("auto", "always")
PLANNERS = ("none", "landmarks")
PLANNER_SELECTIONS = ("farthest", "uniform")
PLANNER_REPLANS = ("step", "reach")
GROUNDING_MODES = ("separate", "joint", "none")
CRITIC_BOUNDS = ("one", "gamma")
CRITIC_ARCHS = ("mlp", "mrn")
#: the algos whose critic is :func:`agents.ddpg.make_critic`'s (``critic_arch``, ``critic_layer_norm``)
DDPG_FAMILY = ("ddpg", "coe-ddpg", "trl")
SUBGOAL_SOURCES = ("generator", "in-sample", "mixed")
COMPOSITIONS = ("replace", "max", "expectile")
JUNCTIONS = ("free", "radius")
SECOND_FACTORS = ("policy", "stored")


def choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    """A :class:`ConfigError` naming ``name``, the bad ``value`` and what is allowed."""
    if value not in allowed:
        raise ConfigError(f"unknown {name} {value!r}; allowed: {', '.join(allowed)}")


@dataclass(frozen=True)
class Networks:
    """The networks and their optimisers (§6.2's numbers where the paper gives them)."""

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
    critic_layer_norm: bool = False
    """DDPG and COE-DDPG with ``critic_arch=mlp``: a layer normalisation after each hidden layer's ReLU
    in the critic (and in both of a twin pair). Not the paper's: OGBench's value networks are
    layer-normalised (``layer_norm=True`` in its agents' configs, e.g. ``impls/agents/qrl.py``), which
    keeps the features bounded whatever the input; ``false`` (the default) is the paper's network."""
    fused_adam: bool = True
    """PyTorch's fused Adam: the same algorithm as its per-tensor loop (the default on CPU, and what
    runs made before this field used: set false to repeat them bit for bit), ~5x faster per optimiser
    step here; results differ from the loop's in the last bits."""

    def validate(self, algo: str, discrete: bool) -> None:
        for name in ("hidden", "actor_layers", "critic_layers", "generator_layers"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in ("lr_actor", "lr_critic", "lr_generator"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        choice("critic_bound", self.critic_bound, CRITIC_BOUNDS)
        choice("critic_arch", self.critic_arch, CRITIC_ARCHS)
        if self.critic_arch != "mlp" and algo not in DDPG_FAMILY:
            raise ConfigError(f"critic_arch={self.critic_arch!r} is a critic for the DDPG family (ddpg, "
                              f"coe-ddpg, trl); algo {algo!r} takes critic_arch='mlp'")
        if self.critic_layer_norm not in (False, True):
            raise ConfigError(f"critic_layer_norm must be true or false, got {self.critic_layer_norm!r}")
        if self.critic_layer_norm and (self.critic_arch != "mlp" or algo not in DDPG_FAMILY):
            raise ConfigError(f"critic_layer_norm=true is for the dense critic of the DDPG family (ddpg, "
                              f"coe-ddpg, trl with critic_arch='mlp'); got algo {algo!r}, critic_arch "
                              f"{self.critic_arch!r}")
        if self.critics not in (1, 2):
            raise ConfigError(f"critics must be 1 or 2, got {self.critics!r}")
        if self.critics == 2 and discrete:
            raise ConfigError(f"critics=2 (clipped double Q) is built for the DDPG family; "
                              f"algo {algo!r} takes critics=1")


@dataclass(frozen=True)
class COESwitches:
    """COE's own switches (COE-DDPG and COE-DQN; §5 and Algorithms 2-3 where the paper fixes them)."""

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

    def validate(self, her: str) -> None:
        choice("generator_objective", self.generator_objective, GENERATOR_OBJECTIVES)
        choice("generator_training", self.generator_training, GENERATOR_TRAINING)
        choice("grounding", self.grounding, GROUNDING_MODES)
        choice("subgoals", self.subgoals, SUBGOAL_SOURCES)
        choice("composition", self.composition, COMPOSITIONS)
        choice("junction", self.junction, JUNCTIONS)
        choice("second_factor", self.second_factor, SECOND_FACTORS)
        if self.second_factor == "stored" and self.subgoals == "generator":
            raise ConfigError("second_factor='stored' reads the action taken after an in-sample subgoal, so "
                              "it needs subgoals='in-sample' or 'mixed' (got subgoals='generator')")
        if not (0.0 < self.expectile < 1.0):
            raise ConfigError(f"expectile must be in (0, 1), got {self.expectile}")
        if self.subgoals != "generator" and her == "none":
            raise ConfigError(f"subgoals={self.subgoals!r} takes subgoals between a transition and its "
                              f"relabelled goal, so it needs hindsight relabelling; set her=future "
                              f"(got her='none')")
        if self.generator_init_steps < 0:
            raise ConfigError(f"generator_init_steps must be >= 0, got {self.generator_init_steps}")


@dataclass(frozen=True)
class Exploration:
    """How data is collected beyond the policy's Gaussian noise (continuous-action agents)."""

    exploration_noise: float = 0.2
    """Std of the Gaussian noise added to the actor's action while collecting; for DQN agents the ε
    of ε-greedy exploration (open)."""
    random_action_prob: float = 0.0
    """Probability that a collected action is replaced by one drawn uniformly from the action box,
    HER's ε-random exploration (Andrychowicz et al. 2017 use 0.3 on Fetch; 0: off, the paper's
    Algorithm 3 and the default). Continuous-action agents only."""
    action_l2: float = 0.0
    """Weight of HER's action penalty on the actor (Andrychowicz et al. 2017; baselines' ``action_l2``):
    the actor's loss adds ``action_l2·mean(((μ(s, g) − centre)/halfwidth)²)``, the squared action in
    units of the action box. HER uses 1.0 against returns on the scale ``1/(1 − γ)``; on this Q ∈ (0, 1)
    scale the same pull is ``1.0·(1 − γ)``: 0.02 at γ = 0.98, 0.01 at PointMaze's γ = 0.99. Against a
    saturated tanh head, whose slope vanishes (#24). 0: off, the paper's and the default. DDPG and
    COE-DDPG."""

    def validate(self, algo: str, discrete: bool) -> None:
        if self.exploration_noise < 0:
            raise ConfigError(f"exploration_noise must be >= 0, got {self.exploration_noise}")
        if not self.action_l2 >= 0:
            raise ConfigError(f"action_l2 must be >= 0, got {self.action_l2}")
        if not 0.0 <= self.random_action_prob <= 1.0:
            raise ConfigError(f"random_action_prob must be in [0, 1], got {self.random_action_prob}")
        if self.action_l2 and discrete:
            raise ConfigError(f"action_l2 penalises a continuous actor; {algo} has none")
        if self.random_action_prob and discrete:
            raise ConfigError(f"random_action_prob is for continuous actions; {algo} explores by "
                              f"ε-greedy already (exploration_noise = ε)")


@dataclass(frozen=True)
class Planning:
    """The landmark planner at act time (:mod:`agents.planner`), off by default. Experimental: its committed
    result is negative (docs/findings.md, "a planner over learned distances")."""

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

    def validate(self) -> None:
        choice("planner", self.planner, PLANNERS)
        choice("planner_selection", self.planner_selection, PLANNER_SELECTIONS)
        choice("planner_replan", self.planner_replan, PLANNER_REPLANS)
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


@dataclass(frozen=True)
class Experimental:
    """Research switches outside the main path, off by default: stall escapes and the pre-activation
    penalty (their only committed results are negative; kept so that those results reproduce) and the
    averaged actor of the evaluations."""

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
    eval_actor_average_updates: int = 0
    """Evaluation only: every evaluation also scores a moving average of the actor's weights over about
    this many updates (:mod:`coe_mj.training.actor_average`; Polyak–Ruppert averaging, τ = 1/n per
    update) on the fixed set and the around-the-wall set, logged as ``eval_average_*``, and the run
    folder keeps it as ``actor_average.pt``. Training never reads it, so the run is bit for bit the
    same as without (0: off, the default; not the paper's). The DDPG family's actors."""
    preact_l2: float = 0.0
    """Weight of a penalty ``preact_l2·mean(x²)`` on the actor's tanh input ``x``: unlike
    ``action_l2`` its gradient does not vanish once the head is saturated, so it can bring a
    saturated actor back. 0: off, the default; not the paper's nor HER's. DDPG and COE-DDPG."""

    def validate(self, algo: str, env: str, discrete: bool) -> None:
        if not isinstance(self.eval_stall_escape_steps, int) or self.eval_stall_escape_steps < 0:
            raise ConfigError(f"eval_stall_escape_steps must be an integer >= 0 (actions; 0: off), got "
                              f"{self.eval_stall_escape_steps!r}")
        if self.stall_escape_steps < 0 or self.stall_window < 1 or not self.stall_distance > 0:
            raise ConfigError(f"stall escapes need stall_escape_steps >= 0, stall_window >= 1 and "
                              f"stall_distance > 0, got {self.stall_escape_steps}, {self.stall_window} "
                              f"and {self.stall_distance}")
        choice("stall_escape_action", self.stall_escape_action, ESCAPE_ACTIONS)
        from envs.robots import ROBOT_IDS

        if self.stall_escape_action == "across" and env in ROBOT_IDS:
            raise ConfigError(f"stall_escape_action='across' turns 2-D actions (the mazes and grids); "
                              f"{env} has more")
        for name in ("stall_escape_steps", "eval_stall_escape_steps"):
            if getattr(self, name) and discrete:
                raise ConfigError(f"{name} is for continuous actions (random escapes from the action "
                                  f"box); {algo} has discrete actions")
        n = self.eval_actor_average_updates
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise ConfigError(f"eval_actor_average_updates must be an integer >= 0 (updates; 0: off), got "
                              f"{n!r}")
        if n and algo not in DDPG_FAMILY:
            raise ConfigError(f"eval_actor_average_updates averages a deterministic actor (the DDPG "
                              f"family: {', '.join(DDPG_FAMILY)}); {algo} has none")
        if not self.preact_l2 >= 0:
            raise ConfigError(f"preact_l2 must be >= 0, got {self.preact_l2}")
        if self.preact_l2 and discrete:
            raise ConfigError(f"preact_l2 penalises a continuous actor; {algo} has none")
