"""Generalized Compositional Value Iteration (paper §4.2, Algorithm 1), in exact distance form.

Algorithm 1 keeps ``V(s, g)`` and each sweep sets ``V₂(s, g) = V(s, subg)·V(subg, g)`` with
``subg = ProduceSubgoal(s, g)``. Here every value is held as its exponent, ``V = γ^D`` with ``D`` an
integer step count and ``D = INF`` for ``V = 0`` (see :mod:`coe_mj.tabular.minplus`), so the product is a sum
and the best subgoal is the one with the least sum. The results are exact at any distance.

ProduceSubgoal is pluggable (:class:`SubgoalRule`):

* :class:`NextStateSubgoal` — Bellman value iteration, the special case of §4.2 where the subgoal is
  the best next state ``T(s, a)``;
* :class:`AllStatesSubgoal` — COE-VI, where the subgoal is the best of all states; a sweep is the
  (min,+) square of ``D`` and pairs closer than ``2^k`` are exact after ``k`` sweeps (§4.2.1).

Initialisation (``init``):

* ``"grounded"`` — Algorithm 1 lines 1–5: ``V = 0``, ``V(s, T(s, a)) = γ``, ``V(s, s) = 1``.
* ``"zero"`` — the textbook start of Bellman VI: ``V = 0`` except the goal itself, ``V(g, g) = 1``.
  Bellman VI from here needs ``d`` sweeps for a pair at distance ``d``, the paper's Table 1 "VI"
  column; from ``"grounded"`` it needs ``d − 1``. COE-VI needs ``"grounded"``: from zeros no product
  is ever non-zero (§4.2).

``V(g, g) = 1`` is kept in every sweep: the goal is terminal (paper §3).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from coe_base.errors import ConfigError
from coe_mj.tabular.boards import Board
from coe_mj.tabular.minplus import distance_dtype, minplus, minplus_argmin

INITS = ("grounded", "zero")


def one_step_costs(board: Board) -> np.ndarray:
    """(N, 4) exponent of ``V(s, T(s, a))`` after grounding: 1, or 0 for a move that stays put."""
    return (board.transitions != np.arange(board.n_states)[:, None]).astype(np.int64)


def initial_distances(board: Board, init: str, device: torch.device) -> tuple[torch.Tensor, int]:
    """The starting table ``D`` (``V = γ^D``) and its ``INF``."""
    if init not in INITS:
        raise ConfigError(f"unknown init {init!r}; allowed: {', '.join(INITS)}")
    n = board.n_states
    dtype, inf = distance_dtype(n)
    d = torch.full((n, n), inf, dtype=dtype)
    if init == "grounded":
        rows = np.repeat(np.arange(n), board.transitions.shape[1])
        d[torch.from_numpy(rows), torch.from_numpy(board.transitions.reshape(-1))] = 1
    d.fill_diagonal_(0)
    return d.to(device), inf


class SubgoalRule(ABC):
    """ProduceSubgoal of Algorithm 1 (line 8) and the update it induces (line 9)."""

    name: str

    @abstractmethod
    def produce(self, d: torch.Tensor, inf: int) -> torch.Tensor:
        """The subgoal chosen for every (s, g), as an (N, N) int64 tensor of states."""

    def first_factor(self, d: torch.Tensor, subgoals: torch.Tensor) -> torch.Tensor:
        """The exponent of ``V(s, subg)`` in the product; the table entry unless a rule knows better."""
        return d.gather(1, subgoals)

    def compose(self, d: torch.Tensor, inf: int) -> torch.Tensor:
        """One sweep: ``D₂(s, g) = D(s, subg) + D(subg, g)``, i.e. ``V₂ = V(s, subg)·V(subg, g)``.
        Rules override this with a fused form that gives the same table faster."""
        sub = self.produce(d, inf)
        cols = torch.arange(d.shape[1], device=d.device).expand_as(sub)
        total = self.first_factor(d, sub).to(torch.int32) + d[sub, cols].to(torch.int32)
        out = total.clamp_(max=inf).to(d.dtype)
        return out.fill_diagonal_(0)


class NextStateSubgoal(SubgoalRule):
    """Bellman VI as a special case (§4.2): ``subg = argmax_a V(s, T(s, a))·V(T(s, a), g)``.

    ``V(s, T(s, a))`` is the known one-step value γ (γ⁰ = 1 for a move that stays): Algorithm 1 line 3
    sets it and no sweep changes it, and under the ``"zero"`` start it is the reward model of the
    textbook backup ``V(s, g) = max_a γ·V(T(s, a), g)``.
    """

    name = "vi"

    def __init__(self, board: Board, device: torch.device):
        self.transitions = torch.from_numpy(board.transitions).to(device)
        self.costs = torch.from_numpy(one_step_costs(board)).to(device)

    def _totals(self, d: torch.Tensor) -> torch.Tensor:
        # (A, N, N): exponent of V(s, T(s,a))·V(T(s,a), g) for every move a
        return self.costs.T[:, :, None].to(torch.int32) + d[self.transitions.T].to(torch.int32)

    def produce(self, d: torch.Tensor, inf: int) -> torch.Tensor:
        best = self._totals(d).argmin(dim=0)  # lowest move index on ties
        return self.transitions.gather(1, best)

    def first_factor(self, d: torch.Tensor, subgoals: torch.Tensor) -> torch.Tensor:
        stays = subgoals == torch.arange(d.shape[0], device=d.device)[:, None]
        return (~stays).to(d.dtype)

    def compose(self, d: torch.Tensor, inf: int) -> torch.Tensor:
        out = torch.full_like(d, inf)
        for a in range(self.transitions.shape[1]):
            step = d[self.transitions[:, a]] + self.costs[:, a, None].to(d.dtype)
            torch.minimum(out, step, out=out)
        return out.clamp_(max=inf).fill_diagonal_(0)


class AllStatesSubgoal(SubgoalRule):
    """COE-VI (§4.2): ``subg = argmax_{m ∈ S} V(s, m)·V(m, g)``; a sweep is ``D₂ = D ⊗ D`` in (min,+)."""

    name = "coe"

    def produce(self, d: torch.Tensor, inf: int) -> torch.Tensor:
        return minplus_argmin(d, d, inf)

    def compose(self, d: torch.Tensor, inf: int) -> torch.Tensor:
        return minplus(d, d, inf).fill_diagonal_(0)


@dataclass
class VIResult:
    """The outcome of a value-iteration run.

    Attributes:
        distances: final (N, N) table ``D`` (``V = γ^D``), on the device it ran on.
        inf: the "unreachable" value of ``distances``.
        sweeps: sweeps that changed the table (the last one changed nothing and is not counted).
        sweeps_run: all sweeps run, the final confirming sweep included.
        seconds: wall time of the sweeps alone.
    """

    distances: torch.Tensor
    inf: int
    sweeps: int
    sweeps_run: int
    seconds: float


SweepCallback = Callable[[int, torch.Tensor, int], None]


def value_iteration(
    board: Board,
    rule: SubgoalRule,
    init: str = "grounded",
    device: torch.device | None = None,
    max_sweeps: int | None = None,
    on_sweep: SweepCallback | None = None,
) -> VIResult:
    """Algorithm 1: start from ``init`` and apply ``rule`` until a sweep changes nothing.

    ``on_sweep(k, D, inf)`` is called with the table after ``k`` sweeps (``k = 0``: after init);
    its time is not counted in ``seconds``.
    """
    import time

    device = device or torch.device("cpu")
    if isinstance(rule, AllStatesSubgoal) and init != "grounded":
        raise ConfigError("COE-VI needs init='grounded': from zeros every product stays zero (§4.2)")
    d, inf = initial_distances(board, init, device)
    limit = max_sweeps if max_sweeps is not None else board.n_states + 1
    if on_sweep:
        on_sweep(0, d, inf)
    seconds, k = 0.0, 0
    changed_sweeps = 0
    while k < limit:
        _sync(device)
        t0 = time.perf_counter()
        new = rule.compose(d, inf)
        same = bool(torch.equal(new, d))
        _sync(device)
        seconds += time.perf_counter() - t0
        k += 1
        d = new
        if same:
            break
        changed_sweeps = k
        if on_sweep:
            on_sweep(k, d, inf)
    return VIResult(distances=d, inf=inf, sweeps=changed_sweeps, sweeps_run=k, seconds=seconds)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def to_numpy_distances(d: torch.Tensor, inf: int) -> np.ndarray:
    """int64 copy with ``-1`` for unreachable, the convention of
    :func:`coe_mj.tabular.boards.bfs_distances`."""
    out = d.cpu().numpy().astype(np.int64)
    out[out >= inf] = -1
    return out


def values(d: torch.Tensor, inf: int, gamma: float) -> np.ndarray:
    """``V = γ^D`` in float64 (0 where unreachable). Underflows to 0 for very long distances: compare
    distances, not these values, when exactness matters."""
    if not (0.0 < gamma < 1.0):
        raise ConfigError(f"gamma must be in (0, 1), got {gamma}")
    dn = d.cpu().numpy().astype(np.float64)
    return np.where(dn >= inf, 0.0, np.power(gamma, dn))
