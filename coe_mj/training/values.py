"""Value truth: the learned critic read as a distance and compared with the true one, by distance.

``V*(s, g) = γ^d(s, g)`` (paper §4.1), so ``log_γ V(s, g)`` with ``V(s, g) = Q(s, π(s, g), g)`` is the
number of steps the critic believes ``g`` is from ``s``. :class:`ValueProbe` holds a fixed set of
start-goal pairs for an env, stratified by the true number of steps ``d`` (the adapter's
:meth:`~envs.adapter.StateGoalAdapter.true_steps`, a lower bound that :mod:`envs.distances` documents),
the same for every run of that env; each epoch it records per distance bucket

* ``mean_error_steps``: mean of ``log_γ V − d`` (negative: the critic thinks the goal is nearer than it
  can be, i.e. over-estimates the value);
* ``mean_abs_error_steps``: mean of ``|log_γ V − d|``;
* ``over_bound_fraction``: the fraction of pairs with ``V > γ^d``, a value no policy can reach.

Starts are at rest (velocity 0). This is the deep-RL form of Table 1: where Bellman propagation needs
``d`` rounds to get a pair right, COE's needs about ``log2 d`` (:func:`first_epoch_under`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

PROBE_SEED = 2_000_003
#: bucket edges in steps, per env family: ``[edges[i], edges[i + 1])``
BUCKET_EDGES: dict[str, tuple[int, ...]] = {
    "grid": (1, 5, 10, 20, 30, 41),
    "PointMaze_UMaze-v3": (1, 15, 30, 45, 70),
    "PointMaze_Medium-v3": (1, 25, 50, 75, 110),
    "PointMaze_Large-v3": (1, 40, 80, 120, 160, 200),
    "FetchReach-v4": (1, 2, 3, 4, 8),
}


def bucket_edges(env_id: str) -> tuple[int, ...]:
    return BUCKET_EDGES.get(env_id, BUCKET_EDGES["grid"])


def bucket_of(steps: np.ndarray, edges: tuple[int, ...]) -> np.ndarray:
    """Index of each step count's bucket (``-1`` outside every bucket)."""
    b = np.searchsorted(np.asarray(edges), steps, side="right") - 1
    return np.where((steps >= edges[0]) & (steps < edges[-1]), b, -1)


@dataclass
class ValueProbe:
    """A fixed, distance-stratified set of start-goal pairs and their true step counts."""

    starts: np.ndarray
    goals: np.ndarray
    steps: np.ndarray
    edges: tuple[int, ...]

    @classmethod
    def for_adapter(cls, adapter, per_bucket: int = 40, seed: int = PROBE_SEED,
                    draws: int | None = None) -> ValueProbe:
        """Up to ``per_bucket`` pairs per bucket from ``draws`` pairs of the env's own start/goal
        distribution (:meth:`~envs.adapter.StateGoalAdapter.sample_positions`; default 20,000 on the
        open grids, 3,000 in a maze, where each pair costs a geodesic)."""
        edges = bucket_edges(adapter.env_id)
        draws = draws or (20_000 if adapter.walls is None else 3_000)
        rng = np.random.default_rng(seed)
        p, g = adapter.sample_positions(rng, draws), adapter.sample_positions(rng, draws)
        # the first per_bucket pairs of each bucket in draw order, so the distances are computed in
        # chunks until every bucket is full: the same pairs as all draws' distances, for a fraction of
        # the geodesics (PointMaze_Large: 1,243 of 3,000)
        d = np.full(draws, -1, dtype=np.int64)
        chunk = draws if adapter.walls is None else 250
        for s in range(0, draws, chunk):
            d[s:s + chunk] = adapter.true_steps(p[s:s + chunk], g[s:s + chunk])
            counts = np.bincount(bucket_of(d[:s + chunk], edges) + 1, minlength=len(edges))[1:]
            if counts.min() >= per_bucket:
                break
        b = bucket_of(d, edges)
        keep = np.concatenate([np.flatnonzero(b == i)[:per_bucket] for i in range(len(edges) - 1)])
        keep.sort()
        return cls(p[keep], g[keep], d[keep], edges)

    def report(self, agent, adapter) -> list[dict[str, Any]]:
        """One row per bucket: ``distance_low``, ``distance_high`` (exclusive), ``pairs``,
        ``mean_error_steps``, ``mean_abs_error_steps``, ``over_bound_fraction``."""
        return value_rows(self.values(agent, adapter), self.steps, self.edges, agent.gamma)

    def values(self, agent, adapter) -> np.ndarray:
        """``V(s, g) = Q(s, π(s, g), g)`` of every pair, the start at rest."""
        return agent.value(adapter.goal_to_state(self.starts), self.goals)


def learned_steps(value: np.ndarray, gamma: float) -> np.ndarray:
    """``log_γ V``: the critic's value as a number of steps (V clipped into [1e-12, 1])."""
    return np.log(np.clip(value, 1e-12, 1.0)) / np.log(gamma)


def value_rows(value: np.ndarray, steps: np.ndarray, edges: tuple[int, ...], gamma: float,
               tol: float = 1e-6) -> list[dict[str, Any]]:
    est = learned_steps(value, gamma)
    err = est - steps
    over = value > gamma ** steps.astype(np.float64) + tol
    b = bucket_of(steps, edges)
    rows = []
    for i in range(len(edges) - 1):
        sel = b == i
        n = int(sel.sum())
        rows.append({
            "distance_low": int(edges[i]), "distance_high": int(edges[i + 1]), "pairs": n,
            "mean_error_steps": float(err[sel].mean()) if n else None,
            "mean_abs_error_steps": float(np.abs(err[sel]).mean()) if n else None,
            "over_bound_fraction": float(over[sel].mean()) if n else None,
        })
    return rows


def success_by_distance(success: np.ndarray, steps: np.ndarray, edges: tuple[int, ...]) -> list[dict]:
    """Evaluation success per distance bucket (pairs with ``d`` past the last edge count in the last)."""
    b = bucket_of(np.minimum(steps, edges[-1] - 1), edges)
    rows = []
    for i in range(len(edges) - 1):
        sel = b == i
        n = int(sel.sum())
        rows.append({"distance_low": int(edges[i]), "distance_high": int(edges[i + 1]), "pairs": n,
                     "success_rate": float(success[sel].mean()) if n else None})
    return rows


def first_epoch_under(metrics: list[dict[str, Any]], threshold: float = 1.0) -> list[dict[str, Any]]:
    """The deep Table 1 of one run: per bucket, the first epoch whose ``mean_abs_error_steps`` is below
    ``threshold`` (None if none)."""
    rows = [m for m in metrics if m.get("values")]
    if not rows:
        return []
    out = []
    for i, b in enumerate(rows[0]["values"]):
        first = next((m["epoch"] for m in rows if m["values"][i]["mean_abs_error_steps"] is not None
                      and m["values"][i]["mean_abs_error_steps"] < threshold), None)
        out.append({"distance_low": b["distance_low"], "distance_high": b["distance_high"],
                    "first_epoch_under": first})
    return out


def value_maps(agent, adapter, goals: np.ndarray, resolution: int = 61) -> dict[str, Any]:
    """Learned and true steps ``log_γ V(x, g)`` over a grid of positions ``x`` at rest, for each goal:
    arrays ``[goals, resolution, resolution]`` (NaN inside walls) and the grid's extent. A 3-D goal
    (FetchReach) is pictured in the horizontal plane through it."""
    xs = np.linspace(adapter.goal_low[0], adapter.goal_high[0], resolution)
    ys = np.linspace(adapter.goal_low[1], adapter.goal_high[1], resolution)
    px, py = np.meshgrid(xs, ys)
    pos = np.stack([px.ravel(), py.ravel()], axis=1)
    blocked = adapter.in_wall(pos)
    learned, true = [], []
    for g in goals:
        gg = np.tile(g, (len(pos), 1))
        at = np.concatenate([pos, gg[:, 2:]], axis=1)  # the goal's own height for a 3-D goal
        est = learned_steps(agent.value(adapter.goal_to_state(at), gg), agent.gamma).astype(float)
        d = np.where(blocked, 0.0, adapter.true_steps(np.where(blocked[:, None], g, at), gg)).astype(float)
        est[blocked], d[blocked] = np.nan, np.nan
        learned.append(est.reshape(px.shape))
        true.append(d.reshape(px.shape))
    return {"learned": np.array(learned), "true": np.array(true), "goals": np.asarray(goals),
            "extent": (xs[0], xs[-1], ys[0], ys[-1])}


def map_goals(adapter, n: int = 3) -> np.ndarray:
    """``n`` fixed goals for pictures: spread over the goal box (free cells in a maze)."""
    if adapter.free_cells is not None:
        idx = np.linspace(0, len(adapter.free_cells) - 1, n).round().astype(int)
        return adapter.free_cells[idx]
    c = (adapter.goal_low + adapter.goal_high) / 2
    h = (adapter.goal_high - adapter.goal_low) / 2
    spots = np.zeros((3, len(c)))
    spots[:, :2] = [[-0.6, -0.6], [0.0, 0.0], [0.6, 0.3]]
    return (c + spots * h)[:n]
