"""Orbax checkpoints of a sweep between chunks: save, restore the newest readable one, set aside the rest."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import orbax.checkpoint as ocp

from importjax.io.files import RunDirectoryError, reason
from importjax.sweeps.distributed import barrier, primary
from importjax.sweeps.sweep import Sweep

CHECKPOINTS = "checkpoints"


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


def restore_latest(manager: ocp.CheckpointManager, sweep: Sweep, set_aside: bool = False) -> int:
    """Load the newest readable checkpoint into `sweep`; returns its chunk count (0 if none).

    Orbax commits a checkpoint atomically, so a half-written one is never listed; one that fails to
    read falls back to the one before it. With `set_aside` (a run that goes on), the unreadable newer
    ones are then renamed `unreadable-N`: Orbax would otherwise skip saving their chunks again and,
    keeping the newest two, delete the readable one restored here. If none matches the sweep's state
    (another sweep's checkpoints, damaged files), `RunDirectoryError` names the directory and nothing
    is changed.
    """
    states, _ = sweep.state_tree()  # the live (freshly initialised) states give the structure
    steps = sorted(manager.all_steps(), reverse=True)
    why = ""
    for index, step in enumerate(steps):
        try:
            _check_like(_states_metadata(Path(manager.directory) / str(step)), states)
            restored = manager.restore(
                step,
                args=ocp.args.Composite(
                    states=ocp.args.StandardRestore(states),
                    records=ocp.args.StandardRestore(),
                    progress=ocp.args.JsonRestore(),
                ),
            )
        except Exception as error:  # noqa: BLE001 - any unreadable checkpoint falls back to an older one
            why = reason(error)
            if step != steps[-1]:
                print(f"checkpoint {step} unreadable ({why}); falling back to an older one", file=sys.stderr)
            continue
        sweep.load_state_tree(restored["states"], restored["records"])
        if set_aside and index:
            _set_aside(manager, steps[:index])
        return int(restored["progress"]["chunk"])
    if steps:
        raise RunDirectoryError(
            f"{manager.directory}: no checkpoint matches this sweep ({why}); allowed: checkpoints of the "
            "sweep in config.json"
        )
    return 0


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
    from absl import logging

    verbosity = logging.get_verbosity()
    logging.set_verbosity(logging.ERROR)
    try:
        return ocp.StandardCheckpointer().metadata(step_directory / "states")
    finally:
        logging.set_verbosity(verbosity)


def _check_like(metadata: Any, live: Any) -> None:
    """Raise ValueError unless a checkpoint's array metadata has `live`'s arrays (shapes and dtypes): read
    before restoring, as Orbax's own mismatch errors leave unraisable exceptions behind."""
    import jax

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
