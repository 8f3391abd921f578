"""The value targets, each written once (paper §3, §5.1, §5.4, Algorithm 3 line 16).

Values are on the scale ``Q(s, a, g) = γ^(steps to reach g)``: the transition that reaches ``g`` is
worth ``γ`` (the paper's reward ``r(s, g) = γ·1{s = g}``, §3) and the episode ends there. Truncation by
the time limit is not termination: ``terminal`` is set only by success.
"""

from __future__ import annotations

import numpy as np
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


def composed_value(to_subgoal: torch.Tensor, from_subgoal: torch.Tensor, join: float = 1.0) -> torch.Tensor:
    """A composed value ``γ^c·Q_t(s, a, m)·V_t(m, g)`` (§4's product through one subgoal ``m``; ``join`` =
    ``γ^c``, the junction cost of ``junction=radius``, 1 by default)."""
    return join * to_subgoal * from_subgoal


def combine_targets(terminal: torch.Tensor, bellman: torch.Tensor | None,
                    composed: list[tuple[torch.Tensor, torch.Tensor | None]], mode: str,
                    gamma: float) -> torch.Tensor:
    """The COE target from several composed values (the stabilised forms; docs/findings.md).

    ``composed`` holds ``(value, rows)`` pairs, ``value = Q_t(s, a, m)·V_t(m, g)`` for one subgoal
    source and ``rows`` the mask of rows that have it (None: every row):

    * ``replace`` (the paper's form): the largest composed value where a row has one, the Bellman
      target elsewhere (with the Generator alone, ``y = Q_t(s, a, m)·V_t(m, g)`` on every row);
    * ``max``: ``max(Bellman target, composed values)``;
    * ``expectile``: as ``replace``; the critic then fits the composed rows (:func:`composed_rows`) with
      the expectile loss.

    A transition that reaches ``g`` keeps ``γ`` in every form (:func:`coe_target`).
    """
    best = None
    has = torch.zeros_like(terminal)
    for value, rows in composed:
        v = value if rows is None else torch.where(rows, value, torch.zeros_like(value))
        best = v if best is None else torch.maximum(best, v)
        has = has | (torch.ones_like(terminal) if rows is None else rows)
    if mode == "max":
        y = bellman if best is None else torch.maximum(bellman, best)
    elif bellman is None:
        y = best
    else:
        y = torch.where(has, best, bellman)
    return coe_target(terminal, y, torch.ones_like(y), gamma)


def composed_rows(terminal: torch.Tensor, has_subgoal: torch.Tensor | None) -> torch.Tensor:
    """The rows whose target :func:`combine_targets` composes (``replace``/``expectile``): every row that
    does not reach its goal, or with in-sample subgoals alone, those of them that have one."""
    return ~terminal if has_subgoal is None else has_subgoal & ~terminal


def speed_cap(y: torch.Tensor, lower_bound_steps: np.ndarray, slack: float, gamma: float) -> torch.Tensor:
    """``target_cap=speed`` (not the paper's): ``min(y, γ^(1 + max(0, L − slack)))`` with ``L`` a lower bound
    on the steps from ``s'`` to ``g`` (a speed limit, so ``Q*`` is never cut)."""
    lb = np.maximum(lower_bound_steps - slack, 0)
    return torch.minimum(y, torch.as_tensor(gamma ** (1.0 + lb), dtype=y.dtype, device=y.device))


def expectile_weights(q: torch.Tensor, y: torch.Tensor, tau: float) -> torch.Tensor:
    """``2·|τ − 1(y < q)|``: the expectile loss's weights, scaled so that τ = 0.5 is the plain MSE
    (IQL, Kostrikov et al. 2022; TRL's soft max over in-sample subgoals)."""
    return 2.0 * torch.where(y < q, 1.0 - tau, tau)
