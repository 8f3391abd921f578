"""A small numpy rasteriser for top-down pictures of the square (no plotting library on the hot path)."""

from __future__ import annotations

import numpy as np

BACKGROUND = (245, 245, 240)
GRID = (215, 215, 210)
AGENT = (40, 90, 200)
GOAL = (40, 170, 60)
SUBGOAL = (240, 140, 20)
TRAIL = (120, 150, 220)


class TopDownCanvas:
    """Draws on an (H, W, 3) uint8 image of the world square ``[-half, half]²`` (y up)."""

    def __init__(self, size_px: int, half: float, grid_step: float = 5.0):
        self.size = int(size_px)
        self.half = float(half)
        self.scale = self.size / (2 * self.half)
        c = (np.arange(self.size) + 0.5) / self.scale - self.half
        self._x = c[None, :]
        self._y = -c[:, None]
        base = np.empty((self.size, self.size, 3), dtype=np.uint8)
        base[:] = BACKGROUND
        lines = np.arange(-self.half, self.half + 1e-9, grid_step)
        for v in lines:
            p = self.to_px(np.array([v, v]))
            base[:, min(p[0], self.size - 1)] = GRID
            base[min(p[1], self.size - 1), :] = GRID
        self._base = base

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        """World (x, y) → pixel (col, row)."""
        col = (xy[..., 0] + self.half) * self.scale
        row = (self.half - xy[..., 1]) * self.scale
        return np.stack([col, row], axis=-1).astype(np.int64)

    def blank(self) -> np.ndarray:
        return self._base.copy()

    def disk(self, img: np.ndarray, xy, radius: float, color, ring: bool = False) -> None:
        r = max(float(radius), 1.0 / self.scale)
        d2 = (self._x - xy[0]) ** 2 + (self._y - xy[1]) ** 2
        mask = d2 <= r * r
        if ring:
            inner = max(r - 2.0 / self.scale, 0.0)
            mask &= d2 >= inner * inner
        img[mask] = color

    def polyline(self, img: np.ndarray, points: np.ndarray, color) -> None:
        if len(points) < 2:
            return
        px = self.to_px(np.asarray(points, dtype=np.float64))
        for (c0, r0), (c1, r1) in zip(px[:-1], px[1:], strict=True):
            n = int(max(abs(c1 - c0), abs(r1 - r0))) + 1
            cols = np.clip(np.linspace(c0, c1, n).round().astype(int), 0, self.size - 1)
            rows = np.clip(np.linspace(r0, r1, n).round().astype(int), 0, self.size - 1)
            img[rows, cols] = color


def draw_task(canvas: TopDownCanvas, position, goal, goal_radius: float, trail=None, subgoal=None,
              agent_radius: float = 0.5) -> np.ndarray:
    """Agent, goal (its success radius as a ring and a dot), trail and subgoal on a fresh image."""
    img = canvas.blank()
    if trail is not None:
        canvas.polyline(img, np.asarray(trail), TRAIL)
    canvas.disk(img, goal, goal_radius, GOAL, ring=True)
    canvas.disk(img, goal, 0.15, GOAL)
    if subgoal is not None:
        canvas.disk(img, subgoal, 0.35, SUBGOAL)
    canvas.disk(img, position, agent_radius, AGENT)
    return img
