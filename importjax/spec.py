"""The sweep specification: what `importjax.sweep`, the CLI and a run directory's config.json describe."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from importjax.config import GRID_KEYS
from importjax.methods import METHODS
from importjax.problems import ALGORITHMS, Problem, make_problem


class SweepError(ValueError):
    """A sweep argument is invalid (raised before anything compiles)."""


def check_positive_int(field: str, value: Any) -> int:
    """`value` if it is an integer ≥ 1, else a one-line `SweepError` naming `field`."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SweepError(f"{field}: got {value!r}, allowed: an integer >= 1")
    return value


def check_grid(grid: Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, ...]]:
    """A grid of known keys, each a non-empty list of finite numbers."""
    checked = {}
    for key, values in dict(grid or {}).items():
        if key not in GRID_KEYS:
            raise SweepError(f"grid: unknown key {key!r}; allowed: {', '.join(GRID_KEYS)}")
        if not isinstance(values, list | tuple) or not values:
            raise SweepError(f"grid.{key}: got {values!r}, allowed: a non-empty list of numbers")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise SweepError(f"grid.{key}: got {v!r}, allowed: finite numbers")
        checked[key] = tuple(values)
    return checked


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """Everything a sweep's results depend on; validated on construction, equal iff the sweeps are."""

    env: str = "bandit"
    env_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    methods: tuple[str, ...] = ("import", "rnn")
    seeds: int = 3
    total_env_steps: int = 10**6
    grid: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)
    eval_every: int | None = None  # updates between evaluations; None: about 40 evaluations per run
    eval_episodes: int = 100  # validation and test episodes per evaluation
    evals_per_chunk: int = 5  # evaluation periods per compiled chunk
    algorithm: str | None = None  # "a2c" or "reinforce"; None: the family's (the paper's) choice

    def __post_init__(self):
        set_field = object.__setattr__  # frozen: normalise once, here
        set_field(self, "env_options", dict(self.env_options or {}))
        set_field(self, "methods", tuple(self.methods))
        set_field(self, "grid", check_grid(self.grid))
        if not self.methods:
            raise SweepError("methods: empty; allowed: " + ", ".join(METHODS))
        for name in self.methods:
            if name not in METHODS:
                raise SweepError(f"methods: unknown {name!r}; allowed: {', '.join(METHODS)}")
        for field in ("seeds", "total_env_steps", "eval_episodes", "evals_per_chunk"):
            check_positive_int(field, getattr(self, field))
        if self.eval_every is not None:
            check_positive_int("eval_every", self.eval_every)
        if self.algorithm is not None and self.algorithm not in ALGORITHMS:
            raise SweepError(f"algorithm: got {self.algorithm!r}, allowed: {', '.join(ALGORITHMS)}")
        self.problem()  # the env and its options
        for name in self.methods:
            families = METHODS[name].families
            if families is not None and self.env not in families:
                raise SweepError(f"methods: {name!r} runs on {', '.join(families)} only, not {self.env!r}")

    def problem(self) -> Problem:
        """The train-split problem (raises `TaskOptionError` for a bad env or option)."""
        return make_problem(self.env, self.env_options, self.algorithm)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (config.json); `from_json` reads it back to an equal spec."""
        document = dataclasses.asdict(self)
        document["methods"] = list(self.methods)
        document["grid"] = {k: list(v) for k, v in self.grid.items()}
        return document

    @classmethod
    def from_json(cls, document: Mapping[str, Any]) -> SweepSpec:
        """The spec of `to_json`'s dict; keys it does not know (e.g. `command`) are ignored and absent
        ones take their defaults (config files written before they existed)."""
        fields = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in document.items() if k in fields})
