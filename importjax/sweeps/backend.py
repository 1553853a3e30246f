"""The execution policy per backend: every choice made for XLA's CPU backend, and only there."""

from __future__ import annotations

import dataclasses
import os
import select
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import jax

from importjax.errors import STALLED_EXIT, SweepError


@dataclasses.dataclass(frozen=True)
class ExecutionPolicy:
    """How a sweep's programs run on a backend (`for_backend`: the CPU's choices on the CPU only)."""

    # Initialise runs one at a time: on a 2-core CPU the vmapped init of 8 or more runs wedged XLA's
    # client (every thread in futex_wait, forever) about half the time; init is cheap either way.
    init_one_at_a_time: bool = False
    # Groups whose chunks run at the same time, one thread each: at the paper's 4 episodes per update
    # one group's program keeps about one CPU core busy. One in a process group: a program's
    # collectives (TS's Gamma sampler reduces over the sharded run axis inside a while_loop, one
    # cross-process collective per iteration) would otherwise be issued by two threads per process in
    # an order nothing makes the same on every process.
    concurrent_groups: int = 1
    # End a process whose programs stop making progress (every thread parked, 0 % CPU): XLA's CPU
    # runtime has been seen to wedge so (see `Watchdog`).
    watch_for_stalls: bool = False
    # How pixel encoders compute convolutions (`networks.modules.CONVOLUTIONS`): inside a scan the CPU
    # backend runs a convolution's gradient about 40x slower than as patches and a product.
    convolution: str = "xla"
    # XLA compile options of every program (`jax.jit(compiler_options=...)`), as (name, value) pairs.
    compiler_options: tuple[tuple[str, Any], ...] = ()

    @property
    def jit_compiler_options(self) -> dict[str, Any] | None:
        return dict(self.compiler_options) or None

    @classmethod
    def for_backend(cls, backend: str | None = None, processes: int | None = None) -> ExecutionPolicy:
        """The CPU workarounds and one group per core on the CPU backend (one group at a time in a group
        of `processes`, default `jax.process_count()`); XLA's defaults elsewhere."""
        if (backend or jax.default_backend()) == "cpu":
            cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
            alone = (processes or jax.process_count()) == 1
            return cls(
                init_one_at_a_time=True,
                concurrent_groups=(cores or 1) if alone else 1,
                watch_for_stalls=True,
                convolution="patches",
                # LLVM at O2 rather than XLA's default O3: compile takes a third less time and the
                # programs run as fast or faster (BENCHMARKS.md).
                compiler_options=(("xla_backend_optimization_level", 2),),
            )
        return cls()


def configure_cpu_runtime() -> None:
    """Dispatch synchronously on XLA's CPU client; call before the first computation (the CLI does).

    The CPU client can wedge (every thread parked on a futex, forever) when several programs are in
    flight under asynchronous dispatch (jax-ml/jax#25861), as seen on this project's programs on 2
    cores. The client reads the setting once, when it is made, so it is set before any backend starts;
    it concerns the CPU client only and leaves an accelerator's programs as they are.
    """
    jax.config.update("jax_cpu_enable_async_dispatch", False)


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


class Watchdog:
    """Stops a process whose computation has wedged (every thread parked, 0 % CPU, no progress).

    XLA's CPU runtime occasionally parks every thread forever; no Python exception can reach a
    wedged program, so after `stall_seconds` of (near) idle CPU the watchdog prints `message` and
    ends the process with `STALLED_EXIT`. Time the process spends stopped (SIGSTOP, a suspended
    machine) is not counted: such a gap shows as one long sampling interval and restarts the count.
    Nor is time blocked on output: a process writing to a full pipe (stdout or stderr read by nobody,
    or slower than it writes) idles too, and while either of them cannot take a write (`select`) the
    count restarts; the watchdog then waits for the reader rather than ending the process.
    """

    def __init__(self, stall_seconds: float, message: Callable[[], str], interval: float = 1.0):
        self.stall_seconds, self.message, self.interval = stall_seconds, message, interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="importjax-watchdog", daemon=True)

    def __enter__(self) -> Watchdog:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        idle = 0.0
        wall, cpu = time.monotonic(), time.process_time()
        while not self._stop.wait(self.interval):
            now_wall, now_cpu = time.monotonic(), time.process_time()
            elapsed = now_wall - wall
            if elapsed > 5 * self.interval + 1.0:  # the process was stopped, not wedged
                idle = 0.0
            elif now_cpu - cpu < 0.02 * elapsed and not output_blocked():
                idle += elapsed
            else:
                idle = 0.0
            wall, cpu = now_wall, now_cpu
            if idle >= self.stall_seconds:
                print(self.message(), file=sys.stderr, flush=True)
                os._exit(STALLED_EXIT)


def output_blocked(descriptors: tuple[int, ...] = (1, 2)) -> bool:
    """Whether a write to one of `descriptors` (stdout and stderr) would block now: a full pipe or a
    terminal that takes no more."""
    try:
        _, writable, _ = select.select([], list(descriptors), [], 0)
    except (OSError, ValueError):  # a descriptor that is closed
        return False
    return len(writable) < len(set(descriptors))
