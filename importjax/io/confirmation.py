"""`importjax confirm`: each method's selected configuration of a finished run, retrained on fresh seeds.

A confirmation's cell is the fresh seeds' test return at each seed's best validation: the selection's
seeds took part in choosing the configuration, so their test return carries that choice's optimism.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from importjax.errors import SweepError
from importjax.io.directory import RunDirectory, check_new, check_resumable, sweep_config
from importjax.io.runner import RunOptions, run_sweep
from importjax.sweeps.results import SweepResult
from importjax.sweeps.spec import FIELD_DOMAINS, SweepSpec, reads
from importjax.sweeps.sweep import Sweep

DEFAULT_SEEDS = 10
# Drives one confirmation sweep: (sweep, directory, config, resume, options), as `run_sweep`.
RunTarget = Callable[[Sweep, Path, dict, bool, RunOptions], object]


def selected_grids(run: RunDirectory) -> dict[str, dict[str, list[float]]]:
    """Per method, its selected configuration (summary.json's `best_config`) as a one-point grid."""
    if not run.finished:
        raise SweepError(
            f"directory: {str(run.path)!r} has not finished (no summary.json); allowed: a finished run, "
            f"after `importjax resume {run.path}`"
        )
    grids = {}
    for name, entry in run.summary()["methods"].items():
        if entry["best_config"] is None:
            raise SweepError(
                f"directory: every configuration of {name} in {str(run.path)!r} diverged; allowed: a run "
                "with a selected configuration for every method"
            )
        grids[name] = {k: [v] for k, v in entry["best_config"].items() if k in reads(name)}
    return grids


def confirmation_spec(
    run: RunDirectory, seeds: int = DEFAULT_SEEDS, first_seed: int | None = None
) -> SweepSpec:
    """`run`'s sweep with each method at its selected configuration, on `seeds` fresh seeds from
    `first_seed` (default: the first seed after the run's own); budget, protocol and evaluation as
    the run's."""
    spec = run.spec
    first_seed = spec.first_seed + spec.seeds if first_seed is None else first_seed
    seeds = FIELD_DOMAINS["seeds"].check("--seeds", seeds, SweepError)
    first_seed = FIELD_DOMAINS["first_seed"].check("--first-seed", first_seed, SweepError)
    if first_seed < spec.first_seed + spec.seeds and first_seed + seeds > spec.first_seed:
        raise SweepError(
            f"--first-seed: seeds {first_seed}..{first_seed + seeds - 1} overlap the selection's "
            f"{spec.first_seed}..{spec.first_seed + spec.seeds - 1} in {str(run.path)!r}; allowed: fresh "
            f"seeds, e.g. --first-seed {spec.first_seed + spec.seeds}"
        )
    return dataclasses.replace(
        spec, seeds=seeds, first_seed=first_seed, grid={}, method_grids=selected_grids(run)
    )


def confirmation_targets(source: RunDirectory, out: Path) -> list[tuple[RunDirectory, Path]]:
    """(finished run, its confirmation's directory): a sweep's in `out`; a reproduction's settings'
    in `out`/SETTING, each a sweep directory of its own."""
    if source.kind != "reproduction":
        return [(source, out)]
    settings = source.settings()
    if not settings:
        raise SweepError(f"directory: {str(source.path)!r} has no setting run yet; allowed: a finished run")
    return [(setting, out / setting.path.name) for setting in settings]


def default_out(source: Path) -> Path:
    return Path(str(Path(source)).rstrip("/") + "-confirmed")


def confirm(
    directory: str | Path,
    seeds: int = DEFAULT_SEEDS,
    first_seed: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    options: RunOptions = RunOptions(),
    run_target: RunTarget = run_sweep,
) -> dict[str, SweepResult | None]:
    """Retrain every method's selected configuration of the finished sweep (or reproduction) in
    `directory` on `seeds` fresh seeds, into `out` (default DIRECTORY-confirmed); `resume` continues
    it there. Every spec is checked before anything runs. Returns each run directory's results."""
    source = RunDirectory.load(Path(directory))
    out = default_out(source.path) if out is None else Path(out)
    targets = confirmation_targets(source, out)
    planned: list[tuple[SweepSpec, Path, dict[str, Any]]] = []
    for run, target in targets:
        spec = confirmation_spec(run, seeds, first_seed)
        context = {"setting": run.setting} if run.setting else {}
        config = sweep_config(spec, command="confirm", confirms=str(run.path), **context)
        planned.append((spec, target, config))
    if not resume and out.exists():
        check_new(out)  # one line: it exists
    results = {}
    for spec, target, config in planned:
        again = resume and (target / "config.json").is_file()
        if again and (target / "summary.json").is_file():
            results[str(target)] = None  # finished before an interruption
            continue
        check_resumable(target, config) if again else check_new(target)
        titled = dataclasses.replace(options, title=config.get("setting", options.title))
        results[str(target)] = run_target(Sweep.create(spec), target, config, again, titled)
    return results
