"""A run directory: `RunDirectory`, its config.json read once, and its lifecycle (made, locked, extended).

A directory is a `sweep`'s, one `setting` of a reproduction (a sweep inside it), or a `reproduction`
(its settings' directories inside). Process 0 of a group writes it; every process reads it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from envs_jax.domains import DomainError
from importjax.errors import RunDirectoryError, SweepError
from importjax.io.checkpoints import CHECKPOINTS, has_checkpoint
from importjax.io.curves import FILE as CURVES_FILE
from importjax.io.curves import read_curves
from importjax.io.files import read_json, reason, write_json
from importjax.io.summary import FILE as SUMMARY_FILE
from importjax.io.summary import read_summary
from importjax.sweeps.distributed import barrier, primary
from importjax.sweeps.results import MethodResult
from importjax.sweeps.spec import SPEC_DEFAULTS, SweepSpec

CONFIG_FILE = "config.json"
PARTIAL = "partial"
LOCK_FILE = ".lock"
GROUP_KEYS = ("processes", "devices")  # where a run was made: config.json records them
KEPT_IN_PLACE = (CONFIG_FILE, CHECKPOINTS, LOCK_FILE, "tensorboard")
SETTINGS_KEY = "settings"  # a reproduction's config.json: its settings' directory names, in table order
# What config.json records of where and how far a run went; none is an option of the sweep.
RECORD_KEYS = (*GROUP_KEYS, "extended_from", SETTINGS_KEY)


def group_context() -> dict[str, int]:
    """The process and device counts a run is made with (it resumes with the same only: the run axis
    is padded to a multiple of the device count, and each process checkpoints its own shards)."""
    import jax

    return {"processes": jax.process_count(), "devices": jax.device_count()}


def sweep_config(spec: SweepSpec, **context: Any) -> dict[str, Any]:
    """A run directory's config.json: how it was made (`command`, ..., the process and device counts)
    and its sweep spec."""
    return {**context, **group_context(), **spec.to_json()}


@dataclasses.dataclass(frozen=True)
class RunDirectory:
    """A run directory as read once: its path, config.json, kind and (for a sweep) its spec."""

    path: Path
    config: dict[str, Any]
    kind: str  # "sweep", "setting" (of a reproduction) or "reproduction"
    spec: SweepSpec | None  # None for a reproduction

    @classmethod
    def load(cls, path: Path) -> RunDirectory:
        """The run directory at `path`, or one line naming what is wrong with it."""
        path = Path(path)
        file = path / CONFIG_FILE
        if not file.is_file():
            if path.name == PARTIAL and (path.parent / CONFIG_FILE).is_file():
                raise SweepError(
                    f"directory: {str(path)!r} holds the results so far of {str(path.parent)!r}; allowed: "
                    "that run directory (it reads an unfinished run's results itself)"
                )
            raise SweepError(f"directory: {str(path)!r} holds no {CONFIG_FILE}; allowed: a run directory")
        config = read_json(file)
        if config.get("command") == "reproduce" and "setting" not in config:
            names = config.get(SETTINGS_KEY, [])  # the rest `paper.reproduction.Reproduction.of` checks
            if not (isinstance(names, list) and all(_is_name(n) for n in names)):
                raise RunDirectoryError(
                    f"{file}: inconsistent ({SETTINGS_KEY}: {names!r}); allowed: a config.json importjax "
                    "wrote"
                )
            return cls(path, config, "reproduction", None)
        try:
            spec = SweepSpec.from_json(config)
        except (DomainError, TypeError, ValueError, AttributeError) as error:
            raise RunDirectoryError(
                f"{file}: inconsistent ({reason(error)}); allowed: a config.json importjax wrote"
            ) from None
        return cls(path, config, "setting" if "setting" in config else "sweep", spec)

    @property
    def setting(self) -> str | None:
        """A reproduction setting's name (its table column), else None."""
        return self.config.get("setting")

    @property
    def finished(self) -> bool:
        """Whether its results are written (summary.json marks a finished run)."""
        return (self.path / SUMMARY_FILE).is_file()

    def summary(self) -> dict[str, Any]:
        return read_summary(self.path / SUMMARY_FILE)

    def curves(self) -> dict[str, MethodResult]:
        return read_curves(self.path / CURVES_FILE)

    def settings(self) -> list[RunDirectory]:
        """A reproduction's settings begun so far, in the order config.json lists them (a config.json
        without the list: the subdirectories that hold a setting, by name)."""
        names = self.config.get(SETTINGS_KEY) or sorted(p.name for p in self.path.iterdir() if p.is_dir())
        runs = [RunDirectory.load(self.path / n) for n in names if (self.path / n / CONFIG_FILE).is_file()]
        return [run for run in runs if run.kind == "setting"]

    def check_group(self) -> None:
        """Refuse to resume a run made with another process or device count (one line)."""
        live = group_context()
        if self.config.get("processes", 1) != live["processes"]:
            raise SweepError(
                f"--num-processes: got {live['processes']}, allowed: {self.config.get('processes', 1)} (the "
                f"process count {str(self.path)!r} was made with)"
            )
        self.check_devices()

    def check_devices(self) -> None:
        """Refuse to read the checkpoints of a run made on another device count (one line)."""
        live = group_context()
        if "devices" in self.config and self.config["devices"] != live["devices"]:
            saved = self.config["devices"]
            raise RunDirectoryError(
                f"devices: got {live['devices']}, allowed: {saved} (the device count {str(self.path)!r} was "
                f"made with; on one host: XLA_FLAGS=--xla_force_host_platform_device_count={saved})"
            )

    def check_options(self, config: dict[str, Any]) -> None:
        """Refuse `--resume` with options other than the run was made with (one line naming them)."""
        previous, given = (_sweep_options(c) for c in (self.config, config))
        if previous != given:
            changed = sorted(k for k in set(previous) | set(given) if previous.get(k) != given.get(k))
            raise SweepError(
                f"--resume: {self.path / CONFIG_FILE} holds a different config (differs in: "
                f"{', '.join(changed)}); allowed: the options the run was made with"
            )

    def extended(self, total_env_steps: int) -> dict[str, Any]:
        """The config.json that gives every run of this sweep, finished or not, the larger budget
        `total_env_steps`; nothing is written (`runner.run_sweep(extension=...)` applies it once the
        latest checkpoint is restored).

        Checked (one line naming what is wrong): a sweep (not part of a reproduction) with checkpoints
        and a fixed `eval_every`, and a budget above the old one. Applied, config.json holds the new
        budget (and `extended_from` the old ones) and the results at the old budget move to
        DIRECTORY/budget-OLD/. A run whose old budget ended at an evaluation continues exactly as a run
        made with the new budget would; `run_sweep` notes how many did not.
        """
        if self.kind != "sweep":
            raise SweepError(
                f"--total-env-steps: {str(self.path)!r} is (part of) a reproduction; allowed: a sweep "
                "directory"
            )
        old = self.spec.total_env_steps
        if not isinstance(total_env_steps, int) or total_env_steps <= old:
            raise SweepError(
                f"--total-env-steps: got {total_env_steps!r}, allowed: more than the {old} env steps "
                f"{str(self.path)!r} was made with"
            )
        if self.spec.eval_every is None:
            raise SweepError(
                f"--total-env-steps: {str(self.path)!r} evaluates about 40 times per run (eval_every: null), "
                "an interval that depends on the budget; allowed: a run made with --eval-every"
            )
        if not has_checkpoint(self.path):
            raise SweepError(
                f"--total-env-steps: {str(self.path)!r} holds no checkpoint; allowed: a run with checkpoints"
            )
        extended = dataclasses.replace(self.spec, total_env_steps=total_env_steps)  # validates the budget
        from importjax.sweeps.sweep import Sweep

        Sweep.create(extended)  # and that its plan fits in memory; nothing compiles
        history = [*self.config.get("extended_from", []), old]
        return {**self.config, **extended.to_json(), "extended_from": history}


def _is_name(name: Any) -> bool:
    """Whether `name` names a directory inside another one."""
    return isinstance(name, str) and name not in ("", ".", "..") and "/" not in name


# A reproduction's options that a config.json made before they existed lacks, at the value it ran with.
REPRODUCTION_ADDED = {"test_curve": False}


def _sweep_options(config: dict[str, Any]) -> dict[str, Any]:
    """A config without what it records of the run (where it ran, its budget history, its settings),
    an option it lacks at its default (a run made before the option existed resumes)."""
    defaults = SPEC_DEFAULTS if "env" in config else REPRODUCTION_ADDED
    absent = {k: v for k, v in defaults.items() if k not in config}
    return {k: v for k, v in {**absent, **config}.items() if k not in RECORD_KEYS}


def apply_extension(directory: Path, new_config: dict[str, Any]) -> None:
    """Move the results at the old budget to DIRECTORY/budget-OLD/ and write `new_config` (from
    `RunDirectory.extended`); the caller holds the directory's writer lock."""
    kept = directory / f"budget-{new_config['extended_from'][-1]}"
    moving = [
        p for p in directory.iterdir() if p.name not in KEPT_IN_PLACE and not p.name.startswith("budget-")
    ]
    if moving:
        kept.mkdir(exist_ok=True)
    for path in moving:
        path.rename(kept / path.name)
    write_json(directory / CONFIG_FILE, new_config)


def check_new(out: Path) -> Path:
    """Check `out` before anything runs: a new directory (in a group every process checks first)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(
            f"--out: {str(out)!r} is a file, allowed: a new directory (or an existing run with --resume)"
        )
    if out.exists():
        raise SweepError(f"--out: {str(out)!r} exists; allowed: a new directory, or add --resume")
    barrier(f"checked {out}")
    return out


def check_resumable(out: Path, config: dict[str, Any]) -> RunDirectory:
    """The run in `out` that `config` continues (`--resume`): made with the same options and group."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out: {str(out)!r} is a file, allowed: a run directory with --resume")
    if not (out / CONFIG_FILE).is_file():
        raise SweepError(f"--resume: {str(out)!r} holds no {CONFIG_FILE}; allowed: a run directory")
    run = RunDirectory.load(out)
    run.check_group()
    run.check_options(config)
    barrier(f"checked {out}")
    return run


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
        if not _holds_results(out):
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


def _holds_results(out: Path) -> bool:
    """Whether `out` or a run directory inside it (a reproduction's setting) holds a checkpoint or results."""
    return any(out.rglob(SUMMARY_FILE)) or any(has_checkpoint(p.parent) for p in out.rglob(CHECKPOINTS))
