"""Quasimetric RL (QRL; Wang, Torralba, Isola & Zhang, ICML 2023), online, on the benchmark's protocol.

The value is a learned quasimetric ``d(s, g)`` over latents ``z = φ(s)``, an IQE head
(:func:`agents.quasimetric.iqe`), so ``d(s, g) ≤ d(s, m) + d(m, g)`` holds by construction: COE's
product equation in log form. With ``z = φ(s)``, ``z' = φ(s')``, ``z_r`` the latent of a state of
another row (the batch rolled by one: a random pair) and ``T(z, a) = z + t(z, a)`` a latent dynamics
model, one critic's loss is (QRL §3, the official ``quasimetric_critic/losses``)::

    global push  = mean softplus_β(offset − d(z, z_r))            push unrelated pairs apart
    local        = λ · (mean relu(d(z, z') − step_cost)² − ε²)     one step costs at most one (Lagrangian)
    dynamics     = w · mean(d(T(z, a), z')², d(z', T(z, a))²)      the model's prediction is z'

minimised over the critic and *maximised* over the multiplier ``λ = softplus(raw)``. The actor
minimises ``max_i d_i(T_i(z, μ(s, g)), φ_i(g))`` over the critics, with goals from another row (random)
and from the same episode's future (QRL's online setting, after Contrastive RL).

Goals are positions here, not observations: a goal enters ``φ`` as a state at rest with that position
(the adapter's ``goal_to_state``, as QRL's own Fetch wrapper pads a goal into an observation), and the
local constraint also holds the step from ``s`` to the goal ``s'`` achieves (``goal_constraint``), so
that a chain of constrained steps ends *at a goal*, where the actor and the evaluation read ``d``.

Differences from the official online trainer, each a :class:`Config` field or said here: a
deterministic actor with the benchmark's Gaussian exploration noise (the official actor is a
tanh-Gaussian with an adaptive entropy term); the networks scaled to this CPU (below); the benchmark's
HER batches (uniform rows, γ-geometric future goals); no learning-rate schedule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.base import adam, step, step_only
from agents.ddpg import noisy_action
from agents.networks import Actor, InputScales, mlp
from agents.protocol import AgentBase
from agents.quasimetric import IQEHead
from coe_base.errors import ConfigError


@dataclass
class Config:
    """QRL's hyperparameters (``--set 'agent_kwargs={...}'``); the official online defaults unless said."""

    latent: int = 128
    """Encoder output size (official: 128)."""
    iqe_dim: int = 128
    """Projector output, the IQE's input (official: 2048; scaled to this CPU)."""
    iqe_component: int = 8
    """Numbers per IQE component (OGBench's QRL: 8; official: 2048/64 = 32)."""
    critics: int = 2
    """Independent quasimetric critics; the actor minimises the largest distance (official: 2)."""
    epsilon: float = 0.25
    """Local constraint: mean squared excess over ``step_cost`` allowed (ε², official ε = 0.25)."""
    step_cost: float = 1.0
    """What one env step costs (official: 1)."""
    init_lagrange: float = 0.01
    """The multiplier λ's start (official: 0.01)."""
    softplus_beta: float = 0.1
    """Global push: softplus sharpness β (official: 0.1)."""
    softplus_offset: float = 15.0
    """Global push: the distance beyond which pushing fades (official: 15)."""
    dynamics_weight: float = 0.1
    """Weight of the latent dynamics loss (official online: 0.1)."""
    lr_critic: float = 1e-4
    """Adam learning rate of encoder, projector, IQE and dynamics (official: 1e-4)."""
    lr_actor: float = 3e-5
    """Adam learning rate of the actor (official: 3e-5)."""
    lr_lagrange: float = 1e-2
    """Adam learning rate of λ (official: 1e-2)."""
    goal_constraint: bool = True
    """Also constrain ``d(s, goal of s') ≤ step_cost`` (goals are positions here; not in the official
    code, whose goals are padded observations)."""

    def validate(self) -> None:
        for name in ("latent", "iqe_dim", "iqe_component", "critics"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ConfigError(f"qrl {name} must be a positive integer, got {getattr(self, name)!r}")
        if self.iqe_dim % self.iqe_component:
            raise ConfigError(f"qrl iqe_dim ({self.iqe_dim}) must be a multiple of iqe_component "
                              f"({self.iqe_component})")
        for name in ("epsilon", "step_cost", "init_lagrange", "softplus_beta", "lr_critic", "lr_actor",
                     "lr_lagrange"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"qrl {name} must be > 0, got {getattr(self, name)!r}")
        if self.softplus_offset < 0 or self.dynamics_weight < 0:
            raise ConfigError("qrl softplus_offset and dynamics_weight must be >= 0")


class QuasimetricCritic(nn.Module):
    """Encoder ``φ``, projector + IQE head ``d``, latent dynamics ``T`` (the official critic's parts and
    depths: two hidden layers in the encoder and the dynamics, one in the projector; width ``hidden``)."""

    def __init__(self, scales: InputScales, action_dim: int, hidden: int, c: Config):
        super().__init__()
        self.encoder = mlp(scales.dims("s"), hidden, 2, c.latent, scales.norm("s"))
        self.projector = mlp(c.latent, hidden, 1, c.iqe_dim)
        self.head = IQEHead(c.iqe_dim, c.iqe_component)
        self.dynamics = mlp(c.latent + action_dim, hidden, 2, c.latent)
        self.action_scale = scales.norm("a")

    def distance(self, zx: torch.Tensor, zy: torch.Tensor) -> torch.Tensor:
        return self.head(self.projector(zx), self.projector(zy))

    def next_latent(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """``T(z, a) = z + t(z, a)`` (the model predicts the change)."""
        return z + self.dynamics(torch.cat([z, self.action_scale(a)], -1))


class Lagrange(nn.Module):
    """``λ = softplus(raw)``, raw starting where λ is ``init``."""

    def __init__(self, init: float):
        super().__init__()
        self.raw = nn.Parameter(torch.tensor(math.log(math.expm1(init)), dtype=torch.float32))

    def forward(self) -> torch.Tensor:
        return F.softplus(self.raw)


def critic_losses(critic: QuasimetricCritic, lam: torch.Tensor, c: Config, s, a, s_next, goal_next_state,
                  future_state) -> tuple[torch.Tensor, torch.Tensor, dict[str, float], tuple]:
    """One critic's loss (global push + λ·local constraint + dynamics, λ held), the multiplier's
    (``−λ·violation``, the critic held), and the latents the actor's step reuses (detached, as the
    official code reuses the critic's): QRL's three losses on one batch, every state encoded and
    projected in one pass and every distance in one IQE call. ``goal_next_state``: the goal ``s'``
    achieves, as a state; ``future_state``: the future goals, as states."""
    n = len(s)
    z_all = critic.encoder(torch.cat([s, s_next, goal_next_state, future_state]))
    z = z_all[:n]
    predicted = critic.next_latent(z, a)
    p = critic.projector(torch.cat([z_all[:3 * n], predicted]))
    pz, pn, pg, pp = p[:n], p[n:2 * n], p[2 * n:3 * n], p[3 * n:]
    xs, ys = [pz, pz, pp, pn], [torch.roll(pn, 1, dims=0), pn, pn, pp]
    if c.goal_constraint:
        xs.append(pz)
        ys.append(pg)
    d = critic.head(torch.cat(xs), torch.cat(ys))
    push = F.softplus(c.softplus_offset - d[:n], beta=c.softplus_beta).mean()
    d_step = torch.cat([d[n:2 * n], d[4 * n:]])
    sq_excess = torch.relu(d_step - c.step_cost).square().mean()
    violation = sq_excess - c.epsilon ** 2
    dynamics = (d[2 * n:3 * n].square().mean() + d[3 * n:4 * n].square().mean()) / 2
    loss = push + lam.detach() * violation + c.dynamics_weight * dynamics
    info = {"global_push": push.item(), "local_sq_excess": sq_excess.item(), "dynamics_loss": dynamics.item(),
            "step_distance": d_step.mean().item()}
    latents = (z.detach(), z_all[2 * n:3 * n].detach(), z_all[3 * n:].detach())
    return loss, -lam * violation.detach(), info, latents


class QRL(AgentBase):
    """QRL: ``critics`` quasimetric critics, their multipliers, a deterministic actor."""

    name = "qrl"
    Config = Config
    batch_parts = ("future",)

    @classmethod
    def network_layers(cls, cfg) -> int:
        return cfg.net.actor_layers + Config(**cfg.agent_kwargs).critics * 5

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        self.c = c = Config(**cfg.agent_kwargs)
        scales = InputScales(adapter)
        self.actor = Actor(scales, adapter.action_low, adapter.action_high, cfg.net.hidden,
                           cfg.net.actor_layers).to(self.device)
        self.critics = nn.ModuleList([QuasimetricCritic(scales, adapter.action_dim, cfg.net.hidden, c)
                                      for _ in range(c.critics)]).to(self.device)
        self.lagranges = nn.ModuleList([Lagrange(c.init_lagrange) for _ in range(c.critics)]).to(self.device)
        self.actor_opt = adam(self.actor, c.lr_actor, cfg.net.fused_adam)
        self.critic_opt = adam(self.critics, c.lr_critic, cfg.net.fused_adam)
        self.lagrange_opt = adam(self.lagranges, c.lr_lagrange, cfg.net.fused_adam)

    def goal_latent(self, critic: QuasimetricCritic, g: torch.Tensor) -> torch.Tensor:
        return critic.encoder(self.adapter.goal_to_state(g))

    def distances(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """``(critics, batch)``: every critic's ``d(s, g)``."""
        return torch.stack([cr.distance(cr.encoder(s), self.goal_latent(cr, g)) for cr in self.critics])

    def act(self, state: np.ndarray, goal: np.ndarray, noise_std: float = 0.0,
            rng: np.random.Generator | None = None) -> np.ndarray:
        return noisy_action(self.actor, self.adapter, self.device, state, goal, noise_std, rng)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        to_state = self.adapter.goal_to_state
        goal_next, future = to_state(b["next_achieved"]), to_state(b["future_goal"])
        critic_loss, lam_loss, info, latents = 0.0, 0.0, {}, []
        for critic, lagrange in zip(self.critics, self.lagranges, strict=True):
            loss, lam_part, info, z = critic_losses(critic, lagrange(), self.c, b["state"], b["action"],
                                                    b["next_state"], goal_next, future)
            critic_loss, lam_loss = critic_loss + loss, lam_loss + lam_part
            latents.append(z)
        step(self.critic_opt, critic_loss)
        step(self.lagrange_opt, lam_loss)
        info = {**info, "critic_loss": critic_loss.item(), "lagrange": self.lagranges[0]().item()}
        info.update(self.actor_step(b, latents))
        return info

    def actor_step(self, b: dict[str, torch.Tensor], latents: list[tuple]) -> dict[str, float]:
        """``max_i d_i(T_i(φ_i(s), μ(s, g)), φ_i(g))`` over random goals (another row's, the batch rolled
        by one) and future goals, on the critics' latents of this batch, the critics held."""
        s = torch.cat([b["state"], b["state"]])
        g = torch.cat([torch.roll(b["next_achieved"], 1, dims=0), b["future_goal"]])
        a = self.actor(s, g)
        d = []
        for critic, (z, z_goal, z_future) in zip(self.critics, latents, strict=True):
            z_g = torch.cat([torch.roll(z_goal, 1, dims=0), z_future])
            d.append(critic.distance(critic.next_latent(torch.cat([z, z]), a), z_g))
        loss = torch.stack(d).max(0).values.mean()
        step_only(self.actor_opt, loss)
        return {"actor_loss": loss.item()}

    @torch.no_grad()
    def value(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """``γ^d(s, g)`` with the largest of the critics' distances (the actor's pessimistic one)."""
        s = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        g = torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        return (self.gamma ** self.distances(s, g).max(0).values).cpu().numpy()

    def modules(self) -> dict[str, Any]:
        return {"actor": self.actor, "critics": self.critics, "lagranges": self.lagranges,
                "actor_opt": self.actor_opt, "critic_opt": self.critic_opt, "lagrange_opt": self.lagrange_opt}
