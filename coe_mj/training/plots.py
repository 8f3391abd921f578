"""Pictures of one training run: its learning curve, its value error by distance, its value maps;
and the two helpers every plot uses (a headless pyplot, an atomic PNG write)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from coe_mj.artifacts import atomic_write_bytes


def pyplot():
    """matplotlib's pyplot on the headless Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: one colour per agent across the project's plots, keyed by variant name without "+her" (the rest
#: take matplotlib's cycle); references that learn nothing are grey and black
PALETTE = {"ddpg": "#1f77b4", "coe-ddpg-insample-twin-junction": "#d62728", "coe-ddpg": "#ff7f0e",
           "qrl": "#2ca02c", "trl": "#9467bd", "crl": "#8c564b", "ddpg-mrn": "#e377c2",
           "coe-ddpg-insample-twin-junction-mrn": "#bcbd22", "sb3-tqc": "#17becf", "sb3-td3": "#7f7f7f",
           "sb3-sac": "#aec7e8", "straight push": "#c7c7c7", "oracle": "#222222"}


def colour(variant: str) -> str | None:
    """``variant``'s colour in every plot (:data:`PALETTE`), or None for matplotlib's next."""
    return PALETTE.get(variant.split(" (")[0].removesuffix("+her").split("@")[0])


def save_png(fig, path: Path) -> None:
    """``fig`` as a PNG at ``path``, written atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def plot_learning_curve(metrics: list[dict[str, Any]], path: Path, title: str) -> None:
    """Success rates per epoch (the epoch's episodes and the fixed evaluation set) and the losses."""
    plt = pyplot()
    epochs = [m["epoch"] for m in metrics]
    has_values = bool(metrics[-1].get("values"))
    fig, axes = plt.subplots(1, 3 if has_values else 2, figsize=(15 if has_values else 10, 3.8), dpi=90)
    ax, lx = axes[0], axes[1]
    ax.plot(epochs, [m["success_rate"] for m in metrics], "o-", label="epoch episodes (paper's metric)")
    ax.plot(epochs, [m["eval_success_rate"] for m in metrics], "s--", label="fixed evaluation set")
    solved = next((m["epoch"] for m in metrics if m["solved"]), None)
    if solved is not None:
        ax.axvline(solved, color="green", alpha=0.4, label=f"solved at epoch {solved}")
    ax.set(xlabel="epoch", ylabel="success rate", ylim=(-0.03, 1.03), title=title)
    ax.legend(fontsize=8, loc="lower right")
    keys = [k for k in ("critic_loss", "grounding_loss") if k in metrics[-1]]
    if not keys:  # a user's agent (agents/protocol.py): its own positive losses
        keys = [k for k, v in metrics[-1].items() if k.endswith("_loss") and isinstance(v, float) and v > 0]
    for key in keys:
        lx.semilogy(epochs, [max(m.get(key, float("nan")), 1e-12) for m in metrics], label=key)
    lx.set(xlabel="epoch", title="losses")
    lx.legend(fontsize=8)
    if has_values:
        _value_error_axes(axes[2], {"": metrics})
    save_png(fig, path)
    plt.close(fig)


def _value_error_axes(ax, runs: dict[str, list[dict[str, Any]]]) -> None:
    """Mean |log_γ V − d| per distance bucket against epochs, one line per (run, bucket)."""
    styles = ["-", "--", ":", "-."]
    for r, (label, metrics) in enumerate(runs.items()):
        rows = [m for m in metrics if m.get("values")]
        for i, b in enumerate(rows[0]["values"] if rows else []):
            ys = [m["values"][i]["mean_abs_error_steps"] for m in rows]
            ax.plot([m["epoch"] for m in rows], [float("nan") if y is None else max(y, 0.05) for y in ys],
                    styles[r % len(styles)], color=f"C{i}",
                    label=f"{label + ': ' if label else ''}d {b['distance_low']}-{b['distance_high'] - 1}")
    ax.axhline(1.0, color="gray", lw=0.8, ls=":")
    ax.set(xlabel="epoch", ylabel="mean |log_γ V − d| (steps)", title="value error by true distance d")
    ax.set_yscale("log")
    ax.legend(fontsize=7, ncol=2)


def plot_value_error(groups: dict[str, list[list[dict[str, Any]]]], path: Path) -> None:
    """The deep Table 1 as curves: one panel per distance bucket, mean |log_γ V − d| against epochs,
    a thin line per run and a thick one for the median over each group's runs (a variant's seeds)
    at the epochs that at least half of them reached."""
    plt = pyplot()
    first = next(m for runs in groups.values() for ms in runs for m in ms if m.get("values"))
    buckets = [(b["distance_low"], b["distance_high"]) for b in first["values"]]
    fig, axes = plt.subplots(1, len(buckets), figsize=(3.2 * len(buckets), 3.4), dpi=90, sharey=True,
                             squeeze=False)
    for i, (lo, hi) in enumerate(buckets):
        ax = axes[0, i]
        for c, (label, runs) in enumerate(groups.items()):
            hue = colour(label) or f"C{c}"
            curves = {}
            for metrics in runs:
                pts = [(m["epoch"], m["values"][i]["mean_abs_error_steps"]) for m in metrics
                       if m.get("values") and m["values"][i]["mean_abs_error_steps"] is not None]
                if pts:
                    ax.plot(*zip(*pts, strict=True), color=hue, lw=0.6, alpha=0.35)
                for e, y in pts:
                    curves.setdefault(e, []).append(y)
            # the median over the runs still training, while at least half of them are (runs that
            # stop at their solved epoch would otherwise leave the curve to the unsolved ones)
            curves = {e: ys for e, ys in curves.items() if 2 * len(ys) >= len(runs)}
            if curves:
                es = sorted(curves)
                ax.plot(es, [float(np.median(curves[e])) for e in es], color=hue, lw=2,
                        label=f"{label} (n={len(runs)})")
        ax.axhline(1.0, color="gray", lw=0.8, ls=":")
        ax.set(title=f"true d {lo}-{hi - 1}", xlabel="epoch", yscale="log")
    axes[0, 0].set_ylabel("mean |log_γ V − d| (steps)")
    labelled = [ax for ax in axes[0] if ax.get_legend_handles_labels()[0]]
    if labelled:  # buckets with no pairs (a small square) have no lines
        labelled[-1].legend(fontsize=7)
    fig.suptitle("value error by true distance: thin = one run, thick = median over the runs still training "
                 "(while at least half are)", y=1.04)
    save_png(fig, path)
    plt.close(fig)


def plot_value_maps(maps: dict[str, Any], path: Path, title: str) -> None:
    """Per goal: the true steps to it beside the critic's ``log_γ V(·, g)``, on one colour scale."""
    import matplotlib

    plt = pyplot()
    n = len(maps["goals"])
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 7.6), dpi=90, squeeze=False)
    vmax = float(np.nanmax(maps["true"])) * 1.5
    cmap = matplotlib.colormaps["viridis_r"].with_extremes(bad="#333333", over="#ffffff")
    for j, g in enumerate(maps["goals"]):
        for i, (key, label) in enumerate((("true", "true d (lower bound)"), ("learned", "critic: log_γ V"))):
            ax = axes[i, j]
            im = ax.imshow(maps[key][j], origin="lower", extent=maps["extent"], cmap=cmap, vmin=0, vmax=vmax)
            ax.plot(*g, marker="*", color="red", markersize=12)
            ax.set_title(f"{label}\ngoal ({g[0]:.1f}, {g[1]:.1f})", fontsize=9)
            ax.set(xticks=[], yticks=[])
    fig.colorbar(im, ax=axes, shrink=0.8, label="steps to the goal (white: beyond the scale)")
    fig.suptitle(title)
    save_png(fig, path)
    plt.close(fig)
