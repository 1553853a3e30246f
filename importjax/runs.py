"""Run directories: config.json, Orbax checkpoints between chunks, exact resume, results files."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import orbax.checkpoint as ocp

from envs_jax import TaskOptionError
from importjax.report import write_json, write_results
from importjax.spec import SweepError, SweepSpec
from importjax.sweep import Sweep, SweepResult

CONFIG_FILE = "config.json"
CHECKPOINTS = "checkpoints"
PARTIAL = "partial"


def prepare_directory(out: Path, config: dict[str, Any], resume: bool) -> Path:
    """Check `out` before anything runs: a new directory, or (with resume) one made with `config`."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(
            f"--out: {str(out)!r} is a file, allowed: a new directory (or an existing run with --resume)"
        )
    if resume:
        saved = out / CONFIG_FILE
        if not saved.is_file():
            raise SweepError(f"--resume: {str(out)!r} holds no {CONFIG_FILE}; allowed: a run directory")
        previous = _normalised(json.loads(saved.read_text()))
        config = _normalised(config)
        if previous != config:
            changed = sorted(k for k in set(previous) | set(config) if previous.get(k) != config.get(k))
            raise SweepError(
                f"--resume: {str(out)!r} was made with a different config (differs in: {', '.join(changed)})"
            )
    elif out.exists():
        raise SweepError(f"--out: {str(out)!r} exists; allowed: a new directory, or add --resume")
    return out


def _normalised(config: dict[str, Any]) -> dict[str, Any]:
    """A config with its sweep spec's defaults filled in (older config files lack newer fields)."""
    if "env" not in config:
        return config
    try:
        return {**config, **SweepSpec.from_json(config).to_json()}
    except (SweepError, TaskOptionError, TypeError):
        return config


def sweep_config(spec: SweepSpec, **context: Any) -> dict[str, Any]:
    """A run directory's config.json: how it was made (`command`, ...) and its sweep spec."""
    return {**context, **spec.to_json()}


def read_config(directory: Path) -> dict[str, Any]:
    path = Path(directory) / CONFIG_FILE
    if not path.is_file():
        raise SweepError(f"directory: {str(directory)!r} holds no {CONFIG_FILE}; allowed: a run directory")
    return json.loads(path.read_text())


def read_spec(directory: Path) -> SweepSpec:
    """The sweep spec a run directory (a `sweep`, or one setting of a `reproduce`) was made with."""
    config = read_config(directory)
    if "total_env_steps" not in config and "setting" in config:  # reproduce settings before SweepSpec
        from importjax.presets import PRESETS

        preset = PRESETS[config["preset"]]
        setting = next(s for s in preset.settings if s.name == config["setting"])
        return preset.spec(setting, config["budget"], config["seeds"], config["eval_episodes"], None)
    return SweepSpec.from_json(config)


def checkpoint_manager(out: Path, max_to_keep: int = 2, read_only: bool = False) -> ocp.CheckpointManager:
    """The run's checkpoints; `read_only` for looking at a run that may still be going."""
    if read_only:  # Orbax's read-only mode keeps no count and makes no directory
        options = ocp.CheckpointManagerOptions(read_only=True, create=False, save_interval_steps=0)
    else:
        options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True)
    return ocp.CheckpointManager((Path(out) / CHECKPOINTS).absolute(), options=options)


def save_checkpoint(manager: ocp.CheckpointManager, chunk: int, sweep: Sweep) -> None:
    states, records = sweep.state_tree()
    manager.save(
        chunk,
        args=ocp.args.Composite(
            states=ocp.args.StandardSave(states),
            records=ocp.args.StandardSave(records),
            progress=ocp.args.JsonSave({"chunk": chunk}),
        ),
    )


def restore_latest(manager: ocp.CheckpointManager, sweep: Sweep) -> int:
    """Load the newest readable checkpoint into `sweep`; returns its chunk count (0 if none).

    Orbax commits a checkpoint atomically, so a half-written one is never listed; one that fails to
    read falls back to the one before it.
    """
    states, _ = sweep.state_tree()  # the live (freshly initialised) states give the structure
    for step in sorted(manager.all_steps(), reverse=True):
        try:
            restored = manager.restore(
                step,
                args=ocp.args.Composite(
                    states=ocp.args.StandardRestore(states),
                    records=ocp.args.StandardRestore(),
                    progress=ocp.args.JsonRestore(),
                ),
            )
        except Exception as error:  # noqa: BLE001 - any unreadable checkpoint falls back to an older one
            print(f"checkpoint {step} unreadable ({type(error).__name__}); falling back to an older one")
            continue
        sweep.load_state_tree(restored["states"], restored["records"])
        return int(restored["progress"]["chunk"])
    return 0


def restore_partial(out: Path, sweep: Sweep) -> int:
    """Load an unfinished run's latest checkpoint into `sweep` (read only); returns its chunk count."""
    if not (Path(out) / CHECKPOINTS).is_dir():
        return 0
    manager = checkpoint_manager(out, read_only=True)
    sweep.start()
    try:
        return restore_latest(manager, sweep)
    finally:
        manager.close()


def run_sweep(
    sweep: Sweep,
    out: Path,
    config: dict[str, Any],
    resume: bool = False,
    checkpoint_every: int = 1,
    progress: Callable[[Sweep, int, float], None] | None = None,
    title: str = "",
    stop_after: int | None = None,
) -> SweepResult | None:
    """Run (or resume) `sweep` in `out`, checkpointing every `checkpoint_every` chunks.

    `stop_after` ends the process's work after that many chunks (for tests of resume).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        write_json(out / CONFIG_FILE, config)
    manager = checkpoint_manager(out)
    sweep.start()
    chunk = restore_latest(manager, sweep) if resume else 0
    started = time.perf_counter()
    while not sweep.done:
        sweep.step()
        chunk += 1
        if chunk % checkpoint_every == 0 or sweep.done:
            save_checkpoint(manager, chunk, sweep)
        if progress is not None:
            progress(sweep, chunk, time.perf_counter() - started)
        if stop_after is not None and chunk >= stop_after and not sweep.done:
            manager.wait_until_finished()
            return None
    manager.wait_until_finished()
    manager.close()
    result = sweep.result()
    write_results(out, result, title)
    return result
