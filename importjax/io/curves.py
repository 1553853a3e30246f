"""curves.npz: every run's evaluation records, per method (configurations, seeds, evaluations) arrays.

The file holds, for each method M (in `methods`, the sweep's order): `M.configs`, the configuration
labels (`config_label`, once each); `M.env_steps` (int32), `M.val_return` and `M.test_return`
(float32) and `M.valid` (bool), each of shape (C, S, E), where an evaluation that a run did not make
is not valid, except that `M.env_steps` has length 1 on the configuration or seed axis where every run
along it evaluated at the same steps (it broadcasts to (C, S, E)); `M.diagnostics.NAME` (float32, C ×
S × E) for each training diagnostic of the records (`train.EvalRecord.diagnostics`: the loss terms,
`loss`, `grad_norm`, `entropy`, `critic_loss`, `train_return`, `informed_train_return`,
`informed_val_return`, as the method has them; NaN where a run made no update); and `M.diverged` (C,
S). Where E is over `DIAGNOSTIC_EVALUATIONS`, the diagnostics keep every k-th evaluation, counted back
from the last, and `M.diagnostics_at` (int32) lists which: a plot needs no 10⁴ points a run. A
4·10⁷-step Table 1 run of five methods is 4.1 MB with every diagnostic, 1.1 MB thinned and 0.81 MB
with its steps stored once. A zip of deflated .npy files (numpy's npz), read by `np.load`.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from importjax.errors import RunDirectoryError
from importjax.io.files import npz_bytes, reason, write_atomic
from importjax.sweeps.results import MethodResult, config_label, parse_config_label

FILE = "curves.npz"
RECORDS = {"env_steps": np.int32, "val_return": np.float32, "test_return": np.float32, "valid": bool}
DIAGNOSTIC_EVALUATIONS = 1000  # the most evaluations a run's diagnostics keep; returns keep all


def packed(result: MethodResult) -> dict[str, np.ndarray]:
    """A method's records with each run's evaluations moved to the front, in their order, and E the
    most any run made: the same records give the same arrays, however the chunks that made them fell."""
    valid = np.asarray(result.valid, bool)
    order = np.argsort(~valid, axis=-1, kind="stable")  # valid evaluations first, in their order
    width = int(valid.sum(-1).max(initial=0))
    kept = np.take_along_axis(valid, order, -1)[..., :width]

    def front(array: np.ndarray, empty: float) -> np.ndarray:  # what a run did not evaluate: `empty`
        return np.where(kept, np.take_along_axis(np.asarray(array), order, -1)[..., :width], empty)

    arrays = {field: front(getattr(result, field), 0).astype(dtype) for field, dtype in RECORDS.items()}
    arrays["env_steps"] = shared(arrays["env_steps"])
    every = max(1, -(-width // DIAGNOSTIC_EVALUATIONS))  # k, the smallest that keeps at most the cap
    kept_at = np.arange(width - 1, -1, -every, dtype=np.int32)[::-1]  # counted back from the last
    if result.diagnostics and every > 1:
        arrays["diagnostics_at"] = kept_at
    for name, values in result.diagnostics.items():
        arrays[f"diagnostics.{name}"] = front(values, np.nan).astype(np.float32)[..., kept_at]
    return arrays


def shared(steps: np.ndarray) -> np.ndarray:
    """`steps` with the configuration and seed axes cut to length 1 where every entry along them agrees."""
    for axis in (0, 1):
        if steps.shape[axis] > 1 and (steps == steps.take([0], axis)).all():
            steps = steps.take([0], axis)
    return steps


def unthinned(values: np.ndarray, at: np.ndarray | None, width: int) -> np.ndarray:
    """A diagnostic's (C, S, E) values from the evaluations `at` that the file kept; NaN elsewhere."""
    if at is None:
        return values
    full = np.full((*values.shape[:-1], width), np.nan, values.dtype)
    full[..., at] = values
    return full


def curves_bytes(methods: dict[str, MethodResult]) -> bytes:
    """The curves.npz file of `methods`' records."""
    arrays: dict[str, np.ndarray] = {"methods": np.array(list(methods), dtype=str)}
    for name, result in methods.items():
        arrays[f"{name}.configs"] = np.array([config_label(c) for c in result.configs], dtype=str)
        for field, array in packed(result).items():
            arrays[f"{name}.{field}"] = array
        arrays[f"{name}.diverged"] = np.asarray(result.diverged, bool)
    return npz_bytes(arrays)


def write_curves(path: Path, methods: dict[str, MethodResult]) -> None:
    write_atomic(path, curves_bytes(methods))


def read_curves(path: Path) -> dict[str, MethodResult]:
    """Each method's records from a curves.npz (returns in float64, as a sweep holds them), or one line
    naming the file."""
    if not Path(path).is_file():
        raise RunDirectoryError(
            f"{path}: missing; allowed: a finished run's curves.npz beside its summary.json"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            methods = {}
            for name in data["methods"].tolist():
                configs = [parse_config_label(label) for label in data[f"{name}.configs"].tolist()]
                records = {f: data[f"{name}.{f}"].astype(float) for f in ("val_return", "test_return")}
                records["valid"] = data[f"{name}.valid"].astype(bool)
                steps = data[f"{name}.env_steps"].astype(float)
                records["env_steps"] = np.broadcast_to(steps, records["valid"].shape).copy()
                prefix, width = f"{name}.diagnostics.", records["valid"].shape[-1]
                at = data[f"{name}.diagnostics_at"] if f"{name}.diagnostics_at" in data.files else None
                diagnostics = {
                    key[len(prefix) :]: unthinned(data[key], at, width)
                    for key in data.files
                    if key.startswith(prefix)
                }
                diverged = data[f"{name}.diverged"].astype(bool)
                methods[name] = MethodResult(
                    name, configs, diverged=diverged, diagnostics=diagnostics, **records
                )
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as error:
        raise RunDirectoryError(
            f"{path}: unreadable ({reason(error)}); allowed: a curves.npz importjax wrote"
        ) from None
    return methods
