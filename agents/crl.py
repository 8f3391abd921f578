"""Contrastive RL (CRL; Eysenbach, Zhang, Levine & Salakhutdinov, NeurIPS 2022), online, as JaxGCRL's
CRL trains it (``jaxgcrl/agents/crl``), on the benchmark's protocol.

The critic is an energy ``f(s, a, g) = −‖φ(s, a) − ψ(g)‖`` of two encoders (JaxGCRL's default ``norm``
energy), trained by forward InfoNCE with a future achieved goal of the same episode as each row's
positive and the batch's other rows' as its negatives, plus JaxGCRL's penalty on the logsumexp::

    logits_ij = f(s_i, a_i, g⁺_j)
    loss      = −mean_i (logits_ii − logsumexp_j logits_ij) + c · mean_i (logsumexp_j logits_ij)²

Positives are drawn ``∝ γ^Δ`` over the episode's later steps (JaxGCRL's discounted future sampling).
The actor maximises ``f(s, μ(s, g), g)`` with ``g`` the future goals.

Differences from JaxGCRL, said here: a deterministic actor with the benchmark's Gaussian exploration
noise (JaxGCRL's is a tanh-Gaussian with an entropy term tuned to a target); the benchmark's widths,
learning rates and batch (the ``fast`` preset's, as for every agent here) instead of its 256-wide
networks and 3e-4. CRL learns a log density ratio, not a distance: :meth:`CRL.value` reads ``−f`` as
one (``γ^‖φ − ψ‖``), uncalibrated, so its value-truth buckets say how far that reading is from steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.base import adam, step, step_only
from agents.ddpg import noisy_action
from agents.networks import Actor, InputScales, mlp
from agents.protocol import AgentBase
from coe_base.errors import ConfigError


@dataclass
class Config:
    """CRL's hyperparameters (``--set 'agent_kwargs={...}'``); JaxGCRL's CRL defaults unless said."""

    repr_dim: int = 64
    """Size of the representations φ(s, a) and ψ(g) (JaxGCRL: 64)."""
    logsumexp_penalty: float = 0.1
    """Weight ``c`` of the logsumexp penalty (JaxGCRL: 0.1)."""

    def validate(self) -> None:
        if not isinstance(self.repr_dim, int) or self.repr_dim < 1:
            raise ConfigError(f"crl repr_dim must be a positive integer, got {self.repr_dim!r}")
        if self.logsumexp_penalty < 0:
            raise ConfigError(f"crl logsumexp_penalty must be >= 0, got {self.logsumexp_penalty!r}")


def norm_energy(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """JaxGCRL's ``norm`` energy, ``−sqrt(‖x − y‖² + 1e-6)`` over the last dim (broadcasting)."""
    return -torch.sqrt((x - y).square().sum(-1) + 1e-6)


def pairwise_norm_energy(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``(B, B)``: :func:`norm_energy` of every row of ``x`` with every row of ``y``, the squared
    distances by one matrix product (``‖x‖² + ‖y‖² − 2 x·y``, clamped at 0) instead of a ``(B, B, D)``
    broadcast: the same values up to float rounding, several times faster on this CPU."""
    sq = x.square().sum(-1)[:, None] + y.square().sum(-1)[None, :] - 2.0 * (x @ y.T)
    return -torch.sqrt(sq.clamp_min(0.0) + 1e-6)


def infonce_loss(logits: torch.Tensor, penalty: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward InfoNCE over a ``(B, B)`` logits matrix whose diagonal holds the positives, plus
    ``penalty · mean(logsumexp²)``; returns the loss and the row-wise logsumexp."""
    lse = torch.logsumexp(logits, dim=1)
    return -(torch.diagonal(logits) - lse).mean() + penalty * lse.square().mean(), lse


class ContrastiveCritic(nn.Module):
    """``φ(s, a)`` and ``ψ(g)``, each a ReLU network of the critic's width and depth."""

    def __init__(self, scales: InputScales, hidden: int, layers: int, repr_dim: int):
        super().__init__()
        self.sa = mlp(scales.dims("s", "a"), hidden, layers, repr_dim, scales.norm("s", "a"))
        self.g = mlp(scales.dims("g"), hidden, layers, repr_dim, scales.norm("g"))

    def forward(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return norm_energy(self.sa(torch.cat([s, a], -1)), self.g(g))


class CRL(AgentBase):
    """Contrastive RL: the contrastive critic and a deterministic actor."""

    name = "crl"
    Config = Config
    batch_parts = ("future",)

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        self.c = Config(**cfg.agent_kwargs)
        scales = InputScales(adapter)
        self.actor = Actor(scales, adapter.action_low, adapter.action_high, cfg.net.hidden,
                           cfg.net.actor_layers).to(self.device)
        self.critic = ContrastiveCritic(scales, cfg.net.hidden, cfg.net.critic_layers,
                                        self.c.repr_dim).to(self.device)
        self.actor_opt = adam(self.actor, cfg.net.lr_actor, cfg.net.fused_adam)
        self.critic_opt = adam(self.critic, cfg.net.lr_critic, cfg.net.fused_adam)

    def act(self, state: np.ndarray, goal: np.ndarray, noise_std: float = 0.0,
            rng: np.random.Generator | None = None) -> np.ndarray:
        return noisy_action(self.actor, self.adapter, self.device, state, goal, noise_std, rng)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        sa = self.critic.sa(torch.cat([b["state"], b["action"]], -1))
        g = self.critic.g(b["future_goal"])
        logits = pairwise_norm_energy(sa, g)
        loss, lse = infonce_loss(logits, self.c.logsumexp_penalty)
        step(self.critic_opt, loss)
        with torch.no_grad():
            eye = torch.eye(len(logits), dtype=torch.bool, device=logits.device)
            accuracy = (logits.argmax(1) == torch.arange(len(logits), device=logits.device)).float().mean()
            info = {"critic_loss": loss.item(), "categorical_accuracy": accuracy.item(),
                    "logits_pos": logits[eye].mean().item(), "logits_neg": logits[~eye].mean().item(),
                    "logsumexp": lse.mean().item()}
        g = b["future_goal"]
        actor_loss = -self.critic(b["state"], self.actor(b["state"], g), g).mean()
        step_only(self.actor_opt, actor_loss)
        return {**info, "actor_loss": actor_loss.item()}

    @torch.no_grad()
    def value(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """``γ^‖φ(s, μ(s, g)) − ψ(g)‖``: the energy read as a distance (uncalibrated; see the module)."""
        s = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        g = torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        return (self.gamma ** -self.critic(s, self.actor(s, g), g)).cpu().numpy()

    def modules(self) -> dict[str, Any]:
        return {"actor": self.actor, "critic": self.critic, "actor_opt": self.actor_opt,
                "critic_opt": self.critic_opt}
