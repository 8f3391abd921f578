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

from agents.protocol import AgentBase
from agents.targets import bellman_target


def target_copy(net: nn.Module) -> nn.Module:
    t = copy.deepcopy(net)
    for p in t.parameters():
        p.requires_grad_(False)
    return t


@torch.no_grad()
def polyak(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ_t ← (1 − τ) θ_t + τ θ."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


class Adam(torch.optim.Adam):
    """``torch.optim.Adam`` with :meth:`direct_step`: the fused step (``fused=True``) as the fused
    path's own two calls, ``step += 1`` on every parameter's counter and ``torch._fused_adam_``, on
    lists built once, without the ``Optimizer.step`` wrapper around them (step hooks, the profiler's
    ``record_function``, grad-mode contexts, regrouping the tensors by device on every call). The
    update, the states it makes on the first step and the checkpoints are torch's, bit for bit
    (tests/test_agents.py), at ~110 µs instead of ~210-320 µs per step of a 34k-parameter network on
    this CPU: at the ``fast`` preset's width (128) an update is small matrix products, and DDPG makes
    two optimiser steps per update, COE-DDPG four. ``step`` is torch's, unchanged; step hooks are not
    run by :meth:`direct_step` (nothing here registers one).

    ``add_param_group``, ``zero_grad``, ``state_dict`` and ``load_state_dict`` are torch's own code
    without its ``torch._disable_dynamo`` wrapper, which imports ``torch._dynamo`` on the first call:
    2.8-6.5 s of every process that builds an optimiser on this machine (the demo's two, each sweep
    job, each CLI call), for a compiler nothing here uses. (Under ``torch.compile`` the wrapper kept
    these calls out of the graph; nothing compiles them here.)"""

    def __init__(self, params, lr: float, fused: bool = True):
        super().__init__(params, lr=lr, fused=fused)
        self._direct: tuple[list, list, list] | None = None

    def add_param_group(self, param_group: dict) -> None:
        torch.optim.Optimizer.add_param_group.__wrapped__(self, param_group)

    def state_dict(self) -> dict:
        return torch.optim.Optimizer.state_dict.__wrapped__(self)

    def load_state_dict(self, state_dict) -> None:
        torch.optim.Optimizer.load_state_dict.__wrapped__(self, state_dict)
        self._direct = None

    def zero_grad(self, set_to_none: bool = True) -> None:
        torch.optim.Optimizer.zero_grad.__wrapped__(self, set_to_none)

    def direct_step(self) -> None:
        """``step()``, made directly where it is plain fused Adam on one parameter group of float
        tensors with every gradient present (else through ``step``)."""
        group = self.param_groups[0]
        params = group["params"]
        plain = len(self.param_groups) == 1 and group["fused"] and not (
            group["amsgrad"] or group["differentiable"] or group["maximize"] or group["weight_decay"])
        grads = [p.grad for p in params]
        if not plain or any(g is None for g in grads) or any(not p.is_floating_point() for p in params):
            self.step()
            return
        if self._direct is None:
            states = [self.state[p] for p in params]
            if not any(states):  # the first step: the states torch.optim.Adam makes (its _init_group)
                for p, st in zip(params, states, strict=True):
                    st["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
                    st["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    st["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            elif not all(states):
                self.step()
                return
            self._direct = ([st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states],
                            [st["step"] for st in states])
        exp_avgs, exp_avg_sqs, steps = self._direct
        beta1, beta2 = group["betas"]
        with torch.no_grad():
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False,
                               lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0, eps=group["eps"],
                               maximize=False, grad_scale=None, found_inf=None)


def adam(net: nn.Module, lr: float, fused: bool = True) -> torch.optim.Optimizer:
    """Adam (the paper's optimiser, §6.2); ``fused``: PyTorch's single-kernel implementation (made
    directly by :class:`Adam`), the same algorithm as the per-tensor loop (its default on CPU) with
    different rounding in the last bits, and several times faster per step on this CPU
    (``scripts/bench_agents.py``)."""
    return Adam(net.parameters(), lr=lr, fused=fused)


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
        self.critic_bound = self.gamma if cfg.critic_bound == "gamma" else 1.0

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
        """``target_cap=speed``: ``min(y, γ^(1 + max(0, L(s', g) − slack)))`` with ``L`` the adapter's
        :meth:`~envs.adapter.StateGoalAdapter.reach_steps` from the achieved goal of ``s'`` (a speed
        limit: a lower bound on the true steps, so ``Q*`` is never cut); ``y`` as it is otherwise."""
        if self.cfg.target_cap == "none":
            return y
        lb = self.adapter.reach_steps(b["next_achieved"].cpu().numpy(), b["goal"].cpu().numpy())
        lb = np.maximum(lb - self.cfg.target_cap_slack, 0)
        cap = torch.as_tensor(self.gamma ** (1.0 + lb), dtype=y.dtype, device=y.device)
        return torch.minimum(y, cap)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        losses = self.critic_step(b, self.capped(self.critic_target(b), b))
        losses.update(self.policy_step(b))
        losses.update(self.extra_steps(b))
        self.update_targets()
        return losses

    def update_targets(self) -> None:
        for target, net in self.target_pairs():
            polyak(target, net, self.cfg.tau)
