"""Plots of training runs: learning curves and the Table 2 / Figure 1 histogram."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from coe_mj.artifacts import atomic_write_bytes


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def plot_learning_curve(metrics: list[dict[str, Any]], path: Path, title: str) -> None:
    """Success rates per epoch (the epoch's episodes and the fixed evaluation set) and the losses."""
    plt = _pyplot()
    epochs = [m["epoch"] for m in metrics]
    fig, (ax, lx) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=90)
    ax.plot(epochs, [m["success_rate"] for m in metrics], "o-", label="epoch episodes (paper's metric)")
    ax.plot(epochs, [m["eval_success_rate"] for m in metrics], "s--", label="fixed evaluation set")
    solved = next((m["epoch"] for m in metrics if m["solved"]), None)
    if solved is not None:
        ax.axvline(solved, color="green", alpha=0.4, label=f"solved at epoch {solved}")
    ax.set(xlabel="epoch", ylabel="success rate", ylim=(-0.03, 1.03), title=title)
    ax.legend(fontsize=8, loc="lower right")
    for key in ("critic_loss", "grounding_loss"):
        if key in metrics[-1]:
            lx.semilogy(epochs, [max(m.get(key, float("nan")), 1e-12) for m in metrics], label=key)
    lx.set(xlabel="epoch", title="losses")
    lx.legend(fontsize=8)
    _save(fig, path)
    plt.close(fig)


def plot_solved_histogram(solved: dict[str, list[int | None]], path: Path, title: str,
                          max_epoch: int) -> None:
    """Figure 1: histogram of the solved epoch per algorithm (unsolved runs drawn past the end)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8), dpi=90)
    bins = range(0, max_epoch + 3)
    for name, values in solved.items():
        vals = [v if v is not None else max_epoch + 1 for v in values]
        ax.hist(vals, bins=bins, alpha=0.55, label=f"{name} (n={len(values)})", align="left")
    ax.axvline(max_epoch + 0.5, color="gray", ls=":", lw=1)
    ax.set(xlabel=f"first epoch with every episode solved (>{max_epoch}: not solved)", ylabel="runs",
           title=title)
    ax.legend()
    _save(fig, path)
    plt.close(fig)
