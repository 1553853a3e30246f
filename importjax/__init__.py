"""importjax: IMPORT and its baselines, trained end to end in JAX on dynamic environments."""

from importjax.config import HParams, Shape
from importjax.methods import METHODS
from importjax.sweep import Sweep, SweepError, SweepResult, sweep

__all__ = ["METHODS", "HParams", "Shape", "Sweep", "SweepError", "SweepResult", "sweep"]
