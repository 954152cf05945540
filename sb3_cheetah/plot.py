"""``python -m sb3_cheetah.plot RUN [RUN ...]``: reward, actor loss and critic loss against steps, as PNGs.

Like the paper's Figures 3 and 4. Each RUN is a run folder (``logs/ddpg/HalfCheetah-v5_3``) or a glob of them
(quote it: ``'logs/ddpg/HalfCheetah-v5_*'``). Runs whose ``config.yml`` is the same (seeds of one setting) are
drawn as their mean with a min–max band; different settings are overlaid. Data come from the runs' TensorBoard
event files through tensorboard's own reader; the plotted series are written beside the PNGs as ``curves.json``.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

PANELS = {
    "reward": ("rollout/episode_return", "episode return"),
    "actor_loss": ("train/actor_loss", "actor loss"),
    "critic_loss": ("train/critic_loss", "critic loss"),
}


def read_scalars(run: Path, tag: str) -> list[tuple[int, float]]:
    """(step, value) of ``tag`` over every TensorBoard folder of a run (a resumed run has several files)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[int, float] = {}
    for folder in sorted(run.glob("DDPG_*")):
        acc = EventAccumulator(str(folder), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags()["scalars"]:
            points.update({e.step: e.value for e in acc.Scalars(tag)})
    return sorted(points.items())


def group_runs(runs: list[Path]) -> dict[str, list[Path]]:
    """Runs keyed by their configuration (the same ``config.yml`` text means seeds of one setting)."""
    groups: dict[str, list[Path]] = {}
    for run in runs:
        configs = sorted(run.glob("*/config.yml"))
        key = configs[0].read_text() if configs else str(run)
        groups.setdefault(key, []).append(run)
    return groups


def series(runs: list[Path], tag: str) -> dict[str, list[float]] | None:
    """One run's curve, or several runs' mean/min/max on the steps all of them logged."""
    curves = [dict(read_scalars(r, tag)) for r in runs]
    curves = [c for c in curves if c]
    if not curves:
        return None
    if len(curves) == 1:
        steps = sorted(curves[0])
        return {"steps": [float(s) for s in steps], "mean": [curves[0][s] for s in steps]}
    steps = sorted(set.intersection(*(set(c) for c in curves)))
    values = np.array([[c[s] for s in steps] for c in curves])
    return {"steps": [float(s) for s in steps], "mean": values.mean(0).tolist(), "min": values.min(0).tolist(),
            "max": values.max(0).tolist()}  # fmt: skip


def plot(runs: list[Path], out: Path) -> dict[str, dict[str, dict[str, list[float]]]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    groups = group_runs(runs)
    data: dict[str, dict[str, dict[str, list[float]]]] = {}
    for name, (tag, ylabel) in PANELS.items():
        fig, ax = plt.subplots(figsize=(7, 3.2))
        data[name] = {}
        for members in groups.values():
            label = members[0].name if len(members) == 1 else f"{members[0].name} … ({len(members)} runs, mean)"
            curve = series(members, tag)
            if curve is None:
                continue
            data[name][label] = curve
            (line,) = ax.plot(curve["steps"], curve["mean"], label=label)
            if "min" in curve:
                ax.fill_between(curve["steps"], curve["min"], curve["max"], alpha=0.2, color=line.get_color())
        ax.set_xlabel("environment steps")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if data[name]:
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=110)
        plt.close(fig)
    (out / "curves.json").write_text(json.dumps(data, indent=1))
    return data


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_cheetah.plot", description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", help="run folders or globs")
    parser.add_argument("-o", "--out", default="plots", help="folder for the PNGs")
    args = parser.parse_args(argv)
    runs = sorted({Path(p) for pattern in args.runs for p in (glob.glob(pattern) or [pattern])})
    missing = [r for r in runs if not list(r.glob("DDPG_*"))]
    if missing:
        print(f"error: runs={str(missing[0])!r} is invalid: not a run folder with TensorBoard logs", file=sys.stderr)
        return 2
    plot(runs, Path(args.out))
    print(f"Wrote {', '.join(f'{args.out}/{n}.png' for n in PANELS)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
