"""π_μ's test outcomes along training, read from copies of a maze run's checkpoints.

    python experiments/informed_curve.py RUN_DIR COPIES_DIR [--episodes 500]

A sweep keeps only its two newest checkpoints, so COPIES_DIR holds copies of earlier ones, taken while
the run trained (`cp -r RUN_DIR/checkpoints/N COPIES_DIR/N`). At each copy, the informed policy π_μ of
every run that has one (IMPORT, TS, the oracle; it is told μ) acts on test episodes with that
checkpoint's parameters: does the part of IMPORT that sees μ learn as fast as the oracle does alone?
Writes RUN_DIR/informed-curve.csv, one row per (checkpoint, method, configuration, seed): the run's
updates and env steps so far, the fractions of right goal, wrong goal and time out, and the mean test
return (right − wrong: a maze pays +1 at the rewarding goal and −1 at the other). A run that has not
trained since the previous copy (it has reached its budget) is not written again.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

import numpy as np
from maze_outcomes import outcomes

from importjax.cli.main import enable_compilation_cache
from importjax.sweeps.results import config_label
from importjax.io.directory import CHECKPOINTS, read_spec, restore_partial
from importjax.sweeps.sweep import Sweep

FIELDS = (
    "method",
    "config",
    "seed",
    "updates",
    "env_steps",
    "right_goal",
    "wrong_goal",
    "time_out",
    "return",
)


def checkpoint_rows(run_dir: Path, copy: Path, episodes: int) -> list[dict]:
    """The rows of one checkpoint copy: a run directory of its own (the config and that checkpoint)."""
    with tempfile.TemporaryDirectory() as scratch:
        view = Path(scratch)
        (view / "config.json").symlink_to((run_dir / "config.json").resolve())
        (view / CHECKPOINTS).mkdir()
        (view / CHECKPOINTS / copy.name).symlink_to(copy.resolve())
        sweep = Sweep.create(read_spec(view), check_memory=False)
        restore_partial(view, sweep)
    rows = []
    for name, run in sweep.group_runs:
        if "task_embedding" not in run.trainer.method.groups:
            continue  # no informed policy
        fractions = outcomes(run, episodes, informed=True)
        updates, env_steps = (np.asarray(x) for x in (run.state.updates, run.state.env_steps))
        for index in range(run.num_runs):
            config = sweep.plans[name].configs[run.group.config_indices[index // run.num_seeds]]
            right, wrong, time_out, _ = fractions[index]
            rows.append(
                dict(
                    method=name,
                    config=config_label(config),
                    seed=index % run.num_seeds,
                    updates=int(updates[index]),
                    env_steps=int(env_steps[index]),
                    right_goal=f"{right:.3f}",
                    wrong_goal=f"{wrong:.3f}",
                    time_out=f"{time_out:.3f}",
                    **{"return": f"{right - wrong:.3f}"},
                )
            )
    return rows


def run_at(row: dict) -> tuple[str, str, int, int]:
    """A run at one point of its training."""
    return row["method"], row["config"], row["seed"], row["updates"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("copies_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=500)
    args = parser.parse_args()
    enable_compilation_cache()  # each copy's rollouts compile to the same program
    copies = sorted((p for p in args.copies_dir.iterdir() if p.name.isdigit()), key=lambda p: int(p.name))
    with open(args.run_dir / "informed-curve.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, FIELDS)
        writer.writeheader()
        written = set()  # (method, config, seed, updates)
        for copy in copies:
            rows = checkpoint_rows(args.run_dir, copy, args.episodes)
            mean = np.mean([float(row["return"]) for row in rows])
            rows = [row for row in rows if run_at(row) not in written]
            written.update(map(run_at, rows))
            writer.writerows(rows)
            file.flush()
            print(f"checkpoint {copy.name}: {len(rows)} runs written, mean π_μ test return {mean:.2f}")


if __name__ == "__main__":
    main()
