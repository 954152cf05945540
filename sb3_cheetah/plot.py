"""``python -m sb3_cheetah.plot RUN [RUN ...]``: reward, actor loss and critic loss against steps, as PNGs.

Like the paper's Figures 3 and 4. Each RUN is a run folder (``logs/ddpg/HalfCheetah-v5_3``) or a glob of them
(quote it: ``'logs/ddpg/HalfCheetah-v5_*'``). Runs whose ``config.yml`` is the same (seeds of one setting) are
drawn as their mean with a min–max band and the seed count in the legend; different settings are overlaid and
labelled by the settings that differ. ``reward.png`` shows the training episodes beside the periodic
deterministic evaluations; ``--smooth K`` draws a moving average over K points. Data come from the runs'
TensorBoard event files through tensorboard's own reader; the plotted series (unsmoothed) are written beside the
PNGs as ``curves.json``.
"""

from __future__ import annotations

import argparse
import glob
import json
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sb3_cheetah import files
from sb3_cheetah.curves import aggregate, read_scalars
from sb3_cheetah.errors import fail

# Figure name -> (title, y label, [(panel title, TensorBoard tag), ...]): panels drawn side by side.
FIGURES: dict[str, tuple[str, str, list[tuple[str, str]]]] = {
    "reward": (
        "Return",
        "episode return (sum of rewards, eq. 10)",
        [
            ("training episodes (with exploration noise)", "rollout/episode_return"),
            ("periodic evaluation (deterministic)", "eval/mean_reward"),
        ],
    ),
    "actor_loss": ("Actor loss", "actor loss  −Q(s, μ(s))  (eq. 5)", [("", "train/actor_loss")]),
    "critic_loss": ("Critic loss", "critic loss  (mean squared Bellman error, eq. 4)", [("", "train/critic_loss")]),
}
# Settings that differ between runs without making them different experiments.
NOT_A_SETTING = ("num_threads",)


def flat_config(run: Path) -> dict[str, str]:
    """A run's ``config.yml`` flattened to ``a.b`` keys (empty when it has none)."""
    import yaml

    configs = sorted(run.glob("*/config.yml"))
    if not configs:
        return {}

    def flatten(value: object, prefix: str) -> dict[str, str]:
        if isinstance(value, dict):
            return {k: v for key, sub in value.items() for k, v in flatten(sub, f"{prefix}{key}.").items()}
        return {prefix.rstrip("."): str(value)}

    from sb3_cheetah.config import LATER_SETTINGS

    flat = {k: v for k, v in flatten(yaml.safe_load(configs[0].read_text()), "").items() if k not in NOT_A_SETTING}
    for path, value in LATER_SETTINGS.items():  # a run from before a setting existed trained with its value then
        flat.setdefault(".".join(path), str(value))
    return flat


def group_runs(runs: list[Path]) -> dict[str, list[Path]]:
    """Runs grouped by setting (the same configuration: seeds of one setting), labelled by what differs.

    The label of a group names the settings whose values differ between the groups (``batch_size=64,
    tau=0.01``); with one group it is the run folder's entry name.
    """
    configs = {run: flat_config(run) for run in runs}
    groups: dict[str, list[Path]] = {}
    for run in runs:
        groups.setdefault(repr(sorted(configs[run].items())) if configs[run] else str(run), []).append(run)
    members = list(groups.values())
    keys = sorted({k for m in members for k in configs[m[0]]})
    differing = [k for k in keys if len({configs[m[0]].get(k) for m in members}) > 1]
    labelled = {}
    for group in members:
        config = configs[group[0]]
        # Short names (the last part of the key unless that is ambiguous), only the settings this group has.
        lasts = [k.rsplit(".", 1)[-1] for k in differing]
        short = {
            k: last if lasts.count(last) == 1 and last not in ("type", "size") else k
            for k, last in zip(differing, lasts, strict=True)
        }
        parts = [f"{short[k]}={config[k]}" for k in differing if k in config]
        label = textwrap.fill(", ".join(parts), 70) if parts else group[0].name.rsplit("_", 1)[0]
        labelled[label] = group
    return labelled


def smooth(values: list[float], window: int) -> list[float]:
    """Moving average over ``window`` points (shorter at the start), for display."""
    if window <= 1:
        return values
    cumulative = np.cumsum(np.insert(np.asarray(values, dtype=float), 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return ((cumulative[idx] - cumulative[lo]) / (idx - lo)).tolist()


def series(runs: list[Path], tag: str) -> dict[str, list[float]] | None:
    """One run's curve, or several runs' mean and min–max band (:func:`sb3_cheetah.curves.aggregate`)."""
    band = aggregate([read_scalars(r, [tag]).get(tag, []) for r in runs])
    if band is None:
        return None
    return band.as_dict() if band.seeds > 1 else {"steps": band.steps, "mean": band.mean}


def plot(runs: list[Path], out: Path, window: int = 1) -> dict[str, dict[str, dict[str, list[float]]]]:
    """Write one PNG per figure of :data:`FIGURES` and ``curves.json`` (the plotted series, unsmoothed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    groups = group_runs(runs)
    data: dict[str, dict[str, dict[str, list[float]]]] = {}
    for name, (title, ylabel, panels) in FIGURES.items():
        rows = sum(label.count("\n") + 1 for label in groups)
        height = 3.6 + 0.2 * rows
        width = 5.2 * len(panels) if len(panels) > 1 else 7.0
        fig, axes = plt.subplots(1, len(panels), figsize=(width, height), squeeze=False, sharey=True)
        for ax, (panel_title, tag) in zip(axes[0], panels, strict=True):
            key = name if tag == panels[0][1] else "evaluation"
            width = window if key == name else 1  # periodic evaluations are few points: drawn as they are
            data[key] = {}
            for label, members in groups.items():
                curve = series(members, tag)
                if curve is None:
                    continue
                data[key][label] = curve
                seeds = f"{len(members)} seed{'s' if len(members) > 1 else ''}"
                (line,) = ax.plot(curve["steps"], smooth(curve["mean"], width), label=f"{label} ({seeds})", lw=1.4)
                if "min" in curve:
                    ax.fill_between(
                        curve["steps"],
                        smooth(curve["min"], width),
                        smooth(curve["max"], width),
                        alpha=0.2,
                        color=line.get_color(),
                        lw=0,
                    )
            ax.set_title(panel_title, fontsize=10)
            ax.set_xlabel("environment steps")
            ax.grid(alpha=0.3)
            ax.ticklabel_format(axis="x", style="sci", scilimits=(3, 3))
        axes[0][0].set_ylabel(ylabel, fontsize=9)
        smoothing = f"; training curves: moving average over {window} points" if window > 1 else ""
        fig.suptitle(f"{title} (mean over seeds, band: min–max{smoothing})", fontsize=10)
        handles, labels = axes[0][0].get_legend_handles_labels()
        if handles:  # below the panels: labels naming several settings are long
            fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=1, frameon=False)
        fig.tight_layout(rect=(0, min(0.5, (0.2 * rows + 0.15) / height), 1, 1))
        fig.savefig(out / f"{name}.png", dpi=130)
        plt.close(fig)
    files.atomic_text(out / "curves.json", json.dumps(data, indent=1))
    return data


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_cheetah.plot", description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", help="run folders or globs")
    parser.add_argument("-o", "--out", default="plots", help="folder for the PNGs")
    parser.add_argument("--smooth", type=int, default=1, help="moving-average window in points (1: none)")
    args = parser.parse_args(argv)
    if args.smooth < 1:
        fail(f"smooth={args.smooth} is invalid: an integer >= 1")
    runs = sorted({Path(p) for pattern in args.runs for p in (glob.glob(pattern) or [pattern])})
    missing = [r for r in runs if not list(r.glob("DDPG_*"))]
    if missing:
        fail(f"runs={str(missing[0])!r} is invalid: not a run folder with TensorBoard logs")
    plot(runs, Path(args.out), args.smooth)
    print(f"Wrote {', '.join(f'{args.out}/{n}.png' for n in FIGURES)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
