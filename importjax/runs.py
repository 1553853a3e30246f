"""Run directories: config.json, Orbax checkpoints between chunks, exact resume, results files."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import fcntl
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import orbax.checkpoint as ocp

from envs_jax.domains import DomainError
from importjax.distributed import PeerWatch, barrier, collective, multiprocess, peer_seconds, primary
from importjax.execution import Watchdog
from importjax.report import read_curves, write_json, write_results
from importjax.spec import SweepError, SweepSpec
from importjax.sweeps import Sweep, SweepResult

CONFIG_FILE = "config.json"
CHECKPOINTS = "checkpoints"
PARTIAL = "partial"
LOCK_FILE = ".lock"


class RunDirectoryError(SweepError):
    """A run directory is damaged, inconsistent with the sweep, or in use by another process."""


def read_json(path: Path) -> dict[str, Any]:
    """A run file's JSON object, or one line naming the file."""
    try:
        document = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RunDirectoryError(
            f"{path}: unreadable ({_reason(error)}); allowed: a file importjax wrote"
        ) from None
    if not isinstance(document, dict):
        raise RunDirectoryError(f"{path}: holds a {type(document).__name__}; allowed: a JSON object")
    return document


def read_summary(path: Path) -> dict[str, Any]:
    """A summary.json, checked for the fields tables and plots read."""
    summary = read_json(path)
    methods = summary.get("methods")
    if not isinstance(methods, dict) or not all(isinstance(m, dict) for m in methods.values()):
        raise RunDirectoryError(f"{path}: no 'methods' table; allowed: a summary.json importjax wrote")
    number = (int, float, type(None))
    wanted = {"env": dict, "total_env_steps": int}
    entry_wanted = {
        "best_config": (dict, type(None)), "test_return_mean": number, "test_return_std": number,
        "val_return_best_mean": number, "diverged_configs": list,
    }  # fmt: skip
    fields = [(key, summary.get(key), kind) for key, kind in wanted.items()] + [
        (f"methods.{method}.{key}", entry.get(key), kind)
        for method, entry in methods.items()
        for key, kind in entry_wanted.items()
    ]
    for field, value, kind in fields:
        if not isinstance(value, kind) or isinstance(value, bool):
            raise RunDirectoryError(
                f"{path}: {field} is {json.dumps(value)[:40]}; allowed: a summary.json importjax wrote"
            )
    return summary


def read_curves_file(path: Path) -> list[dict[str, Any]]:
    """curves.csv's rows, or one line naming the file."""
    try:
        return read_curves(path)
    except (OSError, UnicodeDecodeError, csv.Error, KeyError, ValueError, TypeError) as error:
        raise RunDirectoryError(
            f"{path}: unreadable ({_reason(error)}); allowed: a curves.csv importjax wrote"
        ) from None


def _reason(error: BaseException) -> str:
    """The error's type and the first sentence of its message."""
    text = str(error).splitlines()[0].split(". ")[0] if str(error) else ""
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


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
        previous = read_json(saved)
        check_same_group(out, previous)
        previous, config = (_normalised(_sweep_options(c)) for c in (previous, config))
        if previous != config:
            changed = sorted(k for k in set(previous) | set(config) if previous.get(k) != config.get(k))
            raise SweepError(
                f"--resume: {saved} holds a different config (differs in: {', '.join(changed)}); "
                "allowed: the options the run was made with"
            )
    elif out.exists():
        raise SweepError(f"--out: {str(out)!r} exists; allowed: a new directory, or add --resume")
    barrier(f"checked {out}")  # in a group, every process checks before process 0 makes `out`
    return out


GROUP_KEYS = ("processes", "devices")  # where a run was made: config.json records them


def group_context() -> dict[str, int]:
    """The process and device counts a run is made with (it resumes with the same only: the run axis
    is padded to a multiple of the device count, and each process checkpoints its own shards)."""
    import jax

    return {"processes": jax.process_count(), "devices": jax.device_count()}


def check_same_group(out: Path, saved: dict[str, Any]) -> None:
    """Refuse to resume a run made with another process or device count (one line naming it)."""
    live = group_context()
    if saved.get("processes", 1) != live["processes"]:
        raise SweepError(
            f"--num-processes: got {live['processes']}, allowed: {saved.get('processes', 1)} (the process "
            f"count {str(out)!r} was made with)"
        )
    if "devices" in saved and saved["devices"] != live["devices"]:
        raise SweepError(
            f"devices: got {live['devices']}, allowed: {saved['devices']} (the device count {str(out)!r} "
            "was made with)"
        )


def _sweep_options(config: dict[str, Any]) -> dict[str, Any]:
    """A config without where it ran and its budget history (neither is an option of the sweep)."""
    return {k: v for k, v in config.items() if k not in (*GROUP_KEYS, "extended_from")}


def _normalised(config: dict[str, Any]) -> dict[str, Any]:
    """A config with its sweep spec's defaults filled in (older config files lack newer fields)."""
    if "env" not in config:
        return config
    try:
        return {**config, **SweepSpec.from_json(config).to_json()}
    except (DomainError, TypeError, ValueError, AttributeError):
        return config


def sweep_config(spec: SweepSpec, **context: Any) -> dict[str, Any]:
    """A run directory's config.json: how it was made (`command`, ..., the process and device counts)
    and its sweep spec."""
    return {**context, **group_context(), **spec.to_json()}


def read_config(directory: Path) -> dict[str, Any]:
    path = Path(directory) / CONFIG_FILE
    if not path.is_file():
        raise SweepError(f"directory: {str(directory)!r} holds no {CONFIG_FILE}; allowed: a run directory")
    return read_json(path)


def read_spec(directory: Path) -> SweepSpec:
    """The sweep spec a run directory (a `sweep`, or one setting of a `reproduce`) was made with."""
    config = read_config(directory)
    try:
        if "total_env_steps" not in config and "setting" in config:  # reproduce settings before SweepSpec
            from importjax.presets import PRESETS

            preset = PRESETS[config["preset"]]
            setting = next(s for s in preset.settings if s.name == config["setting"])
            return preset.spec(setting, config["budget"], config["seeds"], config["eval_episodes"], None)
        return SweepSpec.from_json(config)
    except (DomainError, KeyError, StopIteration, TypeError, ValueError, AttributeError) as error:
        path = Path(directory) / CONFIG_FILE
        raise RunDirectoryError(
            f"{path}: inconsistent ({_reason(error)}); allowed: a config.json importjax wrote"
        ) from None


def read_reproduction(directory: Path) -> dict[str, Any] | None:
    """A reproduction directory's config.json (checked), or None for any other run directory."""
    config = read_config(directory)
    if config.get("command") != "reproduce" or "setting" in config:
        return None
    from importjax.presets import PRESETS

    path = Path(directory) / CONFIG_FILE
    checks = {
        "preset": lambda v: v in PRESETS,
        "budget": lambda v: isinstance(v, str) and (v in ("quick", "paper") or v.isdigit()),
        "seeds": lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
        "eval_episodes": lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
    }
    checks["grid"] = lambda v: isinstance(v, dict) and all(isinstance(x, list) and x for x in v.values())
    optional = {"grid": {}}  # older reproductions did not record their grid
    for key, ok in checks.items():
        value = config.get(key, optional.get(key))
        if value is None or not ok(value):
            raise RunDirectoryError(
                f"{path}: inconsistent ({key}: {config.get(key)!r}); allowed: a config.json importjax wrote"
            )
    return config


KEPT_IN_PLACE = (CONFIG_FILE, CHECKPOINTS, LOCK_FILE, "tensorboard")


def extended_config(directory: Path, total_env_steps: int) -> dict[str, Any]:
    """The config.json that gives every run of a sweep directory, finished or not, the larger budget
    `total_env_steps`; nothing is written (`run_sweep(extension=...)` applies it once the latest
    checkpoint has been restored).

    Checked (one line naming what is wrong): a sweep (not part of a reproduction) with checkpoints and
    a fixed `eval_every`, and a budget above the old one. Applied, config.json holds the new budget (and
    `extended_from` the old ones) and the results at the old budget move to DIRECTORY/budget-OLD/. A
    run whose old budget ended at an evaluation (episodes of fixed length, the budget a multiple of
    eval_every × episodes per update × T) continues exactly as a run made with the new budget would;
    `run_sweep` notes how many did not.
    """
    directory = Path(directory)
    config = read_config(directory)
    if config.get("command") == "reproduce":
        raise SweepError(
            f"--total-env-steps: {str(directory)!r} is (part of) a reproduction; allowed: a sweep directory"
        )
    spec = read_spec(directory)
    old = spec.total_env_steps
    if not isinstance(total_env_steps, int) or total_env_steps <= old:
        raise SweepError(
            f"--total-env-steps: got {total_env_steps!r}, allowed: more than the {old} env steps "
            f"{str(directory)!r} was made with"
        )
    if spec.eval_every is None:
        raise SweepError(
            f"--total-env-steps: {str(directory)!r} evaluates about 40 times per run (eval_every: null), an "
            "interval that depends on the budget; allowed: a run made with --eval-every"
        )
    checkpoints = directory / CHECKPOINTS
    if not checkpoints.is_dir() or not any(step.name.isdigit() for step in checkpoints.iterdir()):
        raise SweepError(
            f"--total-env-steps: {str(directory)!r} holds no checkpoint; allowed: a run with checkpoints"
        )
    extended = dataclasses.replace(spec, total_env_steps=total_env_steps)  # validates the new budget
    Sweep.create(extended)  # and that its plan fits in memory; nothing compiles
    return {**config, **extended.to_json(), "extended_from": [*config.get("extended_from", []), old]}


def apply_extension(directory: Path, new_config: dict[str, Any]) -> None:
    """Move the results at the old budget to DIRECTORY/budget-OLD/ and write `new_config` (from
    `extended_config`); the caller holds the directory's writer lock."""
    kept = directory / f"budget-{new_config['extended_from'][-1]}"
    moving = [
        p for p in directory.iterdir() if p.name not in KEPT_IN_PLACE and not p.name.startswith("budget-")
    ]
    if moving:
        kept.mkdir(exist_ok=True)
    for path in moving:
        path.rename(kept / path.name)
    write_json(directory / CONFIG_FILE, new_config)


@contextlib.contextmanager
def writer_lock(directory: Path) -> Iterator[None]:
    """Hold the directory's single-writer lock for the block (an flock: the kernel releases it when the
    process ends, however it ends, so a crashed writer leaves no stale lock)."""
    path = Path(directory) / LOCK_FILE
    try:
        handle = open(path, "a+")  # noqa: SIM115 - held open for the block: the lock lives as long as it
    except OSError as error:
        raise RunDirectoryError(
            f"--out: {str(path)!r}: {error.strerror}; allowed: a writable run directory"
        ) from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise RunDirectoryError(
            f"--out: {str(directory)!r} is being written by {holder}; allowed: one writer per run directory"
        ) from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"process {os.getpid()}\n")
    handle.flush()
    try:
        yield
    finally:
        handle.close()


@contextlib.contextmanager
def new_directory(out: Path, resume: bool, resume_hint: str | None = None) -> Iterator[Path]:
    """Create `out` (unless resuming) and lock it for the block. If the block fails before anything
    worth keeping was written (no checkpoint), `out` is removed again, with the parent directories
    this call created while they are empty; otherwise `resume_hint` (if any) is printed.

    In a process group, process 0 does all this and the others wait for it."""
    out = Path(out)
    if not primary():
        barrier(f"made {out}")
        yield out
        return
    created = []  # directories this call made, deepest first
    if not resume:
        created = [p for p in [out, *out.parents] if not p.exists()]
        try:
            out.mkdir(parents=True)
        except FileExistsError:
            raise SweepError(
                f"--out: {str(out)!r} exists; allowed: a new directory, or add --resume"
            ) from None
        except OSError as error:
            raise SweepError(
                f"--out: {str(out)!r}: {error.strerror}; allowed: a directory that can be made"
            ) from None
    try:
        with writer_lock(out):
            barrier(f"made {out}")
            yield out
    except BaseException as error:
        if not _has_checkpoint(out):
            if created:
                shutil.rmtree(out, ignore_errors=True)
                for parent in created[1:]:
                    with contextlib.suppress(OSError):
                        parent.rmdir()  # only while empty: another run may have started inside it
        elif resume_hint and not isinstance(error, DomainError):  # a refusal changed nothing
            print(
                f"importjax: stopped; the checkpoints are kept; continue with: {resume_hint}", file=sys.stderr
            )
        raise


def _has_checkpoint(out: Path) -> bool:
    """Whether `out` or a run directory inside it (a reproduction's setting) holds a checkpoint or results."""
    return any(out.rglob("summary.json")) or any(
        step.name.isdigit() for p in out.rglob(CHECKPOINTS) if p.is_dir() for step in p.iterdir()
    )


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
    reason = ""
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
            reason = _reason(error)
            if step != steps[-1]:
                print(
                    f"checkpoint {step} unreadable ({reason}); falling back to an older one", file=sys.stderr
                )
            continue
        sweep.load_state_tree(restored["states"], restored["records"])
        if set_aside and index:
            _set_aside(manager, steps[:index])
        return int(restored["progress"]["chunk"])
    if steps:
        raise RunDirectoryError(
            f"{manager.directory}: no checkpoint matches this sweep ({reason}); allowed: checkpoints of the "
            f"sweep in {CONFIG_FILE}"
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


def restore_partial(out: Path, sweep: Sweep) -> int:
    """Load an unfinished run's latest checkpoint into `sweep` (read only); returns its chunk count.

    A run made on N devices (a process group's included) is read on N devices."""
    if not (Path(out) / CHECKPOINTS).is_dir():
        return 0
    saved, live = read_config(out).get("devices"), group_context()["devices"]
    if saved is not None and saved != live:
        raise RunDirectoryError(
            f"devices: got {live}, allowed: {saved} (the device count {str(out)!r} was made with; on one "
            f"host: XLA_FLAGS=--xla_force_host_platform_device_count={saved} importjax report {out})"
        )
    manager = checkpoint_manager(out, read_only=True)
    sweep.start()
    try:
        return restore_latest(manager, sweep)
    finally:
        manager.close()


def stall_seconds() -> float | None:
    """Seconds of idle CPU after which a run counts as wedged (see `Watchdog`): IMPORTJAX_STALL_SECONDS,
    default 300; 0 turns the watchdog off."""
    text = os.environ.get("IMPORTJAX_STALL_SECONDS", "300")
    try:
        seconds = float(text)
    except ValueError:
        seconds = -1.0
    if not seconds >= 0 or seconds == float("inf"):
        raise SweepError(f"IMPORTJAX_STALL_SECONDS: got {text!r}, allowed: a number of seconds >= 0 (0: off)")
    return seconds or None


def run_sweep(
    sweep: Sweep,
    out: Path,
    config: dict[str, Any],
    resume: bool = False,
    checkpoint_every: int = 1,
    progress: Callable[[Sweep, int, float], None] | None = None,
    title: str = "",
    stop_after: int | None = None,
    resume_hint: str | None = "",
    extension: dict[str, Any] | None = None,
) -> SweepResult | None:
    """Run (or resume) `sweep` in `out`, checkpointing every `checkpoint_every` chunks.

    `out` is created (it must not exist) unless resuming, and locked for one writer. A run that fails
    before its first checkpoint leaves nothing behind; one that fails later prints how to continue
    (`resume_hint`: "" for `importjax resume OUT`, None for nothing, when a caller says it). On the CPU
    backend a `Watchdog` ends a process that stops making progress. `stop_after` ends the process's
    work after that many chunks (for tests of resume). `extension` (from `extended_config`, with
    resume) is applied once the latest checkpoint is restored, so a run that cannot continue is left as
    it was. In a process group every process calls this with the same arguments; process 0 writes the
    files, all of them write the checkpoints.
    """
    out = Path(out)
    hint = f"importjax resume {out}" if resume_hint == "" else resume_hint
    seconds = stall_seconds() if sweep.policy.watch_for_stalls else None
    with new_directory(out, resume, hint):
        if not resume and primary():
            write_json(out / CONFIG_FILE, config)
        manager, leaving = checkpoint_manager(out), False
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
                    between, learning = sweep.runs_between_evaluations()
                    barrier(f"restored {out}")  # every process has read the old config.json
                    if primary():
                        apply_extension(out, extension)
                        if between:
                            print(
                                f"importjax: note: {between} of {learning} runs stopped between two "
                                "evaluations (their old budget ended inside an evaluation period); they go "
                                "on from there, so their later evaluations fall at other updates than in a "
                                "run made with the larger budget from the start",
                                file=sys.stderr,
                            )
                started = time.perf_counter()
                with Watchdog(seconds, stalled) if seconds else contextlib.nullcontext():
                    while not sweep.done:
                        sweep.step()
                        chunk += 1
                        if chunk % checkpoint_every == 0 or sweep.done:
                            save_checkpoint(manager, chunk, sweep)  # asynchronous: overlaps the next chunk
                        if progress is not None:
                            progress(sweep, chunk, time.perf_counter() - started)
                        if stop_after is not None and chunk >= stop_after and not sweep.done:
                            return None
        except BaseException:
            # In a group, a process that fails leaves at once: a checkpoint being written cannot commit
            # without the others, and waiting for it would wait for them.
            leaving = multiprocess()
            raise
        finally:
            if not leaving:
                with contextlib.suppress(Exception):  # a checkpoint still being written commits (or not)
                    manager.wait_until_finished()
                manager.close()
        result = sweep.result()
        if primary():
            write_results(out, result, title)
        return result
