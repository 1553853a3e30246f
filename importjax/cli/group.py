"""The process-group flags, read before anything else so that a process joins its group before JAX's
backend starts (this module imports no env family: gymnax's import starts the backend)."""

from __future__ import annotations

import dataclasses
import io
import os
import re
import sys
from collections.abc import Mapping
from typing import Annotated

import tyro

from importjax.sweeps.distributed import ProcessGroup, ProcessGroupError

GROUP_COMMANDS = ("sweep", "reproduce", "resume")  # the commands that run, alone or in a group


@dataclasses.dataclass(frozen=True)
class GroupFlags:
    """Several processes (one per host, or several on one host) as one `jax.distributed` group: every
    process runs the same command, the runs are spread over all their devices, process 0 writes --out
    (a directory every process can reach)."""

    distributed: bool = False
    """join a process group: the options below (or their variables), else the group jax detects (SLURM,
    Open MPI)"""
    coordinator_address: str | None = None
    """HOST:PORT of process 0 (default: $JAX_COORDINATOR_ADDRESS)"""
    num_processes: int | None = None
    """processes in the group, 1..4096 (default: $JAX_NUM_PROCESSES)"""
    process_id: int | None = None
    """this process, 0..N-1 (default: $JAX_PROCESS_ID)"""

    def group(self, environ: Mapping[str, str] = os.environ) -> ProcessGroup | None:
        """The group these flags (or the JAX_* variables) describe, checked; None for one process."""
        return ProcessGroup.from_options(
            self.coordinator_address, self.num_processes, self.process_id, self.distributed, environ
        )

    def join(self) -> None:
        """Join the group these flags describe, if any, unless this process is in one already."""
        import jax

        if jax.distributed.is_initialized():
            return
        group = self.group()
        if group is not None:
            group.join()


def group_from_argv(argv: list[str], environ: Mapping[str, str] = os.environ) -> ProcessGroup | None:
    """The process group a command line asks for, read by the same parser before the rest of the line
    (joining must come before anything starts JAX's backend); `--help` joins nothing."""
    if not argv or argv[0] not in GROUP_COMMANDS or {"-h", "--help"} & set(argv):
        return None
    stderr, sys.stderr = sys.stderr, io.StringIO()
    try:
        flags, _ = tyro.cli(GroupFlags, args=argv[1:], return_unknown_args=True, add_help=False)
    except SystemExit:
        text = " ".join(sys.stderr.getvalue().split())
        flag = re.search(r"Error parsing (--[\w-]+)", text)
        value = re.search(r"from \['([^']*)'\]", text)
        name = flag.group(1) if flag else "--num-processes, --process-id"
        raise ProcessGroupError(
            f"{name}: got {value.group(1) if value else 'no value'!r}, allowed: an integer"
        ) from None
    finally:
        sys.stderr = stderr
    return flags.group(environ)


Group = Annotated[GroupFlags, tyro.conf.OmitArgPrefixes]
