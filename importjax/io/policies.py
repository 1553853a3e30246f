"""policies.npz: each method's selected configuration at its best validation, per seed, so a finished run's
policies load without its checkpoints (a committed result carries none).

One float32 array per (method, seed, parameter), named `METHOD/SEED/PATH` with PATH the parameter's
path in the method's parameter tree; `importjax.load(DIR).policy(method, seed)` reads it back into
that tree, whose structure the method's `init` gives.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import numpy as np

from importjax.errors import RunDirectoryError
from importjax.io.files import npz_bytes, write_atomic
from importjax.sweeps.results import SweepResult

FILE = "policies.npz"


def _name(path: tuple) -> str:
    return "/".join(str(getattr(k, "key", getattr(k, "idx", k))) for k in path)


def selected_params(result: SweepResult) -> dict[str, np.ndarray]:
    """Every method's selected configuration's best parameters by seed, as named float32 arrays."""
    arrays = {}
    for name, method_result in result.methods.items():
        best = method_result.selection().best_config
        if best < 0:
            continue
        run = next(r for r in result.sweep.runs[name] if best in r.group.config_indices)
        first = run.group.config_indices.index(best) * run.num_seeds
        leaves = jax.tree_util.tree_flatten_with_path(run.state.best_params)[0]
        for seed in range(run.num_seeds):
            for path, leaf in leaves:
                arrays[f"{name}/{seed}/{_name(path)}"] = np.asarray(leaf[first + seed], np.float32)
    return arrays


def write_policies(path: Path, result: SweepResult) -> None:
    """policies.npz of `result` (a sweep's, its live `Sweep` in `result.sweep`)."""
    write_atomic(path, npz_bytes(selected_params(result)))


def read_params(path: Path, method: str, seed: int, like: Any) -> Any:
    """(method, seed)'s parameters from `path`, in the tree of `like` (its structure and dtypes)."""
    try:
        with np.load(path) as file:
            leaves = [
                np.asarray(file[f"{method}/{seed}/{_name(p)}"], leaf.dtype)
                for p, leaf in jax.tree_util.tree_flatten_with_path(like)[0]
            ]
    except (OSError, ValueError, KeyError) as error:
        raise RunDirectoryError(
            f"{path}: unreadable for {method} seed {seed} ({type(error).__name__}); allowed: the "
            f"{FILE} the run wrote"
        ) from None
    return jax.tree.unflatten(jax.tree.structure(like), leaves)
