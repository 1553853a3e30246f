"""A sweep run in its directory: config.json, a checkpoint after chunks, exact resume, the results files."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from importjax.errors import WriteError
from importjax.io.checkpoints import (
    UnreadableCheckpoint,
    checkpoint_manager,
    finish_saving,
    restore_latest,
    restore_step,
    save_checkpoint,
)
from importjax.io.directory import (
    CONFIG_FILE,
    RunDirectory,
    apply_extension,
    check_new,
    check_resumable,
    new_directory,
    sweep_config,
)
from importjax.io.files import MB, free_mb, write_json
from importjax.io.report import write_results
from importjax.io.summary import CHECKPOINT_FIELD
from importjax.sweeps.backend import Watchdog, stall_seconds
from importjax.sweeps.distributed import (
    PeerWatch,
    barrier,
    collective,
    gather_ints,
    multiprocess,
    peer_seconds,
    primary,
)
from importjax.sweeps.resources import DISK_EXTRA, DISK_FACTOR, first_files_bytes
from importjax.sweeps.results import SweepResult
from importjax.sweeps.spec import SPEC_DEFAULTS, SweepError, SweepSpec, check_positive_int
from importjax.sweeps.sweep import Sweep

Callback = Callable[[Sweep, int, float], None]  # (sweep, chunks done, seconds since the first chunk)


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How a sweep runs in its directory."""

    checkpoint_every: int = 1  # chunks between checkpoints (and after the last)
    progress: Callback | None = None  # called after every chunk
    title: str = ""  # of table.md and curves.png (a reproduction's setting)
    # How a run stopped after its first checkpoint says to continue: "" for `importjax resume OUT`,
    # None for nothing (a caller that says it).
    resume_hint: str | None = ""
    stop_after: int | None = None  # end this process's work after that many chunks (tests of resume)

    def __post_init__(self):
        check_positive_int("options.checkpoint_every", self.checkpoint_every)
        if self.progress is not None and not callable(self.progress):
            raise SweepError(f"options.progress: got {self.progress!r}, allowed: a callable or None")
        if self.stop_after is not None:
            check_positive_int("options.stop_after", self.stop_after)


def run_sweep(
    sweep: Sweep,
    out: Path,
    config: dict[str, Any],
    resume: bool = False,
    options: RunOptions = RunOptions(),
    extension: dict[str, Any] | None = None,
) -> SweepResult | None:
    """Run (or resume) `sweep` in `out`, checkpointing every `options.checkpoint_every` chunks.

    `out` is created (it must not exist) unless resuming, and locked for one writer. A run that fails
    before its first checkpoint leaves nothing behind; one that fails later prints how to continue. On
    the CPU backend a `Watchdog` ends a process that stops making progress. `extension` (from
    `RunDirectory.extended`, with resume) is applied once the latest checkpoint is restored, so a run
    that cannot continue is left as it was. In a process group every process calls this with the same
    arguments; process 0 writes the files, all of them write the checkpoints.
    """
    out = Path(out)
    hint = f"importjax resume {out}" if options.resume_hint == "" else options.resume_hint
    seconds = stall_seconds() if sweep.policy.watch_for_stalls else None
    if not resume:
        check_space(out, first_files_bytes([run for _, run in sweep.group_runs]))
    with new_directory(out, resume, hint):
        if not resume and primary():
            write_json(out / CONFIG_FILE, config)
        manager, leaving, in_flight = checkpoint_manager(out), False, None
        peers = PeerWatch(peer_seconds(), "the checkpoints are kept: rerun every process with --resume")

        def stalled() -> str:
            again = hint or f"importjax resume {out}"
            return (
                f"importjax: error: no progress for {seconds:.0f} s at 0 % CPU (XLA's CPU runtime has "
                f"been seen to wedge); the checkpoints are kept; continue with: {again}"
            )

        try:
            with peers, collective("training"):
                sweep.start()
                chunk = restore_latest(manager, sweep, set_aside=True) if resume else 0
                if extension is not None:
                    _extend(sweep, out, extension)
                started = time.perf_counter()
                with Watchdog(seconds, stalled) if seconds else contextlib.nullcontext():
                    while not sweep.done:
                        sweep.step()
                        chunk += 1
                        if chunk % options.checkpoint_every == 0 or sweep.done:
                            save_checkpoint(manager, chunk, sweep, in_flight)  # overlaps the next chunk
                            in_flight = chunk
                        if options.progress is not None:
                            options.progress(sweep, chunk, time.perf_counter() - started)
                        if options.stop_after is not None and chunk >= options.stop_after and not sweep.done:
                            return None
                finish_saving(manager, in_flight)
        except BaseException:
            # In a group, a process that fails leaves at once: a checkpoint being written cannot commit
            # without the others, and waiting for it would wait for them.
            leaving = multiprocess()
            raise
        finally:
            if not leaving:
                with contextlib.suppress(Exception):  # a checkpoint still being written commits (or not)
                    manager.wait_until_finished()
                with contextlib.suppress(Exception):  # a failed save is raised again: it was reported
                    manager.close()
        result = sweep.result()
        if primary():
            write_results(out, result, options.title, checkpoint=chunk)
        return result


def check_space(out: Path, needed: int) -> None:
    """Refuse a new run (`WriteError`, one line) where `out`'s file system, on any process, has less free
    space than its first checkpoint and results need (`resources.first_files_bytes`)."""
    free = min(gather_ints(free_mb(out))) * MB
    if free < needed:
        raise WriteError(
            f"--out: {out} has {free / MB:.0f} MB free, the run's first checkpoint and results need about "
            f"{needed / MB:.1f} MB ({DISK_FACTOR} x their estimate + {DISK_EXTRA // 2**20} MiB); allowed: a "
            "file system with that much space"
        )


def _extend(sweep: Sweep, out: Path, extension: dict[str, Any]) -> None:
    """Apply a larger budget once the old one's latest checkpoint is restored."""
    between, learning = sweep.runs_between_evaluations()
    barrier(f"restored {out}")  # every process has read the old config.json
    if primary():
        apply_extension(out, extension)
        if between:
            print(
                f"importjax: note: {between} of {learning} runs stopped between two evaluations (their old "
                "budget ended inside an evaluation period); they go on from there, so their later "
                "evaluations fall at other updates than in a run made with the larger budget from the start",
                file=sys.stderr,
            )


def results_so_far(run: RunDirectory, at: int | None = None, note: bool = True) -> SweepResult | None:
    """A sweep's results at its latest checkpoint (read only), or at checkpoint `at` (`UnreadableCheckpoint`
    if it cannot be read), or None without a checkpoint; `note`: say which newer ones were unreadable.

    A run made on N devices (a process group's included) is read on N devices."""
    run.check_devices()
    sweep = Sweep.create(run.spec, check_memory=False)  # nothing but states is allocated
    manager = checkpoint_manager(run.path, read_only=True) if (run.path / "checkpoints").is_dir() else None
    if manager is None:
        return None
    sweep.start()
    try:
        if at is not None:
            restore_step(manager, sweep, at)
            return sweep.result()
        return sweep.result() if restore_latest(manager, sweep, note=note) else None
    finally:
        manager.close()


def recorded_checkpoint_lost(run: RunDirectory) -> bool:
    """Whether a finished run's summary.json names a checkpoint that cannot be read (then `importjax
    resume` computes it again from the newest readable one)."""
    at = run.summary().get(CHECKPOINT_FIELD) if run.finished else None
    if at is None:
        return False
    try:
        results_so_far(run, at)
    except UnreadableCheckpoint:
        return True
    return False


def sweep(
    env: str = SPEC_DEFAULTS["env"],
    env_options: dict[str, Any] | None = None,
    methods: Sequence[str] = SPEC_DEFAULTS["methods"],
    seeds: int = SPEC_DEFAULTS["seeds"],
    total_env_steps: int = SPEC_DEFAULTS["total_env_steps"],
    grid: dict[str, Sequence[float]] | None = None,
    eval_every: int | None = SPEC_DEFAULTS["eval_every"],
    eval_episodes: int = SPEC_DEFAULTS["eval_episodes"],
    evals_per_chunk: int = SPEC_DEFAULTS["evals_per_chunk"],
    algorithm: str | None = SPEC_DEFAULTS["algorithm"],
    test_curve: bool = SPEC_DEFAULTS["test_curve"],
    first_seed: int = SPEC_DEFAULTS["first_seed"],
    method_grids: dict[str, dict[str, Sequence[float]]] | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    options: RunOptions = RunOptions(),
    on_chunk: Callable[[Sweep], None] | None = None,
) -> SweepResult | None:
    """Train and evaluate `methods` on `env` over `seeds` × `grid`, and select as the paper does.

    The arguments are those of `SweepSpec` (validated before anything compiles, one-line `SweepError`
    otherwise), with the same defaults as `importjax sweep`. Each (method, shape) group compiles once;
    its (config, seed) runs train side by side. With `out`, the run is written to that directory as
    the CLI writes it (config.json, checkpoints, the writer's lock, results files), and `resume`
    continues it there; `options` say how (`RunOptions`). `on_chunk` is called after every chunk.
    """
    spec = SweepSpec(
        env=env,
        env_options=env_options or {},
        methods=methods,
        seeds=seeds,
        total_env_steps=total_env_steps,
        grid=grid or {},
        eval_every=eval_every,
        eval_episodes=eval_episodes,
        evals_per_chunk=evals_per_chunk,
        algorithm=algorithm,
        test_curve=test_curve,
        first_seed=first_seed,
        method_grids=method_grids or {},
    )
    check_call(out, resume, options, on_chunk)
    if out is None:
        run = Sweep.create(spec)
        run.start()
        while not run.done:
            run.step()
            if on_chunk is not None:
                on_chunk(run)
        return run.result()
    config = sweep_config(spec, command="sweep")
    out = check_resumable(out, config).path if resume else check_new(out)
    if on_chunk is not None:
        progress = options.progress

        def options_progress(sweep: Sweep, chunk: int, elapsed: float) -> None:
            if progress is not None:
                progress(sweep, chunk, elapsed)
            on_chunk(sweep)

        options = dataclasses.replace(options, progress=options_progress)
    return run_sweep(Sweep.create(spec), out, config, resume, options)


def check_call(out: Any, resume: Any, options: Any, on_chunk: Any) -> None:
    """`sweep`'s arguments beside the spec's, each refused in one line before anything is made."""
    if out is not None and not isinstance(out, str | os.PathLike):
        raise SweepError(f"out: got {out!r}, allowed: a directory's path (str or Path) or None")
    if not isinstance(resume, bool) or (resume and out is None):
        raise SweepError(f"resume: got {resume!r}, allowed: True (with out) or False")
    if not isinstance(options, RunOptions):
        raise SweepError(f"options: got {options!r}, allowed: a RunOptions")
    if on_chunk is not None and not callable(on_chunk):
        raise SweepError(f"on_chunk: got {on_chunk!r}, allowed: a callable of the sweep, or None")
