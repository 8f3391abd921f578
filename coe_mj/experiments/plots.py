"""Pictures of many runs: the Table 2 / Figure 1 histogram and ``coe-mj report``'s curves."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from coe_mj.training.plots import colour, pyplot, save_png


def plot_solved_histogram(solved: dict[str, list[int | None]], path: Path, title: str,
                          max_epoch: int) -> None:
    """Figure 1: histogram of the solved epoch per algorithm (unsolved runs drawn past the end)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8), dpi=90)
    bins = range(0, max_epoch + 3)
    for name, values in solved.items():
        vals = [v if v is not None else max_epoch + 1 for v in values]
        ax.hist(vals, bins=bins, alpha=0.55, label=f"{name} (n={len(values)})", align="left")
    ax.axvline(max_epoch + 0.5, color="gray", ls=":", lw=1)
    ax.set(xlabel=f"first epoch with every episode solved (>{max_epoch}: not solved)", ylabel="runs",
           title=title)
    ax.legend()
    save_png(fig, path)
    plt.close(fig)


def plot_report(env: str, curves: dict[str, Any], path: Path) -> None:
    """``coe-mj report``'s picture of one env: IQM evaluation success against env steps with its 95%
    interval band, and the performance profile of final success (:mod:`coe_mj.experiments.report`)."""
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for v, c in curves["sample_efficiency"].items():
        line, = ax1.plot(c["env_steps"], c["iqm"], label=f"{v} ({c['runs']} runs)", color=colour(v))
        ax1.fill_between(c["env_steps"], c["ci"][0], c["ci"][1], color=line.get_color(), alpha=0.2)
    ax1.set(xlabel="env steps", ylabel="evaluation success (IQM, 95% CI)", ylim=(-0.02, 1.02),
            title=f"{env}: sample efficiency")
    ax1.legend(fontsize=8)
    for v, c in curves["performance_profile"].items():
        line, = ax2.plot(c["tau"], c["fraction"], label=v, color=colour(v))
        ax2.fill_between(c["tau"], c["ci"][0], c["ci"][1], color=line.get_color(), alpha=0.2)
    ax2.set(xlabel="final evaluation success τ", ylabel="fraction of runs with success > τ",
            ylim=(-0.02, 1.02), title="performance profile")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)


def plot_headline(groups: list[tuple[str, list[tuple[str, float]]]], path: Path) -> None:
    """The README's and home page's figure: per maze or task (a group), each agent's final success on
    the fixed evaluation set as a bar (the straight push and the oracle among them), in one colour per
    agent across groups."""
    plt = pyplot()
    labels = list(dict.fromkeys(name for _, bars in groups for name, _ in bars))
    fig, ax = plt.subplots(figsize=(10, 3.6), dpi=100)
    width = 0.8 / max(len(bars) for _, bars in groups)
    for g, (_, bars) in enumerate(groups):
        left = g - width * (len(bars) - 1) / 2
        for i, (name, value) in enumerate(bars):
            x = left + i * width
            ax.bar(x, value, width * 0.92, color=colour(LABEL_VARIANTS.get(name, name)),
                   label=name if name in labels else None)
            ax.text(x, value + 0.015, f"{value:.2f}", ha="center", va="bottom", fontsize=7)
            if name in labels:
                labels.remove(name)
    ax.set_xticks(range(len(groups)), [title for title, _ in groups])
    ax.set(ylabel="final success, fixed set", ylim=(0, 1.12))
    ax.legend(fontsize=8, ncol=1, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    save_png(fig, path)
    plt.close(fig)


#: the figure's agent names and the variants whose colours they take
LABEL_VARIANTS = {"DDPG+HER": "ddpg", "COE (best form)": "coe-ddpg-insample-twin-junction", "QRL": "qrl",
                  "TRL": "trl", "CRL": "crl", "MRN": "ddpg-mrn", "TQC+HER": "sb3-tqc", "TD3+HER": "sb3-td3",
                  "SAC+HER": "sb3-sac", "straight push": "straight push", "oracle": "oracle"}
