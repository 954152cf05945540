"""Figures the study tools share (each tool draws its own tables and curves)."""

from __future__ import annotations

from pathlib import Path


def plot_importance(importance: dict[str, float], path: Path, title: str = "Which settings mattered") -> None:
    """A bar per setting: its importance for the final return (Optuna's PED-ANOVA), the largest on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(importance)[::-1]
    fig, ax = plt.subplots(figsize=(6, max(3.6, 0.35 * len(names) + 1.2)))
    ax.barh(names, [importance[n] for n in names], color="tab:blue")
    ax.set(xlabel="importance (PED-ANOVA)", title=title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
