"""Shared task machinery: splits, fixed evaluation pools and per-step task resampling.

A `TaskEnvironment` is a gymnax `Environment` whose task μ_t lives in the state. At every step the
family's dynamics read μ_t; afterwards, with probability `params.rho`, a new task is drawn from the
current split. A task change never ends the episode.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
from gymnax.environments import environment

SPLITS = ("train", "val", "test")
TRAIN, VAL, TEST = 0, 1, 2
POOL_SIZE = 100
# Evaluation pools are drawn from these fixed seeds; training draws come from the rollout keys.
POOL_SEEDS = {VAL: 1_000_003, TEST: 2_000_003}

TaskFields = dict[str, jax.Array]


class TaskOptionError(ValueError):
    """An environment option is unknown or out of range."""


def split_index(split: str | int) -> int:
    """Map a split name to the integer stored in params."""
    if isinstance(split, int) and split in (TRAIN, VAL, TEST):
        return split
    if split not in SPLITS:
        raise TaskOptionError(f"split: got {split!r}, allowed: {', '.join(SPLITS)}")
    return SPLITS.index(split)


def build_pool(draw: Callable[[jax.Array], Any], split: int, size: int = POOL_SIZE) -> Any:
    """A fixed pool of `size` raw task draws for `split` (a pytree with a leading pool axis)."""
    keys = jax.random.split(jax.random.PRNGKey(POOL_SEEDS[split]), size)
    return jax.tree.map(jnp.asarray, jax.vmap(draw)(keys))


def pick(key: jax.Array, pool: Any) -> Any:
    """One element of a pool, uniformly at random."""
    size = jax.tree.leaves(pool)[0].shape[0]
    index = jax.random.randint(key, (), 0, size)
    return jax.tree.map(lambda leaf: leaf[index], pool)


def select_by_split(split: jax.Array, train: Any, val: Any, test: Any) -> Any:
    """Choose the draw of the current split (all three are computed; the choice is a select)."""
    return jax.tree.map(
        lambda t, v, s: jnp.where(split == TRAIN, t, jnp.where(split == VAL, v, s)), train, val, test
    )


def draw_from_split(
    key: jax.Array, split: jax.Array, fresh: Callable[[jax.Array], Any], val_pool: Any, test_pool: Any
) -> Any:
    """A raw task draw: fresh from the sampler in `train`, from the fixed pool in `val` and `test`."""
    key_fresh, key_val, key_test = jax.random.split(key, 3)
    return select_by_split(split, fresh(key_fresh), pick(key_val, val_pool), pick(key_test, test_pool))


class TaskEnvironment(environment.Environment):
    """Base class of the families: per-step task resampling on top of family dynamics.

    Subclasses define `params_type` (a flax.struct dataclass with at least `rho`, `split` and
    `max_steps_in_episode`), `sample_task`, `initial_state`, `transition` and `get_obs`.
    Constructor keyword options that are fields of `params_type` set the default params.
    """

    gymnax_id: ClassVar[str]
    params_type: ClassVar[type]
    # Range checks for params fields: name -> (predicate, description of the allowed values).
    param_checks: ClassVar[Mapping[str, tuple[Callable[[Any], bool], str]]] = {}

    def __init__(self, **param_options: Any):
        super().__init__()
        self._default_params = make_params(self.params_type, self.param_checks, param_options)
        self.check_params(self._default_params)

    def check_params(self, params: Any) -> None:
        """Cross-field checks of the default params (raise `TaskOptionError`)."""

    @property
    def default_params(self) -> Any:
        return self._default_params

    # --- family hooks -------------------------------------------------------------------
    def sample_task(self, key: jax.Array, params: Any) -> TaskFields:
        """Fields of the state that describe a new task drawn from `params.split`."""
        raise NotImplementedError

    def initial_state(self, key: jax.Array, params: Any, task: TaskFields) -> Any:
        """The state at the start of an episode under `task`."""
        raise NotImplementedError

    def transition(self, key: jax.Array, state: Any, action: jax.Array, params: Any):
        """Family dynamics under `state.task`: returns (state, reward, terminated)."""
        raise NotImplementedError

    # --- shared mechanics ---------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.gymnax_id

    def task(self, state: Any) -> jax.Array:
        """The current task descriptor μ_t."""
        return state.task

    def reset_env(self, key: jax.Array, params: Any):
        key_task, key_init = jax.random.split(key)
        state = self.initial_state(key_init, params, self.sample_task(key_task, params))
        return self.get_obs(state, params), state

    def step_env(self, key: jax.Array, state: Any, action: jax.Array, params: Any):
        key_dynamics, key_change, key_task = jax.random.split(key, 3)
        state, reward, terminated = self.transition(key_dynamics, state, action, params)
        task_changed = jax.random.uniform(key_change) < params.rho
        new_task = self.sample_task(key_task, params)
        state = state.replace(
            **{name: jnp.where(task_changed, value, getattr(state, name)) for name, value in new_task.items()}
        )
        info = {"task_changed": task_changed}
        return self.get_obs(state, params), state, reward.astype(jnp.float32), terminated, info

    def is_terminated(self, state: Any, params: Any) -> jax.Array:
        raise NotImplementedError("terminated is returned by transition()")


def make_params(params_type: type, checks: Mapping, options: Mapping[str, Any]) -> Any:
    """Build params from keyword options, refusing unknown names and out-of-range values."""
    fields = {f.name for f in dataclasses.fields(params_type)}
    values = dict(options)
    for name, value in values.items():
        if name not in fields:
            raise TaskOptionError(f"unknown option {name!r}; allowed: {', '.join(sorted(fields))}")
        if name == "split":
            values[name] = split_index(value)
        elif name in checks:
            ok, allowed = checks[name]
            if not isinstance(value, int | float) or isinstance(value, bool) or not ok(value):
                raise TaskOptionError(f"{name}: got {value!r}, allowed: {allowed}")
    return params_type(**values)


def probability(value: float) -> bool:
    return 0.0 <= value <= 1.0


RHO_CHECK = {"rho": (probability, "a probability in [0, 1]")}
STEPS_CHECK = {"max_steps_in_episode": (lambda v: isinstance(v, int) and v >= 1, "an integer >= 1")}
