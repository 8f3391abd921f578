"""Pictures of value propagation: ``V(·, g)`` after each sweep, VI and COE-VI side by side."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from coe_mj.artifacts import atomic_write_bytes
from coe_mj.tabular.boards import Board


def _grid(board: Board, column: np.ndarray) -> np.ndarray:
    """Distance estimates of one goal column laid out on the board (NaN where V = 0 or a wall)."""
    img = np.full(board.shape, np.nan)
    vals = column.astype(float)
    vals[column < 0] = np.nan
    img[board.cells[:, 0], board.cells[:, 1]] = vals
    return img


def write_propagation_frames(board: Board, columns: dict[str, list[np.ndarray]], goal: int,
                             gamma: float, out_dir: str | Path, fps: int = 8) -> list[Path]:
    """One PNG per sweep (``sweep_000.png`` …) and ``propagation.gif`` in ``out_dir``.

    Colour is ``log_γ V(s, g)``, the estimated number of steps to ``g``; grey is ``V = 0`` (not yet
    reached by the propagation), black is a wall. An algorithm that has converged keeps its last
    table in the later frames.
    """
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [("vi", "Bellman VI"), ("coe", "COE-VI")]
    n_frames = max(len(columns[k]) for k, _ in names)
    vmax = max(max((c.max() for c in columns[k]), default=1) for k, _ in names)
    cmap = matplotlib.colormaps["viridis_r"].with_extremes(bad="#bbbbbb")
    walls = np.ma.masked_where(~board.walls, board.walls.astype(float))
    gr, gc = board.cells[goal]

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.6), dpi=80)
    images, titles = [], []
    for ax, (_, label) in zip(axes, names, strict=True):
        im = ax.imshow(np.zeros(board.shape), cmap=cmap, vmin=0, vmax=vmax, interpolation="nearest")
        ax.imshow(walls, cmap="gray_r", vmin=0, vmax=1, interpolation="nearest")
        ax.plot(gc, gr, marker="*", color="red", markersize=12)
        ax.set_xticks([])
        ax.set_yticks([])
        images.append(im)
        titles.append(ax.set_title(label))
    fig.colorbar(images[1], ax=axes, shrink=0.8, label=f"log_γ V(s, g), γ={gamma}: steps to g")

    paths, gif_frames = [], []
    for k in range(n_frames):
        for im, title, (key, label) in zip(images, titles, names, strict=True):
            cols = columns[key]
            j = min(k, len(cols) - 1)
            im.set_data(_grid(board, cols[j]))
            done = " (converged)" if k >= len(cols) - 1 else ""
            title.set_text(f"{label}: sweep {j}{done}")
        fig.suptitle(f"V(·, g) after sweep {k}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        path = out_dir / f"sweep_{k:03d}.png"
        atomic_write_bytes(path, buf.getvalue())
        paths.append(path)
        buf.seek(0)
        gif_frames.append(imageio.imread(buf))
    plt.close(fig)
    gif = io.BytesIO()
    imageio.mimsave(gif, gif_frames, format="GIF", duration=1.0 / fps, loop=0)
    atomic_write_bytes(out_dir / "propagation.gif", gif.getvalue())
    return paths
