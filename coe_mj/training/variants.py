"""Named agent configurations: an algorithm and the config overrides on top of its preset, the one
place the comparison scripts take them from (``coe-mj table2``, ``coe-mj compare``).

* ``coe-ddpg`` / ``coe-dqn``: COE as the paper writes it (Algorithms 2-3: the Generator's subgoal in
  every target, its objective with ``Q_t(s', a, m)``, a critic in (0, 1));
* ``…-consistent``: the Generator's objective with ``Q_t(s, a, m)``, the first factor of the target;
* ``…-bounded``: the consistent objective with a critic bounded by γ (no relabelling needed);
* ``…-insample``: the stabilised form of the issue "value truth" — subgoals from the agent's own
  trajectory between a transition and its hindsight goal (Transitive RL), the target never below
  Bellman's (``composition=max``), a critic bounded by γ, the consistent Generator objective (the
  Generator then only draws subgoals in videos), no separate grounding update (HER's rows whose goal
  is their own next state already train ``Q(s, a, s') → γ``; with the grounding step on top, COE with
  HER k = 4 failed on the small grid where it learned without it — docs/findings.md). It needs relabelling;
* ``…-insample-expectile``: the same with TRL's expectile (τ = 0.7) in place of the max;
* ``…-insample-twin``: ``…-insample`` with clipped double critics (``critics=2``): every factor of
  the composition and the Bellman target read as the smaller of two estimates, against the
  maximisation bias the composition audit measured (docs/findings.md); ``ddpg-twin`` is DDPG given the same,
  the control that says whether the pessimism helps COE or any agent;
* ``…-insample-junction``: ``…-insample`` with ``junction=radius``: each composed value pays the
  steps a junction at a region goal can skip (the gap the audit found in the ground truth itself);
* ``…-insample-twin-junction``: both;
* ``…-insample-stored-junction``: ``…-insample-junction`` with ``second_factor=stored``: the value from
  the subgoal on read with the action the episode took there, ``Q_t(s'_k, a_{k+1}, g)``, not through
  the policy (Transitive RL), so the composed value holds no maximisation over actions — the
  one-critic test of whether the policy's max in the second factor is what over-estimates;
* ``ddpg-mrn``: DDPG+HER with a Metric Residual Network critic (Liu et al. 2022, ``critic_arch=mrn``)
  as MRN's code trains it, with HER's action penalty and ε-random actions (:data:`MRN`);
  ``ddpg-mrn-plain``: the critic swapped into our DDPG+HER and nothing else (the actor then saturates,
  docs/field-agents.md); ``coe-ddpg-insample-twin-junction-mrn`` (and ``…-plain``): the best COE form on
  the same critic, COE on a quasimetric (the triangle inequality holds by construction; the composed
  target pushes it to equality);
* ``qrl``, ``crl``, ``trl``: Quasimetric RL, Contrastive RL and Transitive RL (:mod:`agents.qrl`,
  :mod:`agents.crl`, :mod:`agents.trl`; ``trl`` with its published pair of critics);
* ``…-anchored``: the consistent objective with both trivial fixed points of the composition ruled
  out (docs/findings.md, "why seed 2 defeats every COE form"): targets capped by a speed limit
  ``γ^(1 + L(s', g))`` (``target_cap=speed``, against ``Q ≡ 1``) and never below Bellman's
  (``composition=max``, against ``Q ≡ 0``).
"""

from __future__ import annotations

from agents.protocol import is_user_algo
from coe_base.errors import ConfigError

BOUNDED = ["generator_objective=consistent", "critic_bound=gamma"]
ANCHORED = ["generator_objective=consistent", "target_cap=speed", "composition=max"]
INSAMPLE = ["subgoals=in-sample", "composition=max", "critic_bound=gamma", "generator_objective=consistent",
            "grounding=none"]

#: MRN as its code trains it (Liu et al. 2022, ``src/args.py``: HER's DDPG with ``action-l2`` 1 and
#: ``random-eps`` 0.3): the MRN critic, HER's action penalty on this Q ∈ (0, 1) scale (1·(1 − γ) at
#: PointMaze's γ = 0.99) and HER's ε-random actions
MRN = ["critic_arch=mrn", "action_l2=0.01", "random_action_prob=0.3"]

VARIANTS: dict[str, tuple[str, list[str]]] = {
    "ddpg": ("ddpg", []),
    "coe-ddpg": ("coe-ddpg", []),
    "coe-ddpg-consistent": ("coe-ddpg", ["generator_objective=consistent"]),
    "coe-ddpg-bounded": ("coe-ddpg", BOUNDED),
    "coe-ddpg-insample": ("coe-ddpg", INSAMPLE),
    "coe-ddpg-insample-expectile": ("coe-ddpg", [*INSAMPLE, "composition=expectile"]),
    "coe-ddpg-insample-twin": ("coe-ddpg", [*INSAMPLE, "critics=2"]),
    "coe-ddpg-insample-junction": ("coe-ddpg", [*INSAMPLE, "junction=radius"]),
    "coe-ddpg-insample-twin-junction": ("coe-ddpg", [*INSAMPLE, "critics=2", "junction=radius"]),
    "coe-ddpg-insample-stored-junction": ("coe-ddpg", [*INSAMPLE, "junction=radius", "second_factor=stored"]),
    "coe-ddpg-anchored": ("coe-ddpg", ANCHORED),
    "ddpg-twin": ("ddpg", ["critics=2"]),
    "ddpg-mrn": ("ddpg", [*MRN]),
    "ddpg-mrn-plain": ("ddpg", ["critic_arch=mrn"]),
    "coe-ddpg-insample-twin-junction-mrn": ("coe-ddpg", [*INSAMPLE, "critics=2", "junction=radius", *MRN]),
    "coe-ddpg-insample-twin-junction-mrn-plain": ("coe-ddpg", [*INSAMPLE, "critics=2", "junction=radius",
                                                               "critic_arch=mrn"]),
    "qrl": ("qrl", []),
    "crl": ("crl", []),
    "trl": ("trl", ["critics=2"]),
    "dqn": ("dqn", []),
    "coe-dqn": ("coe-dqn", []),
    "coe-dqn-consistent": ("coe-dqn", ["generator_objective=consistent"]),
    "coe-dqn-bounded": ("coe-dqn", BOUNDED),
    "coe-dqn-insample": ("coe-dqn", INSAMPLE),
    "coe-dqn-anchored": ("coe-dqn", ANCHORED),
}
#: the benchmark's recommended COE form, the one comparisons run by default
BEST_COE = "coe-ddpg-insample-twin-junction"
#: the field's composition-aware agents (QRL, MRN, CRL, TRL): baselines of every comparison they are in
FIELD_AGENTS = ("qrl", "ddpg-mrn", "crl", "trl")


def variant(name: str, flag: str = "--variant") -> tuple[str, list[str]]:
    """The algorithm and overrides of a named configuration; a user's agent class
    (``package.module:Class``, :mod:`agents.protocol`) stands for itself with no overrides. An unknown
    name is a :class:`ConfigError` naming ``flag``."""
    if is_user_algo(name):
        return name, []
    if name not in VARIANTS:
        raise ConfigError(f"unknown {flag} {name!r}; allowed: {', '.join(VARIANTS)}, or a user agent "
                          f"package.module:Class")
    algo, overrides = VARIANTS[name]
    return algo, list(overrides)
