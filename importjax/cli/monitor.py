"""What a run shows while it trains: a progress bar and TensorBoard scalars, called after every chunk."""

from __future__ import annotations

from pathlib import Path

from importjax.sweeps.distributed import primary
from importjax.sweeps.spec import SweepError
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


class TensorBoard:
    """Scalars per method after every chunk: the selected validation score so far and its test return."""

    def __init__(self, directory: Path):
        try:
            from tensorboardX import SummaryWriter
        except ImportError as error:
            raise SweepError(
                "--tensorboard: needs tensorboardX; allowed: pip install -e '.[tensorboard]'"
            ) from error
        self.directory, self.make_writer, self.writer = directory, SummaryWriter, None

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        if self.writer is None:  # after the first chunk: the run directory exists and is ours
            self.writer = self.make_writer(str(self.directory))
        reached = sweep.env_steps_reached()
        for name, (val, test) in scores_so_far(sweep).items():
            step = min(reached[name], sweep.total_env_steps)
            self.writer.add_scalar(f"{name}/best_val_return", val, step)
            if test is not None:
                self.writer.add_scalar(f"{name}/test_return_at_best_val", test, step)
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


class Monitor:
    """The callbacks a run's flags ask for, called after every chunk (process 0 of a group only)."""

    def __init__(self, total: int, title: str, directory: Path, quiet: bool, tensorboard: bool):
        callbacks = ([] if quiet else [ProgressBar(total, title)]) + (
            [TensorBoard(directory / "tensorboard")] if tensorboard else []
        )
        self.callbacks = callbacks if primary() else []

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        for callback in self.callbacks:
            callback(sweep, chunk, elapsed)

    def close(self) -> None:
        for callback in self.callbacks:
            callback.close()
