"""importjax: IMPORT and its baselines, trained end to end in JAX on dynamic environments.

Importing it changes no jax setting (the CLI applies `execution.configure_cpu_runtime`) and starts no
JAX backend: the names below load on first use, so a process can still join a `jax.distributed` group
after `import importjax` (gymnax's import starts the backend).
"""

import importlib
from typing import Any

_EXPORTS = {
    "HParams": "importjax.config",
    "Shape": "importjax.config",
    "METHODS": "importjax.methods",
    "SweepError": "importjax.spec",
    "SweepSpec": "importjax.spec",
    "Sweep": "importjax.sweeps",
    "SweepResult": "importjax.sweeps",
    "sweep": "importjax.sweeps",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'importjax' has no attribute {name!r}")
