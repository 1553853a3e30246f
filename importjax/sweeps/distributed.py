"""Sweeps over several processes with `jax.distributed`: the process group, gathers, barriers.

Every process runs the same program. The run axis of each group is sharded over the devices of all
processes (`execution.shard_runs`), so each process trains its share of the runs; what is read back
(evaluation records, progress) is gathered to every process, in the same order on each, and process 0
writes the run directory. Checkpoints are Orbax's multi-process ones: every process saves its shards.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import os
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from typing import Any

import jax
import numpy as np

RESUME_ADVICE = "the checkpoints are kept: rerun every process with --resume"
MAX_PROCESSES = 4096
ENVIRONMENT = {  # option: the variable it falls back to
    "coordinator_address": "JAX_COORDINATOR_ADDRESS",  # read by jax.distributed itself
    "num_processes": "JAX_NUM_PROCESSES",
    "process_id": "JAX_PROCESS_ID",
}


class ProcessGroupError(ValueError):
    """A process-group option (flag or environment variable) outside its domain. (Not a `DomainError`, nor
    in `importjax.errors`: this module loads before gymnax and the env families, which start JAX's
    backend on import.)"""


class PeerLostError(RuntimeError):
    """A collective failed: another process of the group has stopped (crashed, killed, wedged)."""


@dataclasses.dataclass(frozen=True)
class ProcessGroup:
    """How this process joins a `jax.distributed` group; None fields are left to jax's detection of the
    cluster (SLURM, Open MPI, ...)."""

    coordinator_address: str | None = None  # HOST:PORT of process 0
    num_processes: int | None = None
    process_id: int | None = None

    @classmethod
    def from_options(
        cls,
        coordinator_address: str | None = None,
        num_processes: int | None = None,
        process_id: int | None = None,
        distributed: bool = False,
        environ: Mapping[str, str] = os.environ,
    ) -> ProcessGroup | None:
        """The group the flags (else the JAX_* variables) describe, checked; None for a single process."""
        values: dict[str, Any] = {
            "coordinator_address": coordinator_address,
            "num_processes": num_processes,
            "process_id": process_id,
        }
        for option, variable in ENVIRONMENT.items():
            if values[option] is None and environ.get(variable):
                values[option] = _from_environment(option, variable, environ[variable])
        if not distributed and all(v is None for v in values.values()):
            return None
        group = cls(**values)
        group.check(complete=not distributed)
        return group

    def check(self, complete: bool = True) -> None:
        """Raise `ProcessGroupError` (one line naming the option) unless the options can form a group;
        `complete`: all three are given (else jax's cluster detection supplies those missing)."""
        if self.coordinator_address is not None:
            host, _, port = self.coordinator_address.rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ProcessGroupError(
                    f"--coordinator-address: got {self.coordinator_address!r}, allowed: HOST:PORT "
                    "(PORT in 1..65535) of process 0"
                )
        if self.num_processes is not None:
            _check_integer("--num-processes", self.num_processes, 1, MAX_PROCESSES)
        if self.process_id is not None:
            _check_integer("--process-id", self.process_id, 0, (self.num_processes or MAX_PROCESSES) - 1)
        given = [v is not None for v in dataclasses.astuple(self)]
        if complete and any(given) and not all(given):
            raise ProcessGroupError(
                "--coordinator-address, --num-processes, --process-id: got only some; allowed: all three, "
                "or --distributed under a cluster jax detects (SLURM, Open MPI)"
            )

    def join(self) -> None:
        """`jax.distributed.initialize` with these options; call before any JAX computation."""
        try:
            jax.distributed.initialize(self.coordinator_address, self.num_processes, self.process_id)
        except (RuntimeError, ValueError) as error:
            text = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise ProcessGroupError(
                f"--distributed: could not join the process group ({text}); allowed: the same "
                "--coordinator-address and --num-processes on every process, each its own --process-id"
            ) from None


def _integer(name: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ProcessGroupError(f"{name}: got {text!r}, allowed: an integer") from None


def _check_integer(name: str, value: Any, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ProcessGroupError(f"{name}: got {value!r}, allowed: an integer in [{low}, {high}]")


def _from_environment(option: str, variable: str, text: str) -> str | int:
    return text if option == "coordinator_address" else _integer(variable, text)


def multiprocess() -> bool:
    """Whether this process is one of several (`jax.distributed` was initialised with more than one)."""
    return jax.process_count() > 1


def primary() -> bool:
    """Whether this process writes the run directory (process 0, or the only one)."""
    return jax.process_index() == 0


# How the failures of a collective read when a process of the group has gone (gloo's sockets, the
# coordination service's barriers and heartbeats).
LOST_SIGNS = ("gloo", "barrier", "heartbeat", "coordination", "connection", "unavailable", "deadline")


@contextlib.contextmanager
def collective(what: str) -> Iterator[None]:
    """A block of collectives: in a group, a failure that reads as a stopped process (`LOST_SIGNS`)
    becomes `PeerLostError`; any other error passes through."""
    try:
        yield
    except PeerLostError:
        raise
    except Exception as error:
        text = str(error)
        if not multiprocess() or not any(sign in text.lower() for sign in LOST_SIGNS):
            raise
        reason = text.splitlines()[0] if text else type(error).__name__
        raise PeerLostError(
            f"process {jax.process_index()} of {jax.process_count()}: {what} failed ({reason}); another "
            f"process of the group has stopped; {RESUME_ADVICE}"
        ) from None


def to_host(tree: Any) -> Any:
    """`tree`'s arrays as numpy arrays on this process, gathered from every process where sharded."""
    from jax.experimental import multihost_utils

    def host(leaf: Any) -> np.ndarray:
        if isinstance(leaf, jax.Array) and not leaf.is_fully_addressable:
            return np.asarray(multihost_utils.process_allgather(leaf, tiled=True))
        return np.asarray(leaf)

    with collective("gathering results"):
        return jax.tree.map(host, tree)


def barrier(name: str) -> None:
    """Every process of a group waits here for all the others (nothing to do for one process)."""
    if multiprocess():
        from jax.experimental import multihost_utils

        with collective(f"waiting for the group at {name!r}"):
            multihost_utils.sync_global_devices(name)


def primary_value(value: int) -> int:
    """Process 0's `value` (an int64) on every process of a group (the value itself for one process).

    Sent as two int32 halves: with x64 off (jax's default) an int64 array is narrowed to int32."""
    if not multiprocess():
        return value
    from jax.experimental import multihost_utils

    halves = np.array([value >> 32, value & 0xFFFFFFFF], np.int64).astype(np.uint32).view(np.int32)
    with collective("agreeing on a value"):
        high, low = np.asarray(multihost_utils.broadcast_one_to_all(halves)).astype(np.int32).view(np.uint32)
    combined = int(high) << 32 | int(low)
    return combined - (1 << 64) if combined >= 1 << 63 else combined


def gather_ints(value: int) -> list[int]:
    """Every process's int32 `value`, by process index (`[value]` for one process)."""
    if not multiprocess():
        return [value]
    from jax.experimental import multihost_utils

    with collective("gathering a value"):
        return [int(v) for v in np.asarray(multihost_utils.process_allgather(np.int32(value))).ravel()]


def peer_seconds() -> float:
    """Seconds without a heartbeat after which a process of the group counts as stopped
    (IMPORTJAX_PEER_SECONDS, default 30)."""
    text = os.environ.get("IMPORTJAX_PEER_SECONDS", "30")
    try:
        seconds = float(text)
    except ValueError:
        seconds = -1.0
    if not 0 < seconds < float("inf"):
        raise ProcessGroupError(f"IMPORTJAX_PEER_SECONDS: got {text!r}, allowed: a number of seconds > 0")
    return seconds


class PeerWatch:
    """Ends this process with one line and `PEER_LOST_EXIT` when another process of its group stops.

    Every process publishes a heartbeat each `interval` in the group's key-value store (jax's
    coordination service) and reads the others'. jax's own heartbeats end a process only after 100 s,
    with a C++ stack trace, and Orbax's checkpoint barriers wait on them; a failed collective is caught
    too (`collective`), but only at the next one. A process that leaves the block normally says so,
    and is not waited for. Nothing to do outside a group.

    The heartbeat thread needs the GIL. XLA's compiles and programs release it (a compile longer than
    the timeout is no loss: `tests/test_distributed.py`); a call that holds it longer than the timeout
    stops this process's heartbeats, and the others then count it as stopped. A gap in this thread's
    own beats (its process stopped, or the GIL held) is not counted against the others: what they sent
    meanwhile could not be read.
    """

    generation = itertools.count()  # one key space per watched block, the same on every process

    def __init__(self, timeout: float, message: str, interval: float = 1.0):
        self.timeout, self.message, self.interval = timeout, message, interval
        self.active = multiprocess()
        self._stop = threading.Event()
        if self.active:
            from jax._src import distributed  # the group's client: jax has no public handle on it

            self.client = distributed.global_state.client
            self.me, self.count = jax.process_index(), jax.process_count()
            self.prefix = f"importjax/alive/{next(PeerWatch.generation)}"
            self._thread = threading.Thread(target=self._watch, name="importjax-peers", daemon=True)

    def __enter__(self) -> PeerWatch:
        if self.active:
            self._thread.start()
        return self

    def __exit__(self, error_type: type | None, *exc: object) -> None:
        if self.active:
            self._stop.set()
            self._thread.join()
            if error_type is None:
                with contextlib.suppress(Exception):
                    self.client.key_value_set(f"{self.prefix}/{self.me}", "done", allow_overwrite=True)

    def _watch(self) -> None:
        started = previous = time.monotonic()
        seen = {peer: ("", started) for peer in range(self.count) if peer != self.me}
        for beat in itertools.count():
            now = time.monotonic()
            if now - previous > self.interval + self.timeout / 2:  # this thread did not run: count anew
                seen = {peer: (value, now) for peer, (value, _) in seen.items()}
            previous = now
            try:
                self.client.key_value_set(f"{self.prefix}/{self.me}", str(beat), allow_overwrite=True)
                for peer, (value, since) in seen.items():
                    try:
                        latest = self.client.key_value_try_get(f"{self.prefix}/{peer}")
                    except Exception:  # noqa: BLE001 - not published yet
                        latest = value
                    if latest != value:
                        seen[peer] = (latest, time.monotonic())
                    elif latest != "done" and time.monotonic() - since > self.timeout:
                        self._lost(f"process {peer} sent no heartbeat for {self.timeout:.0f} s")
            except Exception as error:  # noqa: BLE001 - the coordination service (process 0) is gone
                self._lost(f"the group's coordinator is unreachable ({type(error).__name__})")
            if self._stop.wait(self.interval):
                return

    def _lost(self, reason: str) -> None:
        print(
            f"importjax: error: process {self.me} of {self.count}: {reason}; {self.message}",
            file=sys.stderr,
            flush=True,
        )
        from importjax.errors import PEER_LOST_EXIT  # loads the families: only once the group is joined

        leave(PEER_LOST_EXIT)


def leave(status: int) -> None:
    """End this process of a group now, skipping jax's shutdown barrier (which waits for every process,
    minutes if one is gone): its sockets close, so the others' next collective fails at once."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
