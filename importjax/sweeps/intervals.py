"""Interval estimates over seeds (rliable's stratified bootstrap) and the verdicts read from them.

A cell is the mean over seeds of each seed's test return at its best validation, with a 95 % percentile
bootstrap interval; a comparison is the probability of improvement P(X > Y) (Agarwal et al., NeurIPS
2021) with its interval, and X is ahead of Y when that interval lies above 0.5, behind when below it,
level otherwise. Every interval is `REPS` resamples from a fixed seed, so a table renders the same
every time.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Iterator
from typing import NamedTuple

import numpy as np

REPS = 2000  # bootstrap resamples per interval (the count rliable's paper uses for its comparisons)
CONFIDENCE = 0.95
SEED = 0
MIN_SEEDS = 5  # fewer seeds than this get mean (std), not an interval


class Interval(NamedTuple):
    point: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.point:.2f} [{self.low:.2f}, {self.high:.2f}]"


@contextlib.contextmanager
def _seeded() -> Iterator[np.random.RandomState]:
    """A fixed bootstrap: rliable's bootstraps draw their indices from numpy's global generator (their
    `update_indices`), so it is seeded for the block and put back after it."""
    saved = np.random.get_state()
    np.random.seed(SEED)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            yield np.random.RandomState(SEED)
    finally:
        np.random.set_state(saved)


def _interval(point: float, bounds: np.ndarray) -> Interval:
    low, high = np.asarray(bounds, float).reshape(2, -1)[:, 0]
    return Interval(float(point), float(low), float(high))


def aggregate_interval(scores: np.ndarray, func: Callable[[np.ndarray], float]) -> Interval:
    """`func` of a (runs, tasks) score matrix with its interval, runs resampled within each task."""
    from rliable import library

    scores = np.asarray(scores, float)
    with _seeded() as state:
        bootstrap = library.StratifiedBootstrap(scores, random_state=state)
        bounds = bootstrap.conf_int(
            lambda s: np.array([func(s)]), reps=REPS, size=CONFIDENCE, method="percentile"
        )
    return _interval(func(scores), bounds)


def mean_interval(per_seed: np.ndarray) -> Interval:
    """The mean over seeds with its bootstrap interval."""
    return aggregate_interval(np.asarray(per_seed, float).reshape(-1, 1), np.mean)


def iqm_interval(scores: np.ndarray) -> Interval:
    """The interquartile mean of a (runs, tasks) matrix (rliable's `aggregate_iqm`) with its interval."""
    from rliable import metrics

    return aggregate_interval(scores, metrics.aggregate_iqm)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) + P(X = Y) / 2 per task, averaged over tasks, for (runs, tasks) matrices: rliable's
    `metrics.probability_of_improvement` (the Mann-Whitney U over nx·ny) by one comparison of every
    pair, which the bootstrap calls `REPS` times (`python -m benchmarks.intervals` times both)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    wins = (x[:, None, :] > y[None, :, :]) + 0.5 * (x[:, None, :] == y[None, :, :])
    return float(wins.mean((0, 1)).mean())


def improvement_interval(x: np.ndarray, y: np.ndarray) -> Interval:
    """P(X > Y) with its interval, X's and Y's runs resampled independently (per task)."""
    from rliable import library

    x, y = (np.asarray(a, float).reshape(len(a), -1) for a in (x, y))
    with _seeded() as state:
        bootstrap = library.StratifiedIndependentBootstrap(x, y, random_state=state)
        bounds = bootstrap.conf_int(
            lambda a, b: np.array([probability_of_improvement(a, b)]),
            reps=REPS,
            size=CONFIDENCE,
            method="percentile",
        )
    return _interval(probability_of_improvement(x, y), bounds)


def verdict(improvement: Interval) -> str:
    """ "ahead" when P(X > Y)'s interval lies above 0.5, "behind" when below, "level" otherwise."""
    if improvement.low > 0.5:
        return "ahead"
    if improvement.high < 0.5:
        return "behind"
    return "level"


def against_paper(paper_mean: float, cell: Interval) -> str:
    """Where the paper's mean falls against our interval: "within the paper's range", "above" (ours
    above the paper's) or "below"."""
    if cell.low <= paper_mean <= cell.high:
        return "within the paper's range"
    return "above" if cell.low > paper_mean else "below"


def normalised(scores: np.ndarray, random_score: float, best_score: float) -> np.ndarray:
    """Scores with a uniformly random policy at 0 and the reference (the best method of the paper's
    table) at 1."""
    return (np.asarray(scores, float) - random_score) / (best_score - random_score)
