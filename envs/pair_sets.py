"""Fixed start-goal sets beyond the env's own draw: the around-the-wall set of each maze.

The fixed evaluation set is the env's own distribution (slot ``i`` reset with seed ``EVAL_SEED + i``),
so in PointMaze few of its pairs must go around a wall (14 of 50 in Medium, 28 in Large) and one pair
moves their success rate by 0.07. :func:`detour_pairs` draws a second set where every pair must: its
start and goal cells are joined by a shortest cell path longer than their Manhattan distance (a wall
stands between them on every straight-ish route), the cells drawn uniformly from all such pairs of
free cells and each position put ±¼ cell about its cell's centre, as the env's reset does.
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: the seed of every maze's around-the-wall set (another seed draws a held-out set)
DETOUR_SEED = 2_000_003


def cell_graph(adapter) -> tuple[np.ndarray, np.ndarray]:
    """The free cells as integer grid coordinates ``(n, 2)`` and their BFS distances ``(n, n)`` in
    moves between side-adjacent free cells (``-1`` where unreachable)."""
    if adapter.free_cells is None:
        raise ValueError(f"{adapter.env_id} has no cells (only the mazes do)")
    grid = np.rint((adapter.free_cells - adapter.free_cells.min(0)) / adapter.cell_size).astype(np.int64)
    index = {tuple(c): i for i, c in enumerate(grid)}
    n = len(grid)
    dist = np.full((n, n), -1, dtype=np.int64)
    for src in range(n):
        dist[src, src] = 0
        queue = deque([src])
        while queue:
            u = queue.popleft()
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                v = index.get((grid[u, 0] + dx, grid[u, 1] + dy))
                if v is not None and dist[src, v] < 0:
                    dist[src, v] = dist[src, u] + 1
                    queue.append(v)
    return grid, dist


def detour_cell_pairs(adapter) -> np.ndarray:
    """Every ordered pair of free cells ``(i, j)`` whose shortest cell path is longer than their
    Manhattan distance, as ``(m, 2)`` indices into ``adapter.free_cells``."""
    grid, dist = cell_graph(adapter)
    manhattan = np.abs(grid[:, None, :] - grid[None, :, :]).sum(-1)
    return np.argwhere(dist > manhattan)


def detour_pairs(adapter, n: int = 100, seed: int = DETOUR_SEED) -> tuple[np.ndarray, np.ndarray]:
    """``n`` start and goal positions (``(n, 2)`` each) that must go around a wall: cell pairs drawn
    uniformly (with replacement) from :func:`detour_cell_pairs`, each position its cell's centre plus
    uniform noise of ±¼ cell; the same for every call with the same ``seed``."""
    pairs = detour_cell_pairs(adapter)
    if not len(pairs):
        raise ValueError(f"{adapter.env_id} has no pair of cells that must go around a wall")
    rng = np.random.default_rng(seed)
    chosen = pairs[rng.integers(len(pairs), size=n)]
    noise = rng.uniform(-0.25, 0.25, size=(2, n, 2)) * adapter.cell_size
    cells = adapter.free_cells
    return cells[chosen[:, 0]] + noise[0], cells[chosen[:, 1]] + noise[1]
