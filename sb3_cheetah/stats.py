"""Statistics over seeds: the Student-t interval of the mean, and the field's robust ones through rliable.

rliable (Agarwal et al., "Deep RL at the Edge of the Statistical Precipice", NeurIPS 2021) gives the
interquartile mean (IQM: the mean of the middle 50% of runs) with stratified-bootstrap confidence intervals,
and the probability of improvement P(X > Y) — the chance that a run of X beats a run of Y, ties counting half
(the Mann–Whitney U statistic over ``m × n``) — with its bootstrap interval. With one task (HalfCheetah) the
stratified bootstrap resamples the seeds. Seeded, so a report is the same every time it is generated.
"""

from __future__ import annotations

import contextlib
import math
import statistics
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0


def t_interval(values: list[float]) -> float:
    """Half-width of the 95% Student-t interval of the mean (nan below two values)."""
    if len(values) < 2:
        return math.nan
    return float(stats.t.ppf(0.975, len(values) - 1) * statistics.stdev(values) / math.sqrt(len(values)))


def met(ok: bool) -> str:
    """A target's verdict, as the reports write it."""
    return "met" if ok else "not met"


@dataclass(frozen=True)
class Interval:
    """A point estimate with its 95% bootstrap interval."""

    value: float
    low: float
    high: float

    def text(self, digits: int = 0) -> str:
        return f"{self.value:,.{digits}f} [{self.low:,.{digits}f}, {self.high:,.{digits}f}]"


def _scores(values: list[float]) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1, 1)  # rliable's runs × tasks


def _bootstrap() -> dict[str, Any]:
    # A seeded generator, so that a report reads the same each time (arch warns about its RandomState argument).
    warnings.filterwarnings("ignore", category=FutureWarning, module="arch")
    return {"reps": BOOTSTRAP_REPS, "random_state": np.random.RandomState(BOOTSTRAP_SEED)}


@contextlib.contextmanager
def _seeded_global_numpy() -> Iterator[None]:
    # rliable 1.2's StratifiedBootstrap draws its resampling indices from numpy's global generator (np.random.choice),
    # not from the random_state it is given: seed the global one for the call, then put its state back.
    state = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        yield
    finally:
        np.random.set_state(state)


def iqm(values: list[float]) -> Interval | None:
    """Interquartile mean with its 95% stratified-bootstrap interval (None below two values)."""
    if len(values) < 2:
        return None
    from rliable import library, metrics

    with _seeded_global_numpy():
        point, interval = library.get_interval_estimates(
            {"x": _scores(values)}, lambda s: np.array([metrics.aggregate_iqm(s)]), **_bootstrap()
        )
    return Interval(float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0]))


def probability_of_improvement(x: list[float], y: list[float]) -> Interval | None:
    """P(a run of ``x`` beats a run of ``y``) with its 95% stratified-bootstrap interval (None below two each)."""
    if len(x) < 2 or len(y) < 2:
        return None
    from rliable import library, metrics

    with _seeded_global_numpy():
        point, interval = library.get_interval_estimates(
            {"xy": (_scores(x), _scores(y))}, metrics.probability_of_improvement, **_bootstrap()
        )
    return Interval(float(point["xy"]), float(interval["xy"][0, 0]), float(interval["xy"][1, 0]))
