"""What a run shows while it trains: a progress bar, and every run's records in TensorBoard or W&B."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from importjax.errors import SweepError
from importjax.sweeps.distributed import primary
from importjax.sweeps.results import config_label
from importjax.sweeps.sweep import Sweep


def scores_so_far(sweep: Sweep) -> dict[str, tuple[float, float]]:
    """Per method, the selection so far (as summary.json makes it): best validation score and test return."""
    scores = {}
    for name, entry in sweep.result().summary()["methods"].items():
        if entry["val_return_best_mean"] is not None:
            scores[name] = (entry["val_return_best_mean"], entry["test_return_mean"])
    return scores


class ProgressBar:
    """A tqdm bar over the env steps of the furthest-behind run, since the sweep ends with it, with
    steps/s, ETA and the selected validation score so far per method. Its rate counts from the first
    chunk this process finished, so a resumed sweep's earlier steps and the first compile do not
    inflate it."""

    def __init__(self, total: int, label: str):
        from tqdm import tqdm

        self.started = False
        self.bar = tqdm(total=total, desc=label, unit="step", unit_scale=True, dynamic_ncols=True)

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        steps = sweep.total_env_steps - sweep.env_steps_left()
        if not self.started:  # the rate from here: tqdm's is (n - initial) / time since the reset
            self.bar.reset(total=sweep.total_env_steps)
            self.bar.initial, self.started = steps, True
        self.bar.n = steps
        self.bar.set_postfix({k: f"{val:.1f}" for k, (val, _) in scores_so_far(sweep).items()}, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


class NewRecords:
    """Each run's evaluation records not yet handed on: (run name, env steps, scalars) per record, where
    a run is `METHOD/CONFIG/seed_S` and the scalars are its returns and its diagnostics."""

    def __init__(self):
        self.seen: dict[int, int] = {}  # per group, the chunks of records already handed on
        self.last: dict[str, int] = {}  # per run, its last env steps handed on (a resume restores them)

    def __call__(self, sweep: Sweep) -> Iterator[tuple[str, int, dict[str, float]]]:
        for index, (name, run) in enumerate(sweep.group_runs):
            configs = sweep.plans[name].configs
            for record in run.records[self.seen.get(index, 0) :]:
                for row in range(run.num_runs):
                    config = configs[run.group.config_indices[row // run.num_seeds]]
                    label = f"{name}/{config_label(config)}/seed_{row % run.num_seeds}"
                    for e in np.flatnonzero(
                        record.valid[row] & (record.env_steps[row] > self.last.get(label, -1))
                    ):
                        self.last[label] = int(record.env_steps[row, e])
                        scalars = {"val_return": record.val_return[row, e]}
                        if np.isfinite(record.test_return[row, e]):  # without test_curve: new bests only
                            scalars["test_return"] = record.test_return[row, e]
                        scalars.update({k: v[row, e] for k, v in record.diagnostics.items()})
                        yield label, int(record.env_steps[row, e]), {k: float(v) for k, v in scalars.items()}
            self.seen[index] = len(run.records)


class TensorBoard:
    """Every run's records as TensorBoard scalars, one TensorBoard run (a subdirectory) per method,
    configuration and seed, so that runs overlay in each scalar's chart; written after every chunk."""

    def __init__(self, directory: Path):
        try:
            from tensorboardX import SummaryWriter
        except ImportError as error:
            raise SweepError(
                "--tensorboard: needs tensorboardX; allowed: pip install -e '.[tensorboard]'"
            ) from error
        self.directory, self.make_writer = directory, SummaryWriter
        self.writers: dict[str, Any] = {}
        self.records = NewRecords()

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        for run, step, scalars in self.records(sweep):
            if run not in self.writers:  # after the first chunk: the run directory exists and is ours
                self.writers[run] = self.make_writer(str(self.directory / run))
            for tag, value in scalars.items():
                self.writers[run].add_scalar(tag, value, step)
        for writer in self.writers.values():
            writer.flush()

    def close(self) -> None:
        for writer in self.writers.values():
            writer.close()


class WeightsAndBiases:
    """Every run's records in one W&B run of the sweep (offline unless WANDB_MODE says otherwise), each
    series against its own env steps: `METHOD/CONFIG/seed_S/SCALAR`."""

    def __init__(self, directory: Path, title: str, config: dict[str, Any]):
        try:
            import wandb
        except ImportError as error:
            raise SweepError("--wandb: needs wandb; allowed: pip install -e '.[wandb]'") from error
        self.wandb, self.directory, self.title, self.config = wandb, directory, title, config
        self.run, self.defined, self.records = None, set(), NewRecords()

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        import os

        if self.run is None:  # after the first chunk: the run directory exists and is ours
            self.directory.mkdir(exist_ok=True)
            mode = os.environ.get("WANDB_MODE", "offline")
            self.run = self.wandb.init(
                dir=str(self.directory), name=self.title, config=self.config, mode=mode, reinit="create_new"
            )
        for run, step, scalars in self.records(sweep):
            if run not in self.defined:
                self.run.define_metric(f"{run}/env_steps")
                self.run.define_metric(f"{run}/*", step_metric=f"{run}/env_steps")
                self.defined.add(run)
            self.run.log({f"{run}/env_steps": step, **{f"{run}/{k}": v for k, v in scalars.items()}})

    def close(self) -> None:
        if self.run is not None:
            self.run.finish()


class Monitor:
    """The callbacks a run's flags ask for, called after every chunk (process 0 of a group only)."""

    def __init__(
        self, total: int, title: str, directory: Path, quiet: bool, tensorboard: bool, wandb: bool = False,
        config: dict[str, Any] | None = None,
    ):  # fmt: skip
        callbacks: list[Any] = [] if quiet else [ProgressBar(total, title)]
        if tensorboard:
            callbacks.append(TensorBoard(directory / "tensorboard"))
        if wandb:
            callbacks.append(WeightsAndBiases(directory / "wandb", title, config or {}))
        self.callbacks = callbacks if primary() else []

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        for callback in self.callbacks:
            callback(sweep, chunk, elapsed)

    def close(self) -> None:
        for callback in self.callbacks:
            callback.close()
