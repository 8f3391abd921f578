"""DDPG for goal reaching (Lillicrap et al., 2015), the baseline of paper §6.2.

Actor μ(s, g), critic Q(s, a, g) ∈ (0, 1), target networks with Polyak averaging, Gaussian exploration
noise. The critic regresses on :func:`agents.targets.bellman_target`; COE-DDPG
(:mod:`agents.coe_ddpg`) changes only the target and adds the Generator and the grounding update.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.networks import Actor, Critic, InputScales
from agents.targets import bellman_target
from coe_mj.tabular import resolve_device


def target_copy(net: nn.Module) -> nn.Module:
    t = copy.deepcopy(net)
    for p in t.parameters():
        p.requires_grad_(False)
    return t


@torch.no_grad()
def polyak(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ_t ← (1 − τ) θ_t + τ θ."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


@contextmanager
def frozen(net: nn.Module) -> Iterator[None]:
    """Gradients flow through ``net`` to its inputs but not into its parameters."""
    params = list(net.parameters())
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


def adam(net: nn.Module, lr: float) -> torch.optim.Optimizer:
    return torch.optim.Adam(net.parameters(), lr=lr)


def step(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()


class DDPG:
    """DDPG with the value scale of paper §3 (``Q = γ^steps``)."""

    name = "ddpg"

    def __init__(self, cfg, adapter):
        self.cfg = cfg
        self.adapter = adapter
        self.device = resolve_device(cfg.device)
        self.gamma = float(cfg.gamma)
        scales = InputScales(adapter)
        self.actor = Actor(scales, adapter.action_low, adapter.action_high, cfg.hidden,
                           cfg.actor_layers).to(self.device)
        self.critic = Critic(scales, cfg.hidden, cfg.critic_layers).to(self.device)
        self.actor_t, self.critic_t = target_copy(self.actor), target_copy(self.critic)
        self.actor_opt = adam(self.actor, cfg.lr_actor)
        self.critic_opt = adam(self.critic, cfg.lr_critic)
        self.action_low = torch.as_tensor(adapter.action_low, dtype=torch.float32, device=self.device)
        self.action_high = torch.as_tensor(adapter.action_high, dtype=torch.float32, device=self.device)

    # ---- acting ---------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, state: np.ndarray, goal: np.ndarray, noise_std: float = 0.0,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """``clip(μ(s, g) + ε, low, high)`` with ``ε ~ N(0, noise_std²)`` (Algorithm 3, line 4)."""
        s = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        g = torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        a = self.actor(s, g).cpu().numpy()
        if noise_std > 0:
            a = a + rng.normal(0.0, noise_std, size=a.shape)
        return np.clip(a, self.adapter.action_low, self.adapter.action_high)

    @torch.no_grad()
    def subgoal(self, state: np.ndarray, action: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """The subgoal this agent would compose through (None: DDPG has no Generator)."""
        return None

    # ---- learning -------------------------------------------------------------------------------
    def prepare(self, sample) -> dict[str, float]:
        """Called once before the first update with a batch sampler; DDPG needs nothing."""
        return {}

    def critic_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            next_a = self.actor_t(b["next_state"], b["goal"])
            return bellman_target(b["terminal"], self.critic_t(b["next_state"], next_a, b["goal"]),
                                  self.gamma)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        y = self.critic_target(b)
        critic_loss = F.mse_loss(self.critic(b["state"], b["action"], b["goal"]), y)
        step(self.critic_opt, critic_loss)
        actor_loss = self.actor_step(b)
        self.update_targets()
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss}

    def actor_step(self, b: dict[str, torch.Tensor]) -> float:
        """Gradient ascent on Q(s, μ(s, g), g) (Algorithm 3, line 18)."""
        with frozen(self.critic):
            loss = -self.critic(b["state"], self.actor(b["state"], b["goal"]), b["goal"]).mean()
            step(self.actor_opt, loss)
        return loss.item()

    def update_targets(self) -> None:
        polyak(self.actor_t, self.actor, self.cfg.tau)
        polyak(self.critic_t, self.critic, self.cfg.tau)

    # ---- checkpoints ----------------------------------------------------------------------------
    def modules(self) -> dict[str, Any]:
        return {"actor": self.actor, "critic": self.critic, "actor_t": self.actor_t,
                "critic_t": self.critic_t, "actor_opt": self.actor_opt, "critic_opt": self.critic_opt}

    def state_dict(self) -> dict[str, Any]:
        return {k: m.state_dict() for k, m in self.modules().items()}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        for k, m in self.modules().items():
            m.load_state_dict(d[k])
