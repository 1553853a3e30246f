"""`importjax confirm`: a finished run's selected configurations retrained on fresh seeds."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import tyro

from importjax.cli.commands import _run, print_results
from importjax.cli.flags import Run, RunFlags
from importjax.cli.group import Group, GroupFlags
from importjax.io.confirmation import DEFAULT_SEEDS, default_out
from importjax.io.confirmation import confirm as run_confirmation
from importjax.io.report import INTERVALS_FILE
from importjax.sweeps.distributed import primary
from importjax.sweeps.spec import check_positive_int


def confirm(
    directory: Annotated[Path, tyro.conf.Positional],
    seeds: int = DEFAULT_SEEDS,
    first_seed: int | None = None,
    out: Path | None = None,
    resume: bool = False,
    run: Run = RunFlags(),
    group: Group = GroupFlags(),
) -> None:
    """Retrain each method's selected configuration of a finished sweep or reproduction on fresh seeds,
    at its budget, protocol and evaluation interval; print each cell with its 95 % interval.

    Args:
        directory: the finished run (or reproduction) directory.
        seeds: fresh seeds per method.
        first_seed: the first fresh seed (default: the first after the run's own).
        out: output directory (default DIRECTORY-confirmed; a reproduction's settings inside it).
        resume: continue an interrupted confirmation in --out.
    """
    group.join()
    check_positive_int("--checkpoint-every", run.checkpoint_every)

    def run_target(sweep, target, config, again, options):
        _run(sweep, target, config, again, run, options.title or sweep.spec.env, options.resume_hint)
        print_results(target)
        if primary() and (target / INTERVALS_FILE).is_file():
            print((target / INTERVALS_FILE).read_text())

    run_confirmation(
        directory, seeds, first_seed, out or default_out(directory), resume, run_target=run_target
    )
