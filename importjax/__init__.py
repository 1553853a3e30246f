"""importjax: IMPORT and its baselines, trained end to end in JAX on dynamic environments.

Importing it changes no jax setting (the CLI applies `sweeps.backend.configure_cpu_runtime`) and starts
no JAX backend: the names below load on first use, so a process can still join a `jax.distributed`
group after `import importjax` (gymnax's import starts the backend).
"""

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("importjax")
except PackageNotFoundError:  # a source tree that was not installed
    __version__ = "0+unknown"

_EXPORTS = {
    "HParams": "importjax.systems.config",
    "Shape": "importjax.systems.config",
    "METHODS": "importjax.systems.methods",
    "SweepError": "importjax.errors",
    "SweepSpec": "importjax.sweeps.spec",
    "Sweep": "importjax.sweeps.sweep",
    "SweepResult": "importjax.sweeps.results",
    "sweep": "importjax.io.runner",
    "confirm": "importjax.io.confirmation",
    "RunOptions": "importjax.io.runner",
    "RunDirectory": "importjax.io.directory",
    "load": "importjax.io.trained",
    "TrainedPolicy": "importjax.io.trained",
}
__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'importjax' has no attribute {name!r}")
