"""Orbax checkpoints of a sweep between chunks: save, restore the newest readable one, set aside the rest."""

from __future__ import annotations

import contextlib
import logging
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import orbax.checkpoint as ocp

from importjax.errors import RunDirectoryError
from importjax.io.files import MB, free_mb, reason, write_failure
from importjax.sweeps.distributed import barrier, gather_ints, primary
from importjax.sweeps.resources import checkpoint_bytes, disk_bytes
from importjax.sweeps.sweep import Sweep

CHECKPOINTS = "checkpoints"
# How Orbax's errors read when a file could not be written (tensorstore's statuses, the OS's errors).
WRITE_SIGNS = ("no space left", "resource_exhausted", "os_error_code", "read-only file system",
               "disk quota", "permission denied", "failed writing")  # fmt: skip


def checkpoint_manager(out: Path, max_to_keep: int = 2, read_only: bool = False) -> ocp.CheckpointManager:
    """The run's checkpoints; `read_only` for looking at a run that may still be going."""
    if read_only:  # Orbax's read-only mode keeps no count and makes no directory
        logging.getLogger("absl").addFilter(READ_ONLY_NOTE)
        options = ocp.CheckpointManagerOptions(read_only=True, create=False, save_interval_steps=0)
    else:  # a save that failed (a full disk) left its temporary directory: removed when the run goes on
        quiet_saves()
        options = ocp.CheckpointManagerOptions(
            max_to_keep=max_to_keep, create=True, cleanup_tmp_directories=True
        )
    return ocp.CheckpointManager((Path(out) / CHECKPOINTS).absolute(), options=options)


def save_checkpoint(
    manager: ocp.CheckpointManager, chunk: int, sweep: Sweep, in_flight: int | None = None
) -> None:
    """Start saving `chunk` (asynchronous: it overlaps the next chunk) once the save of `in_flight` has
    committed. A write that fails or would not fit, here or in the background, is a `WriteError` naming
    the checkpoint and the space it needs; the earlier checkpoints are left as they are."""
    finish_saving(manager, in_flight)
    states, records = sweep.state_tree()
    path, needed = Path(manager.directory) / str(chunk), disk_bytes(checkpoint_bytes(states, records))
    free = min(gather_ints(free_mb(manager.directory)))  # the least of every process
    if free * MB < needed:
        raise write_failure(path, None, needed)
    try:
        manager.save(
            chunk,
            args=ocp.args.Composite(
                states=ocp.args.StandardSave(states),
                records=ocp.args.StandardSave(records),
                progress=ocp.args.JsonSave({"chunk": chunk}),
            ),
        )
    except Exception as error:
        raise _failed(manager, path, error, needed) from None


def finish_saving(manager: ocp.CheckpointManager, step: int | None) -> None:
    """Wait for the save of `step` (if any) to commit; `WriteError` naming it if it failed."""
    if step is None:
        return
    try:
        manager.wait_until_finished()
    except Exception as error:
        raise _failed(manager, Path(manager.directory) / str(step), error) from None


def _failed(
    manager: ocp.CheckpointManager, path: Path, error: Exception, needed: int | None = None
) -> Exception:
    """A failed save's `WriteError` (its temporary directory removed), or `error` if it is no write's."""
    written = isinstance(error, OSError) and not isinstance(error, ConnectionError)
    if not written and not any(sign in str(error).lower() for sign in WRITE_SIGNS):
        return error
    if primary():
        for partial in Path(manager.directory).glob("*.orbax-checkpoint-tmp*"):
            shutil.rmtree(partial, ignore_errors=True)
    cause = OSError(28, "No space left on device") if "no space left" in str(error).lower() else error
    failure = write_failure(path, cause, needed)
    failure.background = True
    return failure


class _OrbaxErrors(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.levelno >= logging.ERROR and "orbax" in record.pathname)


class _ReadOnlyNote(logging.Filter):
    """Orbax's warning that a read-only manager's directory is read only: what was asked for."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Given directory is read only")


ORBAX_ERRORS, READ_ONLY_NOTE = _OrbaxErrors(), _ReadOnlyNote()


def quiet_saves() -> None:
    """Leave out the tracebacks Orbax's background threads log, several times over, for a failed save
    (they may outlive the run): the failure itself reaches `save_checkpoint` or `finish_saving`."""
    logging.getLogger("absl").addFilter(ORBAX_ERRORS)  # once: a logger holds a filter once


class UnreadableCheckpoint(RunDirectoryError):
    """A checkpoint asked for by its step that cannot be read: `path` and `why`."""

    def __init__(self, path: Path, why: str):
        super().__init__(f"{path}: unreadable ({why})")
        self.path, self.why = path, why


def restore_step(manager: ocp.CheckpointManager, sweep: Sweep, step: int) -> int:
    """Load checkpoint `step` (and no other) into `sweep`, read by this process alone; returns its chunk
    count, or raises `UnreadableCheckpoint` naming it."""
    path = Path(manager.directory) / str(step)
    try:
        restored = _read(path, sweep.state_tree()[0])
    except Exception as error:  # noqa: BLE001 - any failure to read is the checkpoint's
        raise UnreadableCheckpoint(path, reason(error)) from None
    sweep.load_state_tree(restored["states"], restored["records"])
    return int(restored["progress"]["chunk"])


def restore_latest(
    manager: ocp.CheckpointManager, sweep: Sweep, set_aside: bool = False, note: bool = True
) -> int:
    """Load the newest checkpoint every process can read into `sweep`; returns its chunk count (0 if none).

    Orbax commits a checkpoint atomically, so a half-written one is never listed; one that fails to
    read (truncated or missing files, another sweep's) is skipped with one line saying why. Each
    process reads without collectives, then the group agrees on the newest step all of them read
    (`gather_ints`: a step one process cannot read is skipped by all). With `set_aside` (a run that
    goes on), the skipped newer ones are then renamed `unreadable-N`: Orbax would otherwise skip saving
    their chunks again and, keeping the newest two, delete the readable one restored here; each skipped
    one is noted on stderr unless `note` is false. If none can be read, `RunDirectoryError` names the
    directory and nothing is changed.
    """
    states, _ = sweep.state_tree()  # the live (freshly initialised) states give the structure
    # The steps as they are now, not as when the manager was made: a run still going (read by `report`)
    # replaces its two checkpoints every chunk, and those listed then may be gone.
    manager.reload()
    root, steps = Path(manager.directory), sorted(manager.all_steps(), reverse=True)
    if not steps:
        return 0
    why: dict[int, str] = {}
    mine, restored, bound, first = -1, None, steps[0], []
    while True:
        if mine > bound or restored is None:
            mine, restored = -1, None
            for step in (s for s in steps if s <= bound and s not in why):
                try:
                    restored = _read(root / str(step), states)
                except Exception as error:  # noqa: BLE001 - any unreadable checkpoint falls back to an older one
                    why[step] = reason(error)
                    continue
                mine = step
                break
        everyone = gather_ints(mine)
        first = first or everyone  # each process's newest readable step
        bound = min(everyone)
        if bound < 0 or all(step == bound for step in everyone):
            break
    if bound < 0:
        detail = next(iter(why.values()), "unreadable on another process")
        raise RunDirectoryError(
            f"{root}: no checkpoint matches this sweep ({detail}); allowed: checkpoints of the sweep in "
            "config.json"
        )
    skipped = [step for step in steps if step > bound]
    doing = "resuming from" if set_aside else "reading"
    for step in skipped if note else ():
        readers = [str(p) for p, newest in enumerate(first) if newest < step]
        cause = why.get(step) or f"process {', '.join(readers)} of {len(first)} cannot read it"
        print(f"importjax: note: checkpoint {step} is unreadable ({cause}); {doing} checkpoint {bound}",
              file=sys.stderr)  # fmt: skip
    sweep.load_state_tree(restored["states"], restored["records"])
    if set_aside and skipped:
        _set_aside(manager, skipped)
    return int(restored["progress"]["chunk"])


def _read(step_directory: Path, states: Any) -> dict[str, Any]:
    """A checkpoint's items read by this process alone (Orbax's managers and checkpointers end a
    restore at a barrier of every process, which a process that failed to read would never reach)."""
    _check_like(_states_metadata(step_directory), states)
    with _quiet():
        arrays = ocp.StandardCheckpointHandler()
        try:
            return {
                "states": arrays.restore(step_directory / "states", args=ocp.args.StandardRestore(states)),
                "records": arrays.restore(step_directory / "records", args=ocp.args.StandardRestore()),
                "progress": ocp.JsonCheckpointHandler().restore(
                    step_directory / "progress", args=ocp.args.JsonRestore()
                ),
            }
        finally:
            arrays.close()


def _set_aside(manager: ocp.CheckpointManager, steps: list[int]) -> None:
    """Rename unreadable checkpoints `unreadable-N` (kept for inspection, no longer Orbax's steps)."""
    root = Path(manager.directory)
    if primary():
        for step in steps:
            target = root / f"unreadable-{step}"
            while target.exists():
                target = target.with_name(target.name + "-again")
            (root / str(step)).rename(target)
            print(f"checkpoint {step} set aside as {target}", file=sys.stderr)
    barrier(f"set aside {root}")
    manager.reload()


def _states_metadata(step_directory: Path) -> Any:
    """The array metadata of a checkpoint's states, read quietly (Orbax warns that the item directory
    lacks the step's metadata file, which lives one level up)."""
    with _quiet():
        return ocp.StandardCheckpointer().metadata(step_directory / "states")


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    from absl import logging as absl_logging

    verbosity = absl_logging.get_verbosity()
    absl_logging.set_verbosity(absl_logging.ERROR)
    try:
        yield
    finally:
        absl_logging.set_verbosity(verbosity)


def _check_like(metadata: Any, live: Any) -> None:
    """Raise ValueError unless a checkpoint's array metadata has `live`'s arrays (shapes and dtypes): read
    before restoring, as Orbax's own mismatch errors leave unraisable exceptions behind."""
    import jax

    if getattr(metadata, "item_metadata", metadata) is None:  # Orbax's answer for a missing directory
        raise ValueError("its states' array metadata is missing")
    tree = getattr(getattr(metadata, "item_metadata", metadata), "tree", metadata)

    def signature(leaves):
        return sorted((tuple(leaf.shape), str(leaf.dtype)) for leaf in leaves)

    stored, wanted = signature(jax.tree.leaves(tree)), signature(jax.tree.leaves(live))
    if stored != wanted:
        mismatch = next(((a, b) for a, b in zip(stored, wanted, strict=False) if a != b), None)
        detail = (
            f"an array {mismatch[0]} where {mismatch[1]}"
            if mismatch
            else f"{len(stored)} arrays, not {len(wanted)}"
        )
        raise ValueError(f"its states hold {detail}")


def has_checkpoint(directory: Path) -> bool:
    """Whether `directory` holds a committed checkpoint."""
    root = Path(directory) / CHECKPOINTS
    return root.is_dir() and any(step.name.isdigit() for step in root.iterdir())
