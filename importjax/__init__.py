"""importjax: IMPORT and its baselines, trained end to end in JAX on dynamic environments."""

import os

import jax

# XLA's CPU client can wedge (every thread parked on a futex, forever) when several programs are in
# flight under asynchronous dispatch (jax-ml/jax#25861); we saw it on this project's init, benchmark
# and sweep programs on 2 cores. Dispatch synchronously unless IMPORTJAX_CPU_ASYNC_DISPATCH=1.
if os.environ.get("IMPORTJAX_CPU_ASYNC_DISPATCH") != "1":
    jax.config.update("jax_cpu_enable_async_dispatch", False)

from importjax.config import HParams, Shape  # noqa: E402
from importjax.methods import METHODS  # noqa: E402
from importjax.sweep import Sweep, SweepError, SweepResult, sweep  # noqa: E402

__all__ = ["METHODS", "HParams", "Shape", "Sweep", "SweepError", "SweepResult", "sweep"]
