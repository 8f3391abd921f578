"""Transitive RL (TRL; Park et al., 2025, "Transitive RL: value learning via divide and conquer"): its
critic update as published (``aoberai/trl``, ``agents/trl.py``) on DDPG+HER's actor and replay.

For a row ``(s, a)`` whose goal ``g`` was relabelled to the achieved goal ``u − t + 1`` steps later in
its episode, and an in-sample subgoal ``m`` (the achieved goal of ``s'_k``, ``k`` uniform in ``t … u −
1``; :func:`agents.her.in_sample_subgoals`), the target composes two target-critic values, each
replaced by its exact value where the offset is at most one step::

    first  = γ^(k − t + 1)  if k = t      else Q_t(s, a, m)
    second = γ^(u − k)      if u − k = 1  else Q_t(s'_k, a_{k+1}, g)      (the action the episode took)
    y      = first · second

and each critic of the pair fits it from its own target (no minimum), by binary cross-entropy
weighted by the expectile ``τ`` (``τ`` where ``y ≥ Q``, ``1 − τ`` where not; doubled here, as every
expectile in this package, so τ = ½ is the plain loss) and by ``(1 + dist)^−λ``, ``dist = log_γ y``.

Differences from the paper's offline update, said here: the batches are HER's, so the fifth of the
rows that keep the episode's own goal (``her_k = 4``) and rows relabelled to their own next state have
no subgoal and keep DDPG's target (``γ`` on success, else the Bellman target through the target actor);
future goals are uniform over the episode's later steps (TRL: geometric); the actor is DDPG's (TRL's
``rpg`` adds a behaviour-cloning term, or samples a flow policy); the benchmark's networks and
learning rates. ``coe-ddpg-insample-expectile`` is the same composition with the MSE, the policy's
action in the second factor, learned values at offsets of one and a Bellman floor: an ablation of COE,
not TRL.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from agents.ddpg import DDPG
from agents.targets import bellman_target, expectile_weights
from coe_base.errors import ConfigError


@dataclass
class Config:
    """TRL's hyperparameters (``--set 'agent_kwargs={...}'``); the published defaults."""

    expectile: float = 0.7
    """The expectile τ (TRL: 0.7)."""
    distance_weight: float = 0.0
    """λ of the weight ``(1 + dist)^−λ`` on each row (TRL's ``lam``: 0, unweighted)."""

    def validate(self) -> None:
        if not 0.0 < self.expectile < 1.0:
            raise ConfigError(f"trl expectile must be in (0, 1), got {self.expectile!r}")
        if self.distance_weight < 0:
            raise ConfigError(f"trl distance_weight must be >= 0, got {self.distance_weight!r}")


def trl_target(first: torch.Tensor, second: torch.Tensor, subgoal_steps: torch.Tensor,
               goal_steps: torch.Tensor, gamma: float) -> torch.Tensor:
    """``first · second`` with each factor exact (``γ^offset``) where its offset is at most one step."""
    second_steps = goal_steps - subgoal_steps
    first = torch.where(subgoal_steps <= 1, gamma ** subgoal_steps, first)
    second = torch.where(second_steps <= 1, gamma ** second_steps, second)
    return first * second


def trl_loss(q: torch.Tensor, y: torch.Tensor, rows: torch.Tensor, expectile: float, lam: float,
             gamma: float) -> torch.Tensor:
    """Binary cross-entropy of ``q`` against ``y``, rows with a composed target weighted by the
    expectile and ``(1 + log_γ y)^−λ``; mean over the batch, summed over critics."""
    w = torch.where(rows, expectile_weights(q.detach(), y, expectile), torch.ones_like(q))
    if lam:
        dist = torch.log(y.clamp_min(1e-12)) / torch.log(torch.tensor(gamma))
        w = w * (1.0 / (1.0 + dist)) ** lam
    e = w * F.binary_cross_entropy(q.clamp(1e-6, 1 - 1e-6), y.expand_as(q), reduction="none")
    return e.mean(-1).sum()


class TRL(DDPG):
    """TRL's critic update on DDPG's actor (``critics=2`` is its pair, as published)."""

    name = "trl"
    Config = Config
    batch_parts = ("subgoals", "subgoal_action", "offsets")

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        self.c = Config(**cfg.agent_kwargs)
        if self.critic_bound != 1.0:
            raise ConfigError("trl fits probabilities by cross-entropy: it takes critic_bound='one'")

    def critic_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(critics, batch)``: each critic's target from its own target network; see the module."""
        with torch.no_grad():
            g = b["goal"]
            first = self.critic_t.each(b["state"], b["action"], b["subgoal"])
            second = self.critic_t.each(b["subgoal_state"], b["subgoal_action"], g)
            composed = trl_target(first, second, b["subgoal_steps"], b["goal_steps"], self.gamma)
            bellman = bellman_target(b["terminal"], self.v_t(b["next_state"], g), self.gamma)
            return torch.where(b["has_subgoal"], composed, bellman)

    def critic_loss(self, q: torch.Tensor, y: torch.Tensor, b: dict[str, torch.Tensor]) -> torch.Tensor:
        return trl_loss(q, y, b["has_subgoal"], self.c.expectile, self.c.distance_weight, self.gamma)
