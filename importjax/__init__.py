"""importjax: IMPORT and its baselines, trained end to end in JAX on dynamic environments.

Importing it changes no jax setting; the CLI applies `execution.configure_cpu_runtime`.
"""

from importjax.config import HParams, Shape
from importjax.methods import METHODS
from importjax.spec import SweepError, SweepSpec
from importjax.sweep import Sweep, SweepResult, sweep

__all__ = ["METHODS", "HParams", "Shape", "Sweep", "SweepError", "SweepResult", "SweepSpec", "sweep"]
