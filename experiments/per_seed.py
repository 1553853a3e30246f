"""Each seed of a method's selected configuration, metric by metric, at a few budgets: for telling a seed
that never takes off from one that does, and why (its entropy, its informed policy's return).

    python -m experiments.per_seed RUN_DIR [--method import] [--metrics test_return entropy ...]
        [--at 1000000 3000000 6000000]

RUN_DIR is a finished run directory (summary.json, curves.npz). Each cell is the metric's curve,
smoothed as the plots are (a window of 11 evaluations), at the evaluation nearest the budget; the first
row of each seed is its test return at its best validation, the number a table cell averages. Prints a
Markdown table and writes it to RUN_DIR/per-seed-METHOD.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from importjax.io.curves import read_curves
from importjax.io.files import write_atomic
from importjax.io.report import method_label, metric_values, seed_series
from importjax.io.summary import read_summary
from importjax.sweeps.selection import smooth


def per_seed_table(directory: Path, method: str, names: list[str], budgets: list[int]) -> str:
    summary, curves = read_summary(directory / "summary.json"), read_curves(directory / "curves.npz")
    if method not in curves:
        raise SystemExit(
            f"per_seed.py: error: --method: {method!r} is not in {directory}; allowed: {', '.join(curves)}"
        )
    missing = [name for name in names if metric_values(curves[method], name) is None]
    if missing:
        raise SystemExit(f"per_seed.py: error: --metrics: {method} has no {', '.join(missing)}")
    series = {name: seed_series(summary, curves, name)[method] for name in names}
    validation, test = (
        seed_series(summary, curves, "val_return")[method],
        seed_series(summary, curves, "test_return")[method],
    )
    header = ["seed", "metric", *(f"{budget:,}" for budget in budgets)]
    lines = [f"{method_label(method)}, {summary['methods'][method]['best_config']}", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]  # fmt: skip
    for seed in range(len(test)):
        best = validation[seed][:, 1].argmax()
        lines.append(f"| {seed} | test return at best validation | {test[seed][best, 1]:.2f} at "
                     f"{int(test[seed][best, 0]):,} |" + " |" * (len(budgets) - 1))  # fmt: skip
        for name in names:
            run = series[name][seed]
            values = smooth(run[:, 1])
            cells = [f"{values[np.abs(run[:, 0] - budget).argmin()]:.3g}" for budget in budgets]
            lines.append(f"| {seed} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--method", default="import")
    parser.add_argument("--metrics", nargs="+", default=["test_return", "entropy", "informed_val_return"])
    parser.add_argument("--at", nargs="+", type=int, default=[1_000_000, 3_000_000, 6_000_000])
    args = parser.parse_args()
    table = per_seed_table(args.run_dir, args.method, args.metrics, args.at)
    write_atomic(args.run_dir / f"per-seed-{args.method}.md", table)
    print(table, end="")


if __name__ == "__main__":
    main()
