"""Why a method's cell is where it is: each seed's best validation, and whether its curve still rises.

    python experiments/import_cells.py RESULTS_DIR... [--method import] [--digits 1] [--every-config]
        [--reaches RETURN]

For each results directory (one setting: summary.json and curves.csv), prints one line for the
method's selected configuration: each seed's test return at its own best-validation evaluation and the
env steps where that evaluation fell, then the smoothed mean test curve (as `curves.png` draws it)
averaged over the third and the last quarter of the run. REPRODUCTION.md's cell-by-cell verdicts
quote these lines. `--every-config` adds the per-seed part for each configuration of the grid,
`--reaches R` the env steps where the smoothed mean curve first reaches R.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from importjax.io.report import best_curves, read_curves
from importjax.sweeps.results import config_label


def seeds_at_best(rows: list[dict], method: str, label: str, digits: int) -> str:
    """Each seed's test return at its first best validation, and the env steps where it fell."""
    seeds: dict[int, list[dict]] = {}
    for row in rows:
        if row["method"] == method and row["config"] == label:
            seeds.setdefault(row["seed"], []).append(row)
    at_best = []
    for seed in sorted(seeds):
        best = max(seeds[seed], key=lambda row: row["val_return"])  # the first maximum, as `select`
        at_best.append(f"{best['test_return']:.{digits}f} at {best['env_steps']:.1e}")
    return ", ".join(at_best)


def cell(directory: Path, method: str, digits: int = 1, reaches: float | None = None) -> str:
    summary = json.loads((directory / "summary.json").read_text())
    rows = read_curves(directory / "curves.csv")
    label = config_label(summary["methods"][method]["best_config"])
    env_steps, mean, _ = best_curves(summary, rows)[method]
    quarter = len(mean) // 4
    third, last = np.mean(mean[2 * quarter : 3 * quarter]), np.mean(mean[3 * quarter :])
    line = (
        f"{directory}: seeds {seeds_at_best(rows, method, label, digits)}; "
        f"curve Q3 {third:.{digits}f}, Q4 {last:.{digits}f}"
    )
    if reaches is not None:
        above = np.flatnonzero(mean >= reaches)
        where = f"at {env_steps[above[0]]:.1e}" if above.size else "never"
        line += f"; curve reaches {reaches:g} {where}"
    return line


def every_config(directory: Path, method: str, digits: int = 1) -> list[str]:
    """One line per configuration of `method` in the grid, in the order curves.csv lists them."""
    rows = read_curves(directory / "curves.csv")
    labels = dict.fromkeys(row["config"] for row in rows if row["method"] == method)
    return [f"  {label}: seeds {seeds_at_best(rows, method, label, digits)}" for label in labels]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path)
    parser.add_argument("--method", default="import")
    parser.add_argument("--digits", type=int, default=1, help="decimals of the returns (2 for the mazes)")
    parser.add_argument("--every-config", action="store_true", help="also each configuration's seeds")
    parser.add_argument("--reaches", type=float, help="also where the curve first reaches this return")
    args = parser.parse_args()
    for directory in args.directories:
        print(cell(directory, args.method, args.digits, args.reaches))
        if args.every_config:
            print("\n".join(every_config(directory, args.method, args.digits)))


if __name__ == "__main__":
    main()
