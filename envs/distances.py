"""Ground truth for value diagnostics: the fewest env steps from a position to within the success
radius of a goal, as a lower bound that every family can compute (issue "value truth").

``V*(s, g) = γ^d(s, g)`` (paper §4.1), so a learned critic can be read as a distance,
``log_γ Q(s, π(s, g), g)``, and compared with ``d``. What ``d`` is here, per family:

* **numpy grid** (``coe_mj/ContinuousGrid-v0``): a step moves each axis by at most ``max_action``
  (the action is clipped to ``[-1, 1]²``), so the positions reachable in ``n`` steps form the square
  ``p ± n``; ``d`` is the smallest ``n`` whose square comes within the goal radius of ``g``
  (:func:`box_steps`, exact in closed form). The action noise (σ = 0.1) is ignored: with it a step can
  move a little further, so a lucky episode can beat ``d`` by a fraction of a step.
* **MuJoCo point-mass grid**: the same bound. The ball's top speed is the same one unit per step, but
  it has momentum: from rest the first step covers 0.8, and turning costs a step, so the true
  number of steps is at least this and often one or two more — a lower bound, not the exact value.
* **PointMaze**: the shortest collision-free path for a point through the maze's free space, exact
  on the visibility graph of the wall blocks' corners (:class:`MazeGeodesic`), minus the success
  radius, divided by the most the ball can move in one step (its velocity is clipped to 5 per axis
  before each step, the largest push adds ``gear/mass·dt``; ``dt = 0.01``): a lower bound on steps.
  The ball's own radius (0.1) is ignored, which only shortens paths, so the bound stays a bound.
* **FetchReach**: the gripper follows a mocap target that moves at most 0.05 per axis per step, so the
  3-D form of the grid's bound (:func:`cube_steps`). FetchPush and AntMaze have none
  (:mod:`envs.robots` says why).
"""

from __future__ import annotations

import numpy as np


def box_steps(delta: np.ndarray, radius: float, max_step: float = 1.0, strict: bool = True) -> np.ndarray:
    """Fewest steps ``n ≥ 0`` with the square ``p ± n·max_step`` within ``radius`` of the goal.

    ``delta`` is ``goal − position`` (``[..., 2]``). With ``a ≥ b`` the absolute per-axis gaps in
    units of ``max_step`` and ``r = radius / max_step``, the distance from the goal to the square
    after ``n`` steps is ``f(n) = ‖(max(a − n, 0), max(b − n, 0))‖``, strictly decreasing while
    positive. ``f(n*) = r`` at ``n* = a − r`` when ``a − b ≥ r`` (only the long axis is left), else at
    ``n* = ((a + b) − √(2r² − (a − b)²)) / 2``; success needs ``f(n) < r`` (``≤`` if not ``strict``),
    so ``d = ⌊n*⌋ + 1`` (``⌈n*⌉`` if not strict), and 0 when the position already succeeds.
    """
    g = np.abs(np.asarray(delta, dtype=np.float64)) / max_step
    a, b = g.max(axis=-1), g.min(axis=-1)
    r = radius / max_step
    gap = a - b
    n_star = np.where(gap >= r, a - r, ((a + b) - np.sqrt(np.maximum(2 * r * r - gap * gap, 0.0))) / 2)
    steps = np.floor(n_star) + 1 if strict else np.ceil(n_star)
    inside = np.hypot(a, b) < r if strict else np.hypot(a, b) <= r
    return np.where(inside, 0, np.maximum(steps, 0)).astype(np.int64)


def cube_steps(delta: np.ndarray, radius: float, max_step: float = 1.0, strict: bool = True) -> np.ndarray:
    """:func:`box_steps` in any dimension (FetchReach's 3-D gripper): the fewest ``n ≥ 0`` with the cube
    ``p ± n·max_step`` within ``radius`` of the goal, ``‖max(|δ| − n·max_step, 0)‖ < radius`` (``≤`` if
    not ``strict``), found by trying every ``n`` up to the largest gap (the distance is decreasing in
    ``n``)."""
    g = np.abs(np.asarray(delta, dtype=np.float64))
    top = int(np.ceil(g.max(initial=0.0) / max_step)) + 1
    n = np.arange(top + 1, dtype=np.float64)
    left = np.maximum(g[..., None, :] - n[:, None] * max_step, 0.0)
    dist = np.sqrt((left * left).sum(-1))
    ok = dist < radius if strict else dist <= radius
    return ok.argmax(axis=-1).astype(np.int64)


def _segments_hit_boxes(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For segments ``p[i] → q[i]`` (``[n, 2]``) and open boxes ``(lo[j], hi[j])``: whether segment i
    passes through the interior of any box (slab test)."""
    d = (q - p)[:, None, :]  # [n, 1, 2]
    p = p[:, None, :]
    inside = (p > lo[None]) & (p < hi[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo[None] - p) / d
        t2 = (hi[None] - p) / d
    tmin = np.where(d == 0, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(d == 0, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.maximum(tmin.max(axis=-1), 0.0)
    leave = np.minimum(tmax.min(axis=-1), 1.0)
    return (enter < leave).any(axis=-1)


class MazeGeodesic:
    """Exact shortest paths for a point among axis-aligned wall boxes (PointMaze's maze map).

    The shortest path in a polygonal domain bends only at obstacle corners, so the path length is
    Dijkstra's distance on the visibility graph of the wall corners, with the start and goal joined to
    the corners they see. Built once per maze (a few hundred corners); queries are vectorised.

    Adjacent wall blocks share edges, and a path must not slip along such a seam: the boxes are grown
    by ``EPS`` and the corners set ``2·EPS`` out from them diagonally, so a corner on a seam falls
    inside the neighbouring block and is dropped, a seam is inside the grown boxes, and a path along
    a free wall face runs just outside it (lengths are off by a few ``EPS``).
    """

    EPS = 1e-6

    def __init__(self, wall_lo: np.ndarray, wall_hi: np.ndarray, chunk: int = 4096):
        from scipy.sparse.csgraph import shortest_path

        e = self.EPS
        self.lo = np.asarray(wall_lo, dtype=np.float64) - e
        self.hi = np.asarray(wall_hi, dtype=np.float64) + e
        self.chunk = chunk
        lo, hi = self.lo - e, self.hi + e
        corners = np.concatenate([lo, hi, np.stack([lo[:, 0], hi[:, 1]], 1),
                                  np.stack([hi[:, 0], lo[:, 1]], 1)])
        inside = ((corners[:, None] > self.lo[None]) & (corners[:, None] < self.hi[None])).all(-1)
        self.corners = np.unique(corners[~inside.any(axis=1)], axis=0)
        n = len(self.corners)
        i, j = np.triu_indices(n, 1)
        free = ~self._hits(self.corners[i], self.corners[j])
        w = np.full((n, n), np.inf)
        length = np.linalg.norm(self.corners[i] - self.corners[j], axis=-1)
        w[i[free], j[free]] = length[free]
        w[j[free], i[free]] = length[free]
        np.fill_diagonal(w, 0.0)
        self.between = shortest_path(np.where(np.isinf(w), 0, w), method="D", directed=False)
        self.between[~np.isfinite(self.between)] = np.inf

    def _hits(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        out = np.empty(len(p), dtype=bool)
        for s in range(0, len(p), self.chunk):
            out[s:s + self.chunk] = _segments_hit_boxes(p[s:s + self.chunk], q[s:s + self.chunk],
                                                        self.lo, self.hi)
        return out

    def _to_corners(self, x: np.ndarray) -> np.ndarray:
        """``[n, corners]``: straight-line length from each point to each corner it sees, else inf."""
        n, c = len(x), len(self.corners)
        p = np.repeat(x, c, axis=0)
        q = np.tile(self.corners, (n, 1))
        seen = ~self._hits(p, q)
        return np.where(seen, np.linalg.norm(p - q, axis=-1), np.inf).reshape(n, c)

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Shortest free path length between points ``a[i]`` and ``b[i]`` (``[..., 2]``)."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
        a = np.broadcast_to(a, (*shape, 2)).reshape(-1, 2)
        b = np.broadcast_to(b, (*shape, 2)).reshape(-1, 2)
        straight = np.linalg.norm(a - b, axis=-1)
        direct = ~self._hits(a, b)
        out = np.where(direct, straight, np.inf)
        todo = np.flatnonzero(~direct)
        rows = max(1, (1 << 22) // max(1, len(self.corners)) ** 2)  # keep [rows, c, c] near 32 MB
        for s in range(0, len(todo), rows):
            t = todo[s:s + rows]
            ca, cb = self._to_corners(a[t]), self._to_corners(b[t])
            # min over corner pairs (u, v) of |a u| + D(u, v) + |v b|
            via = np.min(ca[:, :, None] + self.between[None], axis=1)  # [k, corners]: a → … → v
            out[t] = np.min(via + cb, axis=1)
        return out.reshape(shape)


def maze_walls(maze) -> tuple[np.ndarray, np.ndarray]:
    """The wall blocks of a gymnasium-robotics ``Maze`` as boxes ``(lo, hi)`` in x, y."""
    half = maze.maze_size_scaling / 2
    centres = np.array([maze.cell_rowcol_to_xy(np.array([i, j]))
                        for i in range(maze.map_length) for j in range(maze.map_width)
                        if maze.maze_map[i][j] == 1], dtype=np.float64)
    return centres - half, centres + half
