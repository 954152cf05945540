"""Learning curves: read from a run's TensorBoard events, and aggregated over seeds by one rule for every figure."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def read_scalars(run: Path, tags: Iterable[str]) -> dict[str, list[tuple[int, float]]]:
    """(step, value) of each of ``tags`` that a run logged, from every TensorBoard folder it has.

    A resumed run has one folder per session; where two hold the same step (the stretch after the checkpoint that
    the first session logged before it stopped), the later folder's value is the one that counts.
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[str, dict[int, float]] = {}
    for folder in sorted(run.glob("DDPG_*"), key=session_number):
        acc = EventAccumulator(str(folder), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in tags:
            if tag in acc.Tags()["scalars"]:
                points.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    return {tag: sorted(values.items()) for tag, values in points.items()}


def session_number(folder: Path) -> int:
    """SB3 numbers a run's TensorBoard folders DDPG_1, DDPG_2, ... in the order the sessions started."""
    suffix = folder.name.rsplit("_", 1)[-1]
    return int(suffix) if suffix.isdigit() else 0


@dataclass
class Band:
    """Curves of several seeds on one set of steps: their mean and min–max band."""

    steps: list[float]
    mean: list[float]
    low: list[float]
    high: list[float]
    seeds: int

    def as_dict(self) -> dict[str, list[float]]:
        return {"steps": self.steps, "mean": self.mean, "min": self.low, "max": self.high}


def aggregate(curves: Sequence[Sequence[Sequence[float]]]) -> Band | None:
    """Mean, min and max over seeds of (step, value) curves, at the steps every curve covers.

    The steps are those of the curve with the fewest points within the range all curves cover; the other curves are
    linearly interpolated there, which changes nothing where they logged the same steps (the usual case: periodic
    evaluations and episode ends fall on the same steps for every seed). None when no step is covered by all.
    """
    curves = [c for c in curves if len(c) > 0]
    if not curves:
        return None
    lo, hi = max(c[0][0] for c in curves), min(c[-1][0] for c in curves)
    inside = [[p for p in c if lo <= p[0] <= hi] for c in curves]
    grid = np.array([p[0] for p in min(inside, key=len)], dtype=float)
    if grid.size == 0:
        return None
    values = np.array([np.interp(grid, [p[0] for p in c], [p[1] for p in c]) for c in curves])
    return Band(grid.tolist(), values.mean(0).tolist(), values.min(0).tolist(), values.max(0).tolist(), len(curves))
