"""The library's errors and the exit codes of `importjax`: a leaf, imported by every layer above it.

The process group's own errors (`sweeps.distributed.ProcessGroupError`, `PeerLostError`) are not here:
they are raised before a process joins its group, and this module's `DomainError` comes from envs_jax,
whose import (gymnax's) starts JAX's backend, after which a process can no longer join.
"""

from __future__ import annotations

from envs_jax.domains import DomainError

USAGE_EXIT = 2  # refused input: one line, nothing written
STALLED_EXIT = 3  # the CPU watchdog stopped a wedged run (`sweeps.backend.Watchdog`)
PEER_LOST_EXIT = 4  # another process of the group stopped (`sweeps.distributed.PeerWatch`)
WRITE_FAILED_EXIT = 5  # a write failed or would not fit, a full disk most often (`WriteError`)
INTERRUPTED_EXIT = 130
TERMINATED_EXIT = 143  # SIGTERM


class SweepError(DomainError):
    """A sweep argument is invalid (raised before anything compiles)."""


class RunDirectoryError(SweepError):
    """A run directory is damaged, inconsistent with the sweep, or in use by another process."""


class RenderError(DomainError):
    """A rendering's request is outside what can be drawn or written."""


class WriteError(OSError):
    """A run file could not be written (the disk is full, the file system read-only, ...). Files written
    before it are intact. Not a `SweepError`: the run was not refused, it stopped. `background`: writes
    of the failed file may still be running in other threads (Orbax's, of a checkpoint)."""

    background = False
