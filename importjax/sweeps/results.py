"""Results in memory: every run's evaluation records by method, and summary.json's document of them."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from importjax.sweeps.selection import Selection, select

SCHEMA_VERSION = 1


@dataclasses.dataclass
class MethodResult:
    """Every (config, seed) run of one method: evaluation records as (C, S, E) arrays."""

    method: str
    configs: list[dict[str, Any]]
    env_steps: np.ndarray
    val_return: np.ndarray
    test_return: np.ndarray
    valid: np.ndarray
    diverged: np.ndarray  # (C, S)
    # (C, S, E) per diagnostic (`train.EvalRecord.diagnostics`); NaN where a run made no update.
    diagnostics: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def selection(self) -> Selection:
        return select(self.val_return, self.test_return, self.valid, self.diverged)


@dataclasses.dataclass
class SweepResult:
    env: dict[str, Any]
    total_env_steps: int
    num_seeds: int
    methods: dict[str, MethodResult]
    sweep: Any = dataclasses.field(default=None, repr=False)  # the trained `Sweep`, for analysis

    def summary(self) -> dict[str, Any]:
        """The `summary.json` document: per method, the selection of the paper's appendix C."""
        methods = {}
        for name, result in self.methods.items():
            sel = result.selection()
            best = sel.best_config
            test = sel.test_at_best_val[best] if best >= 0 else np.full(self.num_seeds, np.nan)
            methods[name] = {
                "best_config": result.configs[best] if best >= 0 else None,
                "test_return_mean": _finite_or_none(np.mean(test)),
                "test_return_std": _finite_or_none(np.std(test)),
                "val_return_best_mean": _finite_or_none(sel.scores[best]) if best >= 0 else None,
                "diverged_configs": [c for c, d in zip(result.configs, sel.diverged, strict=True) if d],
            }
        return {
            "schema": SCHEMA_VERSION,
            "env": self.env,
            "total_env_steps": self.total_env_steps,
            "num_seeds": self.num_seeds,
            "methods": methods,
        }


def config_label(config: dict[str, Any]) -> str:
    """`key=value,...`, keys sorted; distinct configurations get distinct labels."""
    return ",".join(f"{k}={_label_value(v)}" for k, v in sorted(config.items()))


def _label_value(value: float) -> str:
    """`:g` where it reads back as the value (every label so far), else the exact shortest form."""
    short = f"{value:g}"
    if float(short) == value:
        return short
    return str(value) if isinstance(value, int) else repr(float(value))


def parse_config_label(label: str) -> dict[str, int | float]:
    """The configuration `config_label` wrote (its keys sorted, integral values as ints)."""
    config: dict[str, int | float] = {}
    for item in label.split(","):
        key, value = item.split("=")
        config[key] = int(value) if value.lstrip("-").isdigit() else float(value)
    return config


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def method_result(
    name: str,
    configs: tuple[dict[str, Any], ...],
    groups: list[tuple[tuple[int, ...], Any, np.ndarray]],
    seeds: int,
) -> MethodResult:
    """A method's records, (C, S, E), from its groups' (config indices, stacked records, diverged)."""
    num_evals = max(record.env_steps.shape[1] for _, record, _ in groups)
    shape = (len(configs), seeds, num_evals)
    arrays = {f: np.zeros(shape) for f in ("env_steps", "val_return", "test_return")}
    names = sorted({key for _, record, _ in groups for key in record.diagnostics})
    diagnostics = {key: np.full(shape, np.nan, np.float32) for key in names}
    valid = np.zeros(shape, bool)
    diverged = np.zeros((len(configs), seeds), bool)
    for config_indices, record, group_diverged in groups:
        e = record.env_steps.shape[1]
        for j, c in enumerate(config_indices):
            rows = slice(j * seeds, (j + 1) * seeds)
            for f in arrays:
                arrays[f][c, :, :e] = getattr(record, f)[rows]
            for key, values in record.diagnostics.items():
                diagnostics[key][c, :, :e] = values[rows]
            valid[c, :, :e] = record.valid[rows]
            diverged[c] = group_diverged[rows]
    return MethodResult(
        name, list(configs), valid=valid, diverged=diverged, diagnostics=diagnostics, **arrays
    )
