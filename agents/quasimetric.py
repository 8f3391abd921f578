"""Distances that obey the triangle inequality by construction: the heads of QRL and MRN.

COE's equation ``V*(s, g) = max_m V*(s, m)·V*(m, g)`` is, in ``d = log_γ V``, ``d(s, g) = min_m d(s, m) +
d(m, g)``: a shortest-path (quasi)metric. These heads make ``d(x, z) ≤ d(x, y) + d(y, z)`` and
``d(x, x) = 0`` hold for every input, so the inequality half of the equation is free and learning only
has to push it to equality along optimal paths.

* :func:`iqe` — Interval Quasimetric Embedding (Wang & Isola, 2022; QRL, Wang et al. 2023): latents cut
  into ``c`` components of ``k`` numbers; component ``i``'s distance is the length of the union of the
  intervals ``[x_ij, max(x_ij, y_ij)]``; the components are combined by ``α·max + (1 − α)·mean`` (the
  ``maxmean`` reduction, α learned).
* :class:`MRNCritic` — Metric Residual Network (Liu et al., 2022): ``D = ‖h_sym(f(s, a)) −
  h_sym(φ(s, g))‖ + max_j relu(h_asym(f(s, a)) − h_asym(φ(s, g)))_j``, a symmetric ℓ2 part (the l2
  norm, as the MRN README's fix says, not its square) and an asymmetric max-residual part.
"""

from __future__ import annotations

import torch
from torch import nn

from agents.networks import InputScales, mlp


def interval_union_length(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """The length of ``∪_j [x_j, max(x_j, y_j)]`` over the last dim (any leading dims): the intervals
    sorted by start, each adds what it reaches past every earlier one's end."""
    start, order = torch.sort(x, dim=-1)
    end = torch.gather(torch.maximum(x, y), -1, order)
    reach = torch.cummax(end, dim=-1).values  # the farthest end of the intervals up to each one
    before = torch.cat([torch.full_like(reach[..., :1], -torch.inf), reach[..., :-1]], dim=-1)
    return torch.relu(end - torch.maximum(start, before)).sum(-1)


def iqe(x: torch.Tensor, y: torch.Tensor, components: int, alpha: torch.Tensor | float) -> torch.Tensor:
    """IQE distance of latents ``x → y`` (``(..., c·k)``): per component the interval-union length,
    then ``α·max + (1 − α)·mean`` over the ``c`` components."""
    shape = (*x.shape[:-1], components, x.shape[-1] // components)
    d = interval_union_length(x.reshape(shape), y.reshape(shape))
    return alpha * d.max(-1).values + (1 - alpha) * d.mean(-1)


class IQEHead(nn.Module):
    """:func:`iqe` with its learned mixing weight ``α = sigmoid(raw)`` (raw starts at 0: α = ½)."""

    def __init__(self, dim: int, dim_per_component: int = 8):
        super().__init__()
        if dim % dim_per_component:
            raise ValueError(f"IQE: latent size {dim} is not a multiple of the component size "
                             f"{dim_per_component}")
        self.components = dim // dim_per_component
        self.raw_alpha = nn.Parameter(torch.zeros(()))

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return iqe(x, y, self.components, torch.sigmoid(self.raw_alpha))


def mrn_distance(sym_x: torch.Tensor, sym_y: torch.Tensor, asym_x: torch.Tensor, asym_y: torch.Tensor
                 ) -> torch.Tensor:
    """MRN's ``D = sqrt(mean((sym_x − sym_y)²)) + max_j relu(asym_x − asym_y)_j`` (its ``CriticAsymMax``
    with the README's fix: the symmetric part is a root-mean-square, an l2 norm up to scale)."""
    sym = (sym_x - sym_y).square().mean(-1).sqrt()
    return sym + torch.relu(asym_x - asym_y).max(-1).values


class MRNCritic(nn.Module):
    """``Q(s, a, g) = bound·γ^D(s, a, g)`` with :func:`mrn_distance` of the embeddings ``f(s, a)`` and
    ``φ(s, g)`` through the shared heads ``h_sym`` and ``h_asym`` (MRN's architecture: two ReLU layers
    per embedding, one hidden layer per head, ``embed`` outputs). MRN writes ``Q = −D`` against rewards
    of −1 a step; on this benchmark's scale ``Q = γ^steps`` the same distance reads as ``γ^D``, so ``D``
    is in steps and the Bellman and COE targets apply unchanged."""

    def __init__(self, scales: InputScales, hidden: int, layers: int, bound: float, gamma: float,
                 embed: int = 16):
        super().__init__()
        body = max(1, layers - 1)
        self.f = mlp(scales.dims("s", "a"), hidden, body - 1, hidden, scales.norm("s", "a"))
        self.phi = mlp(scales.dims("s", "g"), hidden, body - 1, hidden, scales.norm("s", "g"))
        self.sym = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, embed))
        self.asym = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, embed))
        self.bound = float(bound)
        self.log_gamma = float(torch.log(torch.tensor(gamma, dtype=torch.float64)))

    def distance(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        fx, fy = self.f(torch.cat([s, a], -1)), self.phi(torch.cat([s, g], -1))
        return mrn_distance(self.sym(fx), self.sym(fy), self.asym(fx), self.asym(fy))

    def forward(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self.bound * torch.exp(self.log_gamma * self.distance(s, a, g))

    def each(self, s: torch.Tensor, a: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return self(s, a, g)
