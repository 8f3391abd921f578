"""The value targets, each written once (paper §3, §5.1, §5.4, Algorithm 3 line 16).

Values are on the scale ``Q(s, a, g) = γ^(steps to reach g)``: the transition that reaches ``g`` is
worth ``γ`` (the paper's reward ``r(s, g) = γ·1{s = g}``, §3) and the episode ends there. Truncation by
the time limit is not termination: ``terminal`` is set only by success.
"""

from __future__ import annotations

import torch


def bellman_target(terminal: torch.Tensor, next_value: torch.Tensor, gamma: float) -> torch.Tensor:
    """DDPG: ``y = γ`` if ``s'`` reaches ``g``, else ``γ · Q_t(s', μ_t(s', g), g)``."""
    return gamma * torch.where(terminal, torch.ones_like(next_value), next_value)


def coe_target(terminal: torch.Tensor, to_subgoal: torch.Tensor, from_subgoal: torch.Tensor,
               gamma: float) -> torch.Tensor:
    """COE-DDPG (Algorithm 3, line 16): ``y = Q_t(s, a, m) · Q_t(m, μ_t(m, g), g)`` with
    ``m = G_t(s, a, g)``; a transition that reaches ``g`` keeps the exact value ``γ``, as in
    :func:`bellman_target` (the Generator's objective carries the same ``(1 − d)`` mask, §5.2)."""
    return torch.where(terminal, torch.full_like(to_subgoal, gamma), to_subgoal * from_subgoal)
