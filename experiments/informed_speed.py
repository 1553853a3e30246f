"""How many π_μ episodes each run's informed policy took to reach a test return, per configuration.

    python experiments/informed_speed.py RETURN DIR [DIR ...]

A DIR with `informed-curve.csv` (`informed_curve.py`: IMPORT's π_μ at checkpoint copies) is read from
it; any other DIR is an informed-oracle run, read from `curves.csv` (its test policy is π_μ, and its
k-th evaluation of a run follows update k·eval_every). π_μ episodes = updates × π_μ's episodes per
update: M for the oracle, λ·M for IMPORT (`informed_fraction`). Prints a Markdown table: per
configuration, each seed's π_μ episodes (and env steps) at its first evaluation at or above RETURN,
or "not in N" with the episodes it had.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

from importjax.sweeps.results import config_label, parse_config_label
from importjax.io.directory import read_spec
from importjax.sweeps.sweep import Sweep

SHOWN = ("entropy_coef", "lr", "episodes_per_update", "informed_fraction", "beta")


def informed_episodes_per_update(method: str, config: dict) -> float:
    """π_μ's episodes in one update: all M for the oracle, the fraction λ of M for IMPORT."""
    fraction = 1.0 if method == "informed" else config.get("informed_fraction", 0.5)
    return config["episodes_per_update"] * fraction


def evaluations(directory: Path) -> dict[tuple[str, str, str], list[tuple[int, int, float]]]:
    """(method, config, seed) → [(updates, env steps, π_μ test return)] in training order."""
    runs: dict[tuple[str, str, str], list[tuple[int, int, float]]] = defaultdict(list)
    if (directory / "informed-curve.csv").exists():
        for row in csv.DictReader((directory / "informed-curve.csv").open()):
            entry = (int(row["updates"]), int(row["env_steps"]), float(row["return"]))
            runs[row["method"], row["config"], row["seed"]].append(entry)
        return runs
    sweep = Sweep.create(read_spec(directory), check_memory=False)
    intervals = [  # per configuration: the sweep's default interval depends on M
        (sweep.plans[name].configs[index], run.trainer.eval_every)
        for name, run in sweep.group_runs
        for index in run.group.config_indices
    ]

    def eval_every(label: str) -> int:
        """The interval of the configuration `label` names; an older curves.csv may also show keys
        that this version leaves out (`critic_coef` under REINFORCE)."""
        values = parse_config_label(label)
        for shown, every in intervals:
            if shown.keys() <= values.keys() and config_label(
                {key: values[key] for key in shown}
            ) == config_label(shown):
                return every
        raise KeyError(f"{directory}: no configuration of config.json is {label}")

    for row in csv.DictReader((directory / "curves.csv").open()):
        if row["method"] != "informed":
            continue
        run = runs[row["method"], row["config"], row["seed"]]
        run.append(
            (eval_every(row["config"]) * (len(run) + 1), int(row["env_steps"]), float(row["test_return"]))
        )
    return runs


def first_reach(method: str, config: str, records: list[tuple[int, int, float]], target: float) -> str:
    """π_μ episodes (and env steps) at the first evaluation at or above `target`."""
    per_update = informed_episodes_per_update(method, parse_config_label(config))
    for updates, env_steps, value in records:
        if value >= target:
            return f"{updates * per_update:,.0f} ({env_steps:.1e} steps)"
    return f"not in {records[-1][0] * per_update:,.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target", type=float)
    parser.add_argument("directories", type=Path, nargs="+")
    args = parser.parse_args()
    print(f"| method | configuration | π_μ episodes to a test return of {args.target}, per seed |")
    print("|---|---|---|")
    for directory in args.directories:
        seeds: dict[tuple[str, str], list[str]] = defaultdict(list)
        for (method, config, _), records in evaluations(directory).items():
            seeds[method, config].append(first_reach(method, config, records, args.target))
        for (method, config), cells in seeds.items():
            values = parse_config_label(config)
            shown = ", ".join(f"{key}={values[key]}" for key in SHOWN if key in values)
            print(f"| {method} | {shown} | {'; '.join(cells)} |")


if __name__ == "__main__":
    main()
