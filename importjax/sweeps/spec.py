"""The sweep specification: what `importjax.sweep`, the CLI and a run directory's config.json describe."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from envs_jax.core import TaskOptionError
from envs_jax.domains import integer
from importjax.errors import SweepError
from importjax.sweeps.plan import method_configs
from importjax.systems.config import GRID_DOMAINS, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import ALGORITHMS, Problem, make_problem

# The allowed values of the spec's integer fields (bounds that keep one plan on one machine's scale).
FIELD_DOMAINS = {
    "seeds": integer(1, 1000),
    "first_seed": integer(0, 2**31 - 1001),  # PRNGKey takes int32 seeds
    "total_env_steps": integer(1, 2_000_000_000),  # the train state counts env steps in int32
    "eval_every": integer(1, 10**7),
    "eval_episodes": integer(1, 100_000),
    "evals_per_chunk": integer(1, 10_000),
}


def check_positive_int(field: str, value: Any) -> int:
    """`value` if it is an integer ≥ 1, else a one-line `SweepError` naming `field`."""
    return integer(1).check(field, value, SweepError)


def check_grid(
    grid: Mapping[str, Sequence[float]] | None, field: str = "grid"
) -> dict[str, tuple[float, ...]]:
    """A grid of known keys, each a non-empty list of values inside the key's domain."""
    checked = {}
    for key, values in dict(grid or {}).items():
        if key not in GRID_DOMAINS:
            raise SweepError(f"{field}: unknown key {key!r}; allowed: {', '.join(GRID_DOMAINS)}")
        if not isinstance(values, list | tuple) or not values:
            raise SweepError(f"{field}.{key}: got {values!r}, allowed: a non-empty list of numbers")
        checked[key] = tuple(GRID_DOMAINS[key].check(f"{field}.{key}", v, SweepError) for v in values)
    return checked


def check_buffers(name: str, shape: Shape) -> None:
    """A method with an informed buffer needs at least one episode in each of its two buffers."""
    history, informed = shape.split_episodes()
    if min(history, informed) < 1:
        raise SweepError(
            f"grid.informed_fraction: {shape.informed_fraction} of episodes_per_update "
            f"{shape.episodes_per_update} leaves {name}'s {'informed' if informed < 1 else 'history'} buffer "
            "empty; allowed: values with round(informed_fraction * episodes_per_update) in [1, "
            "episodes_per_update - 1]"
        )


def reads(method: str) -> set[str]:
    """The grid keys `method` reads (its value and shape keys, less those it fixes). A critic key counts
    under REINFORCE too, where the plan drops it: the paper's one grid names them for every family,
    its REINFORCE mazes included."""
    cls = METHODS[method]
    return {*cls.value_keys, *cls.shape_keys} - set(cls.fixed_values)


def check_read(grid: Mapping[str, Any], methods: Sequence[str], field: str = "grid") -> None:
    """Refuse a grid key that none of `methods` reads, naming the methods that read it."""
    for key in grid:
        if not any(key in reads(name) for name in methods):
            readers = [name for name in METHODS if key in reads(name)]
            raise SweepError(
                f"{field}.{key}: read by none of the methods {', '.join(methods)}; allowed: a key one of "
                f"them reads ({key} is read by {', '.join(readers) or 'no method'})"
            )


def check_method_grids(method_grids: Any, methods: Sequence[str]) -> dict[str, dict[str, tuple[float, ...]]]:
    """Per-method grids: each of a method of the sweep, of keys that method reads."""
    if not isinstance(method_grids or {}, Mapping):
        raise SweepError(f"method_grids: got {method_grids!r}, allowed: a mapping of method names to grids")
    checked = {}
    for name, grid in dict(method_grids or {}).items():
        if name not in methods:
            raise SweepError(
                f"method_grids: {name!r} is not a method of the sweep; allowed: {', '.join(methods)}"
            )
        if not isinstance(grid, Mapping):
            raise SweepError(
                f"method_grids.{name}: got {grid!r}, allowed: a mapping of keys to lists of values"
            )
        checked[name] = check_grid(grid, f"method_grids.{name}")
        check_read(checked[name], [name], f"method_grids.{name}")
    return checked


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """Everything a sweep's results depend on; validated on construction, equal iff the sweeps are."""

    env: str = "bandit"
    env_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    methods: tuple[str, ...] = ("import", "rnn")
    seeds: int = 3
    total_env_steps: int = 300_000
    grid: Mapping[str, tuple[float, ...]] = dataclasses.field(default_factory=dict)
    eval_every: int | None = None  # updates between evaluations; None: about 40 evaluations per run
    eval_episodes: int = 100  # validation and test episodes per evaluation
    evals_per_chunk: int = 5  # evaluation periods per compiled chunk
    algorithm: str | None = None  # "a2c" or "reinforce"; None: the family's (the paper's) choice
    # The test return at every evaluation (curves.png's test curve); otherwise only at each run's new
    # best validation, where the selection reads it (the same numbers there), NaN elsewhere.
    test_curve: bool = False
    # Run i of every configuration is keyed by PRNGKey(first_seed + i): seeds first_seed, ...,
    # first_seed + seeds - 1 (a confirmation's fresh seeds start past the selection's).
    first_seed: int = 0
    # Per method, a grid that replaces `grid` for it: e.g. a confirmation's selected configuration.
    method_grids: Mapping[str, Mapping[str, tuple[float, ...]]] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        set_field = object.__setattr__  # frozen: normalise once, here
        if not isinstance(self.env, str):
            raise SweepError(f"env: got {self.env!r}, allowed: a family name")
        options = self.env_options or {}
        if not isinstance(options, Mapping) or not all(isinstance(key, str) for key in options):
            raise SweepError(
                f"env_options: got {self.env_options!r}, allowed: a mapping of option names to values"
            )
        if not isinstance(self.grid or {}, Mapping):
            raise SweepError(f"grid: got {self.grid!r}, allowed: a mapping of keys to lists of values")
        if isinstance(self.methods, str) or not isinstance(self.methods, Sequence):
            raise SweepError(f"methods: got {self.methods!r}, allowed: a list of {', '.join(METHODS)}")
        set_field(self, "env_options", dict(self.env_options or {}))
        set_field(self, "methods", tuple(self.methods))
        set_field(self, "grid", check_grid(self.grid))
        set_field(self, "method_grids", check_method_grids(self.method_grids, self.methods))
        if not self.methods:
            raise SweepError("methods: empty; allowed: " + ", ".join(METHODS))
        for name in self.methods:
            if not isinstance(name, str) or name not in METHODS:
                raise SweepError(f"methods: unknown {name!r}; allowed: {', '.join(METHODS)}")
        for field, domain in FIELD_DOMAINS.items():
            if field != "eval_every" or self.eval_every is not None:
                set_field(self, field, domain.check(field, getattr(self, field), SweepError))
        if not isinstance(self.test_curve, bool):
            raise SweepError(f"test_curve: got {self.test_curve!r}, allowed: true or false")
        if self.algorithm is not None and self.algorithm not in ALGORITHMS:
            raise SweepError(f"algorithm: got {self.algorithm!r}, allowed: {', '.join(ALGORITHMS)}")
        check_read(self.grid, [m for m in self.methods if m not in self.method_grids] or self.methods[:1])
        try:  # the env and its options: envs_jax's refusal, as the sweep's
            problem = self.problem()
            set_field(self, "env_options", type(problem.env).check_options(self.env_options))
        except TaskOptionError as error:
            raise SweepError(str(error)) from None
        for name in self.methods:
            families = METHODS[name].families
            if families is not None and self.env not in families:
                raise SweepError(f"methods: {name!r} runs on {', '.join(families)} only, not {self.env!r}")
        if (
            any("init_log_std" in self.grid_of(m) for m in self.methods)
            and not problem.action_head.log_std_size
        ):
            raise SweepError(
                f"grid.init_log_std: {self.env}'s actions are discrete, its policy has no log-std; "
                "allowed: init_log_std only for a family with continuous (Box) actions"
            )
        for name in self.methods:
            if "informed_fraction" in METHODS[name].shape_keys:
                for config in method_configs(METHODS[name], problem, self.grid_of(name)):
                    check_buffers(name, config.shape)

    def grid_of(self, method: str) -> Mapping[str, tuple[float, ...]]:
        """The grid `method`'s configurations are crossed from: its own, or the sweep's."""
        return self.method_grids.get(method, self.grid)

    def problem(self) -> Problem:
        """The train-split problem (raises `TaskOptionError` for a bad env or option)."""
        return make_problem(self.env, self.env_options, self.algorithm)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (config.json); `from_json` reads it back to an equal spec."""
        document = dataclasses.asdict(self)
        document["methods"] = list(self.methods)
        document["grid"] = {k: list(v) for k, v in self.grid.items()}
        document["method_grids"] = {
            m: {k: list(v) for k, v in grid.items()} for m, grid in self.method_grids.items()
        }
        return document

    @classmethod
    def from_json(cls, document: Mapping[str, Any]) -> SweepSpec:
        """The spec of `to_json`'s dict; keys it does not know (e.g. `command`) are ignored and absent
        ones take their defaults (config files written before they existed)."""
        fields = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in document.items() if k in fields})


# Every field's default, declared once by the dataclass: `importjax.sweep` and `importjax sweep` share them.
SPEC_DEFAULTS: dict[str, Any] = {
    f.name: f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    for f in dataclasses.fields(SweepSpec)
}
