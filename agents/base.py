"""What every value-based goal agent shares: the update's shape, target networks, checkpoints.

An agent provides ``q(s, a, g)`` (the online critic for the taken action), ``q_t`` (the target
critic), ``v_t(s, g)`` (the target value of acting well from ``s``: ``Q_t(s, μ_t(s, g), g)`` for
DDPG, ``max_a Q_t(s, a, g)`` for DQN) and a ``policy_step``. One update (Algorithms 2 and 3) is:
target, critic step(s), policy step, extra steps (the COE Generator), target-network update.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.optim import Adam, adam  # noqa: F401  (the optimiser every agent builds; re-exported)
from agents.protocol import AgentBase
from agents.targets import bellman_target, speed_cap


def target_copy(net: nn.Module) -> nn.Module:
    t = copy.deepcopy(net)
    for p in t.parameters():
        p.requires_grad_(False)
    return t


@torch.no_grad()
def polyak(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ_t ← (1 − τ) θ_t + τ θ."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


def squared_error(q: torch.Tensor, y: torch.Tensor, w: torch.Tensor | None = None) -> torch.Tensor:
    """The (``w``-weighted) mean squared error of each critic's estimates ``q`` against ``y``, summed
    over critics: ``q`` is ``(batch,)`` for one critic, ``(k, batch)`` for k (``critics=2``)."""
    if w is None and q.dim() == 1:
        return F.mse_loss(q, y)
    e = (q - y) ** 2 if w is None else w * (q - y) ** 2
    return e.mean(dim=-1).sum()


def step(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    opt.zero_grad(set_to_none=True)
    loss.backward()
    _apply(opt)


def step_only(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    """One step of ``opt`` on ``loss`` with the gradients of ``opt``'s own parameters only: what
    :func:`step` computes for them with every other network's parameters frozen, bit for bit, without
    the gradients of the networks the loss passes through (the actor's step through the critic: no
    critic weight gradients, no ``requires_grad`` flips)."""
    params = [p for group in opt.param_groups for p in group["params"]]
    for p, g in zip(params, torch.autograd.grad(loss, params), strict=True):
        p.grad = g
    _apply(opt)


def _apply(opt: torch.optim.Optimizer) -> None:
    """``opt``'s step: :meth:`Adam.direct_step` for this module's Adam, ``step()`` for any other."""
    if isinstance(opt, Adam):
        opt.direct_step()
    else:
        opt.step()


class GoalAgent(AgentBase):
    """The shared shape of DDPG and DQN (and, through :class:`agents.coe.COEMixin`, their COE forms)."""

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        self.critic_bound = self.gamma if cfg.net.critic_bound == "gamma" else 1.0

    # to provide: q, q_t, v_t, v, features, act, policy_step, target_pairs, modules
    def q_fit(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """What the critic loss fits: ``Q(s, a, g)``, or every critic's estimate (``(k, batch)``) where
        there are k (DDPG with ``critics=2``)."""
        return self.q(s, a, g)

    def tensors(self, *arrays) -> list[torch.Tensor]:
        """float32 tensors on the agent's device."""
        return [torch.as_tensor(x, dtype=torch.float32, device=self.device) for x in arrays]

    @torch.no_grad()
    def value(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """``V(s, g)`` of the online networks, as numpy (value diagnostics)."""
        s, g = self.tensors(state, goal)
        return self.v(s, g).cpu().numpy()

    def critic_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            return bellman_target(b["terminal"], self.v_t(b["next_state"], b["goal"]), self.gamma)

    def critic_loss(self, q: torch.Tensor, y: torch.Tensor, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """Mean squared error against the target (per critic, summed over critics)."""
        return squared_error(q, y)

    def critic_step(self, b: dict[str, torch.Tensor], y: torch.Tensor) -> dict[str, float]:
        loss = self.critic_loss(self.q_fit(b["state"], b["action"], b["goal"]), y, b)
        step(self.critic_opt, loss)
        return {"critic_loss": loss.item()}

    def extra_steps(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        return {}

    def capped(self, y: torch.Tensor, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """``target_cap=speed``: :func:`agents.targets.speed_cap` with the adapter's
        :meth:`~envs.adapter.StateGoalAdapter.reach_steps` from the achieved goal of ``s'``; ``y`` as it
        is otherwise."""
        if self.cfg.target_cap == "none":
            return y
        lb = self.adapter.reach_steps(b["next_achieved"].cpu().numpy(), b["goal"].cpu().numpy())
        return speed_cap(y, lb, self.cfg.target_cap_slack, self.gamma)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        losses = self.critic_step(b, self.capped(self.critic_target(b), b))
        losses.update(self.policy_step(b))
        losses.update(self.extra_steps(b))
        self.update_targets()
        return losses

    def update_targets(self) -> None:
        for target, net in self.target_pairs():
            polyak(target, net, self.cfg.tau)
