"""The three dense networks of paper §6.2: actor and Generator end in a tanh scaled to their box,
the critic in a sigmoid (values are γ^steps, in (0, 1)).

``bound`` scales the critic's sigmoid: 1 is the paper's head; ``γ`` (``critic_bound="gamma"``) is the
tightest bound that holds for every pair, since reaching a goal takes at least one step and the
transition that reaches it is worth ``γ`` (§3). Under COE it also removes the composition's
undiscounted fixed point: with ``Q ≤ γ`` everywhere, ``Q(s, a, m)·V(m, g) ≤ γ·Q(s, a, m)`` even for
the trivial subgoal ``m = g``, so no subgoal can keep a value up on its own."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class InputScale(nn.Module):
    """``(x − center) / scale`` with fixed vectors from the env's known bounds (positions and goals by
    the goal box, velocities by their typical size), so inputs are O(1) whatever the arena size."""

    def __init__(self, center: np.ndarray, scale: np.ndarray):
        super().__init__()
        self.register_buffer("center", torch.as_tensor(center, dtype=torch.float32))
        self.register_buffer("inv_scale", 1.0 / torch.as_tensor(scale, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.center) * self.inv_scale


def mlp(inputs: int, hidden: int, layers: int, outputs: int, norm: InputScale | None = None,
        layer_norm: bool = False) -> nn.Sequential:
    """``layers`` hidden ReLU layers of width ``hidden``, then a linear output. The ReLUs work in place
    on their linear layer's output (which no backward pass reads): the same values and gradients,
    bit for bit, one allocation fewer per layer (~5% of a ``fast`` COE-DDPG update on this CPU).
    ``layer_norm``: a layer normalisation (Ba et al. 2016; learned gain and bias) after each hidden
    layer's ReLU (OGBench's value networks are layer-normalised; the place after the ReLU is our choice)."""
    mods: list[nn.Module] = [norm] if norm is not None else []
    width = inputs
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.ReLU(inplace=True)]
        if layer_norm:
            mods.append(nn.LayerNorm(hidden))
        width = hidden
    mods.append(nn.Linear(width, outputs))
    return nn.Sequential(*mods)


class BoxHead(nn.Module):
    """tanh scaled into ``[low, high]``."""

    def __init__(self, low: np.ndarray, high: np.ndarray):
        super().__init__()
        low_t = torch.as_tensor(low, dtype=torch.float32)
        high_t = torch.as_tensor(high, dtype=torch.float32)
        self.register_buffer("center", (high_t + low_t) / 2)
        self.register_buffer("halfwidth", (high_t - low_t) / 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.center + self.halfwidth * torch.tanh(x)


class Actor(nn.Module):
    """μ(s, g) → action in the action box."""

    def __init__(self, scales: InputScales, action_low, action_high, hidden: int, layers: int):
        super().__init__()
        self.net = mlp(scales.dims("s", "g"), hidden, layers, len(action_low), scales.norm("s", "g"))
        self.head = BoxHead(action_low, action_high)

    def preactivation(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """The head's input ``x``, with ``μ(s, g) = centre + halfwidth·tanh(x)``."""
        return self.net(torch.cat([s, g], dim=-1))

    def forward(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.head(self.preactivation(s, g))


class Critic(nn.Module):
    """Q(s, a, g) ∈ (0, bound) through a scaled sigmoid; ``layer_norm``: see :func:`mlp`."""

    def __init__(self, scales: InputScales, hidden: int, layers: int, bound: float = 1.0,
                 layer_norm: bool = False):
        super().__init__()
        self.net = mlp(scales.dims("s", "a", "g"), hidden, layers, 1, scales.norm("s", "a", "g"), layer_norm)
        self.bound = float(bound)

    def forward(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.bound * torch.sigmoid(self.net(torch.cat([s, a, g], dim=-1))).squeeze(-1)

    def each(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """The estimate(s) the loss fits: for one critic, its value (``(batch,)``)."""
        return self(s, a, g)


class TwinCritic(nn.Module):
    """Two critics ``Q_1, Q_2`` (``critics=2``): clipped double Q learning (TD3, Fujimoto et al. 2018);
    ``member()`` builds each (default: a :class:`Critic`).
    ``forward`` is the pessimistic value ``min(Q_1, Q_2)``, what every target, the actor and the
    Generator read; :meth:`each` is both estimates, stacked, for the loss (both fit the same target)."""

    def __init__(self, scales: InputScales, hidden: int, layers: int, bound: float = 1.0, member=None):
        super().__init__()
        member = member or (lambda: Critic(scales, hidden, layers, bound))
        self.members = nn.ModuleList([member() for _ in range(2)])

    def each(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """``(2, batch)``: both critics' estimates."""
        return torch.stack([c(s, a, g) for c in self.members])

    def forward(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.each(s, a, g).min(dim=0).values


class QNetwork(nn.Module):
    """Q(s, ·, g) ∈ (0, bound)^n for n discrete actions (DQN, paper appendix A)."""

    def __init__(self, scales: InputScales, n_actions: int, hidden: int, layers: int, bound: float = 1.0):
        super().__init__()
        self.net = mlp(scales.dims("s", "g"), hidden, layers, n_actions, scales.norm("s", "g"))
        self.bound = float(bound)

    def forward(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.bound * torch.sigmoid(self.net(torch.cat([s, g], dim=-1)))


class Generator(nn.Module):
    """G(s, a, g) → a subgoal in the goal box (§5.2)."""

    def __init__(self, scales: InputScales, goal_low, goal_high, hidden: int, layers: int):
        super().__init__()
        self.net = mlp(scales.dims("s", "a", "g"), hidden, layers, len(goal_low), scales.norm("s", "a", "g"))
        self.head = BoxHead(goal_low, goal_high)

    def forward(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.head(self.net(torch.cat([s, a, g], dim=-1)))


class InputScales:
    """Centers and scales of states, actions and goals, from the adapter."""

    def __init__(self, adapter):
        goal_c = (adapter.goal_high + adapter.goal_low) / 2
        goal_s = (adapter.goal_high - adapter.goal_low) / 2
        if adapter.n_actions:  # discrete actions enter as one-hot vectors
            act_c, act_s = np.zeros(adapter.n_actions), np.ones(adapter.n_actions)
        else:
            act_c = (adapter.action_high + adapter.action_low) / 2
            act_s = (adapter.action_high - adapter.action_low) / 2
        vel = np.full(adapter.velocity_dims, adapter.velocity_scale)
        if adapter.state_center is not None:  # the robot families: measured once (envs.robots)
            state = (adapter.state_center, adapter.state_scale)
        else:
            state = (np.concatenate([goal_c, np.zeros_like(vel)]), np.concatenate([goal_s, vel]))
        goal_s = np.maximum(goal_s, 0.01)  # FetchPush's goals have one z: no zero scale
        self.parts = {
            "s": state,
            "a": (act_c, act_s),
            "g": (goal_c, goal_s),
        }

    def dims(self, *names: str) -> int:
        return sum(len(self.parts[n][0]) for n in names)

    def norm(self, *names: str) -> InputScale:
        return InputScale(np.concatenate([self.parts[n][0] for n in names]),
                          np.concatenate([self.parts[n][1] for n in names]))
