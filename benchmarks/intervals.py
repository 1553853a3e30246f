"""The probability of improvement's bootstrap: rliable's Mann-Whitney form against importjax's pairwise one.

    python -m benchmarks.intervals [--seeds 10] [--reps 2000]
prints one JSON line: both forms' value on the same scores (equal) and the seconds each bootstrap takes.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from rliable import library, metrics

from importjax.sweeps import intervals


def timed_interval(func, x: np.ndarray, y: np.ndarray, reps: int) -> tuple[list[float], float]:
    np.random.seed(0)  # rliable's bootstraps draw their indices from numpy's global generator
    started = time.perf_counter()
    bootstrap = library.StratifiedIndependentBootstrap(x, y, random_state=np.random.RandomState(0))
    bounds = bootstrap.conf_int(lambda a, b: np.array([func(a, b)]), reps=reps, method="percentile")
    return [float(b) for b in np.ravel(bounds)], time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--reps", type=int, default=intervals.REPS)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    x, y = rng.normal(0.3, 1, (args.seeds, 1)), rng.normal(0, 1, (args.seeds, 1))
    rliable_bounds, rliable_s = timed_interval(metrics.probability_of_improvement, x, y, args.reps)
    ours_bounds, ours_s = timed_interval(intervals.probability_of_improvement, x, y, args.reps)
    print(json.dumps({
        "seeds": args.seeds, "reps": args.reps,
        "rliable": {"value": float(metrics.probability_of_improvement(x, y)), "interval": rliable_bounds,
                    "seconds": round(rliable_s, 3)},
        "pairwise": {"value": intervals.probability_of_improvement(x, y), "interval": ours_bounds,
                     "seconds": round(ours_s, 3)},
    }))  # fmt: skip


if __name__ == "__main__":
    main()
