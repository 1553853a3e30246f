"""Planning: each method's configurations (its keys of the grid, crossed) and its shape groups."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence

from importjax.systems.config import CRITIC_KEYS, OPTIONAL_KEYS, HParams, Shape, split_config
from importjax.systems.methods import METHODS, Method
from importjax.systems.problems import Problem


@dataclasses.dataclass(frozen=True)
class Config:
    """One configuration of a method."""

    shown: dict[str, float]  # the hyperparameters that concern the method (summary.json's best_config)
    values: dict[str, float]  # its value hyperparameters (HParams fields): a vmapped row
    shape: Shape  # its shape hyperparameters: a compiled program


@dataclasses.dataclass(frozen=True)
class Group:
    """The configurations of one method that share a Shape: one compiled program."""

    method: str
    shape: Shape
    config_indices: tuple[int, ...]  # into the method's configurations
    values: tuple[dict[str, float], ...]  # each configuration's value hyperparameters


@dataclasses.dataclass(frozen=True)
class MethodPlan:
    method: str
    configs: tuple[dict[str, float], ...]  # shown hyperparameters, by configuration index
    groups: tuple[Group, ...]


def method_configs(
    method: type[Method], problem: Problem, grid: Mapping[str, Sequence[float]]
) -> list[Config]:
    """The method's configurations: the grid's keys that matter to it (and to the algorithm: REINFORCE
    has no critic), crossed; defaults elsewhere."""
    defaults = {**dataclasses.asdict(HParams()), **dataclasses.asdict(problem.shape())}
    grid = {**{k: v for k, v in method.default_grid.items() if k not in grid}, **grid}
    keys = (*method.value_keys, *method.shape_keys)
    if not problem.use_critic:
        keys = tuple(k for k in keys if k not in CRITIC_KEYS)
    relevant = [k for k in keys if k in grid and k not in method.fixed_values]
    configs = []
    for combo in itertools.product(*(grid[k] for k in relevant)):
        full = {**defaults, **dict(zip(relevant, combo, strict=True)), **method.fixed_values}
        values, shape = split_config(full)
        shown = {k: full[k] for k in keys if k not in OPTIONAL_KEYS or k in grid}
        configs.append(Config(shown, values, shape))
    return configs


def plan_method(name: str, problem: Problem, grid: Mapping[str, Sequence[float]]) -> MethodPlan:
    """A method's configurations, grouped by Shape (first appearance order)."""
    configs = method_configs(METHODS[name], problem, grid)
    by_shape: dict[Shape, list[int]] = {}
    for i, config in enumerate(configs):
        by_shape.setdefault(config.shape, []).append(i)
    groups = tuple(
        Group(name, shape, tuple(indices), tuple(configs[i].values for i in indices))
        for shape, indices in by_shape.items()
    )
    return MethodPlan(name, tuple(c.shown for c in configs), groups)


def plan(
    problem: Problem,
    methods: Sequence[str],
    grid: Mapping[str, Sequence[float]],
    method_grids: Mapping[str, Mapping[str, Sequence[float]]] | None = None,
) -> dict[str, MethodPlan]:
    """Every method's plan, from its own grid in `method_grids` or else `grid`."""
    return {name: plan_method(name, problem, (method_grids or {}).get(name, grid)) for name in methods}
