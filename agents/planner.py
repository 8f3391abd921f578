"""Planning over landmarks with learned distances at act time (issue "long horizons").

An agent that heads for a far goal asks its critic the question it answers worst (long range, behind
walls); one that heads for a waypoint asks short-range questions, which every critic here answers well.
This is Search on the Replay Buffer (Eysenbach et al., NeurIPS 2019): a graph over states from the
replay buffer, edge weights the critic's distances cut at a maximum (their MaxDist), shortest paths,
and the policy heads for the next waypoint. Here the shortest paths are COE value iteration in
distance form (paper §4.2: ``V₂(s, g) = max_m V(s, m)·V(m, g)`` is ``D₂ = min_m D(s, m) + D(m, g)``
with ``V = γ^D``), ``⌈log₂ K⌉`` (min,+) squarings of the ``K × K`` matrix of learned distances.

* **Landmarks**: ``K`` transitions from the buffer, farthest-point (greedy on their achieved goals,
  from a random first one, over a random pool of candidates) or uniform; a landmark is its stored
  ``s'`` (where the agent stands when it gets there) and its achieved goal (what the actor is asked to
  reach). Refreshed by the trainer every ``planner_refresh`` env steps and before every evaluation.
* **Distances**: ``D(x, y) = log_γ V(x, y)``, ``V`` the agent's ``value_fn`` (for DDPG and COE-DDPG the
  target critic's ``Q_t(x, μ_t(x, y), y)``), in one batched pass for the ``K²`` landmark pairs; edges
  longer than ``max_steps`` are removed (``∞``).
* **Acting**: per step and slot, the distances from the state to every landmark (``B × K`` values in
  one pass) and from every landmark to the goal (once per goal), the best path
  ``min_{i,j} D(s, l_i) + P(l_i, l_j) + D(l_j, g)`` over first landmarks ``l_i`` the agent has not
  reached yet (``D(s, l_i) ≥ 1``: a goal is a region, and a landmark within its radius counts as
  reached), and the waypoint: among the first landmarks of paths within ``tolerance`` steps of the
  best, the farthest from ``s``. The goal itself is pursued where it is within ``max_steps``, no
  path through the graph is shorter than the direct distance, or no path exists.

Choices the paper and SoRB leave open, here config fields: ``K`` (``planner_landmarks``), the cut
(``planner_max_steps``), the selection, the tolerance, the refresh interval. The cost per env step and
per refresh is measured by :meth:`LandmarkPlanner.cost` (seconds, accumulated).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import torch

SELECTIONS = ("farthest", "uniform")
#: ``step``: a new best path at every step; ``reach``: SoRB's way, a path planned when a slot's goal is
#: new and followed landmark by landmark, each passed once the agent is within a step of it
REPLANS = ("step", "reach")
#: values below this are treated as unreachable (``D = ∞``)
V_FLOOR = 1e-12


def steps_of(values: np.ndarray | torch.Tensor, gamma: float):
    """``log_γ V``, the learned number of steps (``∞`` where ``V`` is below :data:`V_FLOOR`)."""
    if isinstance(values, torch.Tensor):
        v = values.double()
        return torch.where(v > V_FLOOR, torch.log(v.clamp(min=V_FLOOR)) / math.log(gamma),
                           torch.full_like(v, math.inf)).clamp(min=0.0)
    v = np.asarray(values, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.where(v > V_FLOOR, np.log(np.maximum(v, V_FLOOR)) / math.log(gamma), np.inf).clip(min=0.0)


def shortest_paths(d: torch.Tensor, with_next: bool = False):
    """All-pairs shortest path lengths of the float distance matrix ``d`` (``∞`` = no edge) by
    repeated (min,+) squaring, ``P ← min(P, min_m P[:, m] + P[m, :])``: paths of up to ``2^k`` edges
    after ``k`` squarings, so ``⌈log₂ K⌉`` of them reach every shortest path (paper §4.2, Table 1).
    ``with_next``: also the first hop of each path, ``nxt[i, j]`` (``j`` for an edge, ``i`` for ``i = j``;
    ``-1`` where no path), kept through the squarings: a path improved through ``m`` starts as ``i → m``."""
    p = d.clone()
    p.fill_diagonal_(0.0)
    k = len(p)
    nxt = torch.where(torch.isfinite(p), torch.arange(k).expand(k, k), torch.full((k, k), -1))
    for _ in range(max(1, math.ceil(math.log2(max(k, 2))))):
        via, m = (p[:, :, None] + p[None, :, :]).min(dim=1)
        better = via < p
        nxt = torch.where(better, nxt.gather(1, m), nxt)
        p = torch.where(better, via, p)
    return (p, nxt) if with_next else p


def farthest_points(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``k`` points chosen greedily, each the farthest from those chosen so far (a random
    first one): a cover of the places the buffer has reached."""
    k = min(k, len(points))
    chosen = [int(rng.integers(len(points)))]
    near = np.linalg.norm(points - points[chosen[0]], axis=-1)
    for _ in range(k - 1):
        i = int(np.argmax(near))
        chosen.append(i)
        near = np.minimum(near, np.linalg.norm(points - points[i], axis=-1))
    return np.asarray(chosen, dtype=np.int64)


class LandmarkPlanner:
    """Waypoints for a goal-conditioned actor from a landmark graph of learned distances.

    ``value_fn(states, goals) -> values`` (tensors in, a tensor out, no gradient) is the value the
    distances come from; ``gamma`` its discount."""

    def __init__(self, value_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], gamma: float,
                 landmarks: int = 100, max_steps: float = 30.0, selection: str = "farthest",
                 tolerance: float = 1.0, candidates: int = 20_000, device: str | torch.device = "cpu",
                 replan: str = "step"):
        if selection not in SELECTIONS:
            raise ValueError(f"planner selection must be one of {SELECTIONS}, got {selection!r}")
        if replan not in REPLANS:
            raise ValueError(f"planner replan must be one of {REPLANS}, got {replan!r}")
        self.replan = replan
        #: ``reach``: per slot, the goal planned for, the landmark pursued and the path's last landmark
        #: (``-1``: the goal itself), and the steps since the landmark was set
        self._slot: dict[str, np.ndarray] | None = None
        self.value_fn = value_fn
        self.gamma = float(gamma)
        self.k = int(landmarks)
        self.max_steps = float(max_steps)
        self.selection = selection
        self.tolerance = float(tolerance)
        self.candidates = int(candidates)
        self.device = torch.device(device)
        self.states: torch.Tensor | None = None  # [K, state_dim]
        self.goals: torch.Tensor | None = None  # [K, goal_dim]: what the actor is asked to reach
        self.paths: torch.Tensor | None = None  # [K, K] shortest path lengths
        self._to_goal: tuple[np.ndarray, torch.Tensor] | None = None  # goals -> [K, B] distances
        self.seconds = {"refresh": 0.0, "plan": 0.0}
        self.calls = {"refresh": 0, "plan": 0, "plan_rows": 0}

    @property
    def ready(self) -> bool:
        return self.paths is not None

    # ---- the graph ---------------------------------------------------------------------------------
    def distances(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Learned steps from each state to each goal (pairwise rows), in one pass."""
        with torch.no_grad():
            return steps_of(self.value_fn(states, goals), self.gamma)

    def cut(self, d: torch.Tensor, at_least: float = 0.0) -> torch.Tensor:
        """``d`` where it is in ``[at_least, max_steps]`` (an edge the graph keeps), else ``∞``."""
        return torch.where((d <= self.max_steps) & (d >= at_least), d, torch.full_like(d, math.inf))

    def refresh(self, next_states: np.ndarray, achieved: np.ndarray, rng: np.random.Generator) -> None:
        """Choose the landmarks from stored transitions (``s'`` and its achieved goal) and rebuild the
        graph: the ``K × K`` learned distances, edges over ``max_steps`` cut, shortest paths."""
        t0 = time.perf_counter()
        n = len(achieved)
        pool = rng.choice(n, size=self.candidates, replace=False) if n > self.candidates else np.arange(n)
        if self.selection == "farthest":
            pick = pool[farthest_points(achieved[pool], self.k, rng)]
        else:
            pick = rng.choice(pool, size=min(self.k, len(pool)), replace=False)
        dev = self.device
        self.states = torch.as_tensor(next_states[pick], dtype=torch.float32, device=dev)
        self.goals = torch.as_tensor(achieved[pick], dtype=torch.float32, device=dev)
        k = len(pick)
        rows, cols = torch.meshgrid(torch.arange(k, device=dev), torch.arange(k, device=dev), indexing="ij")
        d = self.distances(self.states[rows.reshape(-1)], self.goals[cols.reshape(-1)]).reshape(k, k)
        d = self.cut(d)
        self.paths, self.next_hop = shortest_paths(d, with_next=True)
        self._to_goal = None
        self._slot = None
        self.seconds["refresh"] += time.perf_counter() - t0
        self.calls["refresh"] += 1

    # ---- acting ------------------------------------------------------------------------------------
    def _landmarks_to(self, goals: np.ndarray) -> torch.Tensor:
        """``[K, B]``: learned steps from every landmark to each goal (kept while the goals stay)."""
        if self._to_goal is not None and self._to_goal[0].shape == goals.shape and \
                np.array_equal(self._to_goal[0], goals):
            return self._to_goal[1]
        k, b = len(self.goals), len(goals)
        g = torch.as_tensor(goals, dtype=torch.float32, device=self.device)
        d = self.cut(self.distances(self.states.repeat_interleave(b, dim=0), g.repeat(k, 1)).reshape(k, b))
        self._to_goal = (goals.copy(), d)
        return d

    def waypoints(self, states: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The goal each slot's actor should pursue now, and whether it is a landmark (not the goal)."""
        if not self.ready:
            raise RuntimeError("refresh() the planner before asking it for waypoints")
        t0 = time.perf_counter()
        out = self._follow(states, goals) if self.replan == "reach" else self._best(states, goals)[:2]
        self.seconds["plan"] += time.perf_counter() - t0
        self.calls["plan"] += 1
        self.calls["plan_rows"] += len(states)
        return out

    def _follow(self, states: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``reach``: plan where a slot's goal is new (or its landmark has not been reached within
        ``2·max_steps`` steps), else pass each landmark once within a learned step of it."""
        b = len(states)
        slot = self._slot
        if slot is None or len(slot["goal"]) != b:
            slot = self._slot = {"goal": np.full_like(goals, np.nan), "at": np.full(b, -1),
                                 "last": np.full(b, -1), "age": np.zeros(b, dtype=np.int64)}
        new = ~np.all(slot["goal"] == goals, axis=1) | (slot["age"] > 2 * self.max_steps)
        if new.any():
            _, is_landmark, first, last = self._best(states[new], goals[new])
            slot["goal"][new] = goals[new]
            slot["at"][new] = np.where(is_landmark, first, -1)
            slot["last"][new] = np.where(is_landmark, last, -1)
            slot["age"][new] = 0
        on = slot["at"] >= 0
        if on.any():  # pass the landmarks reached
            idx = np.flatnonzero(on)
            s = torch.as_tensor(states[idx], dtype=torch.float32, device=self.device)
            here = self.distances(s, self.goals[slot["at"][idx]]).cpu().numpy()
            for r, d in zip(idx, here, strict=True):
                if d < 1.0:
                    at, last = slot["at"][r], slot["last"][r]
                    slot["at"][r] = -1 if at == last else int(self.next_hop[at, last])
                    slot["age"][r] = 0
        slot["age"] += 1
        on = slot["at"] >= 0
        out = goals.copy()
        out[on] = self.goals[slot["at"][on]].cpu().numpy().astype(goals.dtype)
        return out, on

    def _best(self, states: np.ndarray, goals: np.ndarray):
        """``step``: the waypoint of the best path now, whether it is a landmark, and the path's first
        and last landmarks."""
        b, k = len(states), len(self.goals)
        s = torch.as_tensor(states, dtype=torch.float32, device=self.device)
        g = torch.as_tensor(goals, dtype=torch.float32, device=self.device)
        direct = self.distances(s, g)  # [B]
        from_s = self.distances(s.repeat_interleave(k, dim=0), self.goals.repeat(b, 1)).reshape(b, k)
        # a landmark within the cut, and not reached already (under one learned step: the goal's radius
        # counts as reaching it, so such a landmark would stand still as the waypoint)
        from_s = self.cut(from_s, at_least=1.0)
        rest, last = (self.paths[:, :, None] + self._landmarks_to(goals)[None]).min(dim=1)  # [K, B]: l_i → g
        total = from_s + rest.T  # [B, K]: s → l_i → … → g
        best = total.amin(dim=1)
        near_best = (total <= best[:, None] + self.tolerance) & torch.isfinite(total)
        pick = torch.where(near_best, from_s, torch.full_like(from_s, -1.0)).argmax(dim=1)
        use_goal = (direct <= self.max_steps) | (direct <= best) | ~torch.isfinite(best)
        use_goal = use_goal.cpu().numpy()
        out = np.where(use_goal[:, None], goals, self.goals[pick].cpu().numpy().astype(goals.dtype))
        first = pick.cpu().numpy()
        return out, ~use_goal, first, last.T.gather(1, pick[:, None]).squeeze(1).cpu().numpy()

    def policy(self, act: Callable[[np.ndarray, np.ndarray], np.ndarray]
               ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """``act(states, goals)`` with each goal replaced by the slot's waypoint."""
        def planned(states: np.ndarray, goals: np.ndarray, *args, **kwargs) -> np.ndarray:
            return act(states, self.waypoints(states, goals)[0], *args, **kwargs)
        return planned

    def cost(self) -> dict[str, float]:
        """Seconds per refresh and per planned slot-step so far."""
        c = self.calls
        return {"planner_seconds_per_refresh": self.seconds["refresh"] / max(c["refresh"], 1),
                "planner_seconds_per_step": self.seconds["plan"] / max(c["plan_rows"], 1),
                "planner_refreshes": c["refresh"]}
