"""Model selection of the paper's appendix C, and curve smoothing."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

SMOOTHING_WINDOW = 11


class Selection(NamedTuple):
    best_config: int  # index of the selected configuration (-1 if every one diverged)
    scores: np.ndarray  # (C,) mean over seeds of each seed's best validation return (-inf if diverged)
    test_at_best_val: np.ndarray  # (C, S) test return at each seed's best-validation evaluation
    best_val: np.ndarray  # (C, S)
    diverged: np.ndarray  # (C,) any seed of the configuration diverged


def select(val: np.ndarray, test: np.ndarray, valid: np.ndarray, diverged: np.ndarray) -> Selection:
    """Per seed, the best validation return over training; a configuration's score is its mean over seeds.

    `val`, `test`, `valid` are (C, S, E) over configs, seeds and evaluations; `diverged` is (C, S).
    """
    masked = np.where(valid, val, -np.inf)
    masked = np.where(np.isnan(masked), -np.inf, masked)
    best_eval = masked.argmax(-1)  # first evaluation reaching the maximum
    best_val = np.take_along_axis(masked, best_eval[..., None], -1)[..., 0]
    test_at_best = np.take_along_axis(test, best_eval[..., None], -1)[..., 0]
    config_diverged = diverged.any(-1) | ~np.isfinite(best_val).all(-1)
    scores = np.where(config_diverged, -np.inf, best_val.mean(-1) if best_val.size else -np.inf)
    best = int(scores.argmax()) if np.isfinite(scores).any() else -1
    return Selection(best, scores, test_at_best, best_val, config_diverged)


def smooth(values: np.ndarray, window: int = SMOOTHING_WINDOW) -> np.ndarray:
    """Centered moving average along the last axis, shrinking the window at the edges."""
    values = np.asarray(values, float)
    half = window // 2
    out = np.empty_like(values)
    for i in range(values.shape[-1]):
        out[..., i] = values[..., max(0, i - half) : i + half + 1].mean(-1)
    return out
