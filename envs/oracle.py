"""A controller that knows the maze: the ceiling a learned PointMaze policy is read against.

It follows the maze geodesic through the cell graph the ground truth uses (:func:`envs.pair_sets.cell_graph`):
the ball's cell and the goal's cell are the nearest free-cell centres; while they differ, the waypoint
is the centre of the neighbouring cell one move nearer the goal's cell (breadth-first distances), and
in the goal's cell it is the goal itself. A PD law pushes the ball toward the waypoint,
``a = clip(kp·(w − x) − kd·v, −1, 1)``. It learns nothing and reads nothing a policy cannot see but
the map: where it fails, the physics or the episode length is the limit, not the learning.
"""

from __future__ import annotations

import numpy as np

from envs.pair_sets import cell_graph

#: the PD law's gains (per unit of position error, per unit of velocity)
KP, KD = 10.0, 1.0


class MazeOracle:
    """``policy(states, goals) -> actions`` for a maze adapter (``free_cells`` and ``cell_size`` set)."""

    def __init__(self, adapter, kp: float = KP, kd: float = KD):
        self.adapter = adapter
        self.cells = adapter.free_cells
        grid, self.dist = cell_graph(adapter)
        index = {tuple(c): i for i, c in enumerate(grid)}
        self.neighbours = [[index[n] for n in ((g[0] + 1, g[1]), (g[0] - 1, g[1]), (g[0], g[1] + 1),
                                                (g[0], g[1] - 1)) if n in index] for g in map(tuple, grid)]
        self.kp, self.kd = float(kp), float(kd)

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """The index of each position's nearest free-cell centre."""
        return np.argmin(np.linalg.norm(xy[:, None, :] - self.cells[None, :, :], axis=-1), axis=1)

    def waypoints(self, xy: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The goal in its own cell, else the centre of the next cell on a shortest cell path to it."""
        here, there = self.cell_of(xy), self.cell_of(goals)
        out = goals.copy()
        for i in np.flatnonzero(here != there):
            nxt = min(self.neighbours[here[i]], key=lambda n: self.dist[n, there[i]])
            out[i] = self.cells[nxt]
        return out

    def __call__(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        states, goals = np.asarray(states, np.float64), np.asarray(goals, np.float64)
        xy, v = states[:, :2], states[:, 2:4]
        a = self.kp * (self.waypoints(xy, goals) - xy) - self.kd * v
        return np.clip(a, self.adapter.action_low, self.adapter.action_high)
