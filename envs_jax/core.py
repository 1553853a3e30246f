"""Shared task machinery: splits, fixed evaluation pools and per-step task resampling.

A `TaskEnvironment` is a gymnax `Environment` whose task μ_t lives in the state. At every step the
family's dynamics read μ_t; afterwards, with probability `params.rho`, a new task is drawn from the
current split. A task change never ends the episode.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from functools import partial
from typing import Any, ClassVar, NamedTuple

import jax
import jax.extend.random
import jax.numpy as jnp
import numpy as np
from gymnax.environments import environment, spaces

from envs_jax.domains import PROBABILITY, Domain, DomainError, check_all, integer

SPLITS = ("train", "val", "test")
TRAIN, VAL, TEST = 0, 1, 2
POOL_SIZE = 100
# Evaluation pools are drawn from these fixed seeds; training draws come from the rollout keys.
POOL_SEEDS = {VAL: 1_000_003, TEST: 2_000_003}

TaskFields = dict[str, jax.Array]


class ObservationTable(NamedTuple):
    """Every observation an environment can emit, and a twin of it that emits row indices instead.

    `indexed_env` has the same dynamics, rewards and tasks; its observation at a state is the row of
    `observations` that the original emits there, so `observations[indexed obs] == obs`.
    """

    indexed_env: Any  # a TaskEnvironment
    observations: jax.Array  # (rows, *observation shape)


class TaskOptionError(DomainError):
    """An environment option is unknown or outside its declared domain."""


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


class TaskEnvironment(environment.Environment):
    """Base class of the families: per-step task resampling on top of family dynamics.

    Subclasses define `params_type` (a flax.struct dataclass with at least `rho`, `split` and
    `max_steps_in_episode`), `get_obs`, and three random hooks written from U[0, 1) numbers:
    `task_from_uniforms`, `initial_state_from_uniforms` and `transition_from_uniforms`, consuming
    `task_uniforms`, `init_uniforms` and `transition_uniforms` numbers. A step then draws all its
    randoms with one generator call. `option_domains` declares every keyword option (the constructor's
    and those that are fields of `params_type`, which set the default params) with its allowed values.
    A family with held-out tasks defines `pool_draw`; the constructor then builds `val_pool`,
    `test_pool` and `eval_pools` (see `stack_pools`) from it.

    A family whose μ enters only through the reward sets `reward_in_observation`: its state then has a
    `last_reward` field (0 in the state a reset returns), which every step sets to the step's reward,
    and its `get_obs` appends it with `with_previous_reward`.
    """

    gymnax_id: ClassVar[str]
    params_type: ClassVar[type]
    # Every keyword option of the family and its allowed values (besides `split`).
    option_domains: ClassVar[Mapping[str, Domain]] = {}
    task_uniforms: int
    init_uniforms: int
    transition_uniforms: int
    # One raw val/test pool element from a key; None for families without pools.
    pool_draw: Callable[[jax.Array], Any] | None = None
    # μ enters only through the reward: r_{t-1} is observed (a history of (a, s) alone cannot tell
    # tasks apart). A property of the family, not an option: see halfcheetah_vel's docstring.
    reward_in_observation: ClassVar[bool] = False

    def __init__(self, **param_options: Any):
        super().__init__()
        self._default_params = make_params(self.params_type, self.option_domains, param_options)
        self.check_params(self._default_params)
        if self.pool_draw is not None:
            self.val_pool = build_pool(self.pool_draw, VAL)
            self.test_pool = build_pool(self.pool_draw, TEST)
            self.eval_pools = stack_pools(self.val_pool, self.test_pool)

    def check_params(self, params: Any) -> None:
        """Cross-field checks of the default params (raise `TaskOptionError`)."""

    @classmethod
    def check_options(cls, options: Mapping[str, Any]) -> dict[str, Any]:
        """`options` checked against `option_domains` (and normalised), before anything is built."""
        split = {"split": options["split"]} if "split" in options else {}
        rest = {k: v for k, v in options.items() if k != "split"}
        return {**check_all(rest, cls.option_domains, "env option", TaskOptionError), **split}

    def checked_option(self, name: str, value: Any) -> Any:
        """A constructor option checked against its declared domain."""
        return self.option_domains[name].check(name, value, TaskOptionError)

    @property
    def default_params(self) -> Any:
        return self._default_params

    # --- family hooks -------------------------------------------------------------------
    def task_from_uniforms(self, uniforms: jax.Array, params: Any) -> TaskFields:
        """Fields of the state describing a new task of `params.split`."""
        raise NotImplementedError

    def initial_state_from_uniforms(self, uniforms: jax.Array, params: Any, task: TaskFields) -> Any:
        """The state at the start of an episode under `task`."""
        raise NotImplementedError

    def transition_from_uniforms(self, uniforms: jax.Array, state: Any, action: jax.Array, params: Any):
        """Family dynamics under the current task: returns (state, reward, terminated)."""
        raise NotImplementedError

    def observation_table(self) -> ObservationTable | None:
        """All the family's observations, where they are few and costly to encode (images); else None."""
        return None

    # --- shared mechanics ---------------------------------------------------------------
    def with_previous_reward(self, obs: jax.Array, state: Any) -> jax.Array:
        """`obs` followed by r_{t-1} (`state.last_reward`) where the family observes its reward."""
        if not self.reward_in_observation:
            return obs
        return jnp.concatenate([obs, jnp.reshape(state.last_reward, (1,)).astype(obs.dtype)])

    @property
    def name(self) -> str:
        return self.gymnax_id

    def task(self, state: Any) -> jax.Array:
        """The current task descriptor μ_t."""
        return state.task

    def reset_env(self, key: jax.Array, params: Any):
        drawn = draw_uniforms(key, self.task_uniforms + self.init_uniforms)
        task = self.task_from_uniforms(drawn[: self.task_uniforms], params)
        state = self.initial_state_from_uniforms(drawn[self.task_uniforms :], params, task)
        return self.get_obs(state, params), state

    def step_env(self, key: jax.Array, state: Any, action: jax.Array, params: Any):
        """Dynamics under μ_t, then a task change with probability rho; the episode goes on either way."""
        return self.step_from_uniforms(self.step_randoms(key), state, action, params)

    def step_randoms(self, key: jax.Array) -> jax.Array:
        """The U[0, 1) numbers `step_env` draws from `key`: a rollout may draw every step's at once."""
        return draw_uniforms(key, self._step_uniforms)

    def step_from_uniforms(self, uniforms: jax.Array, state: Any, action: jax.Array, params: Any):
        """`step_env` given its randoms (`step_randoms(key)`)."""
        return self._step(uniforms, state, action, params)[0]

    @property
    def _step_uniforms(self) -> int:
        return self.transition_uniforms + 1 + self.task_uniforms + self.init_uniforms

    def _step(self, uniforms: jax.Array, state: Any, action: jax.Array, params: Any):
        dynamics, change, task_uniforms, init = jnp.split(
            uniforms, np.cumsum([self.transition_uniforms, 1, self.task_uniforms])
        )
        state, reward, terminated = self.transition_from_uniforms(dynamics, state, action, params)
        if self.reward_in_observation:
            state = state.replace(last_reward=reward.astype(jnp.float32))
        new_task = self.task_from_uniforms(task_uniforms, params)
        task_changed = change[0] < params.rho
        state = state.replace(
            **{name: jnp.where(task_changed, value, getattr(state, name)) for name, value in new_task.items()}
        )
        info = {"task_changed": task_changed}
        out = (self.get_obs(state, params), state, reward.astype(jnp.float32), terminated, info)
        return out, new_task, init

    @partial(jax.jit, static_argnames=("self",))
    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any = None):
        """gymnax's auto-resetting step: (obs, state, reward, terminated, truncated, info).

        One generator call per step; the resampled task and the reset's task share their uniforms,
        which is sound because exactly one of them is kept (the reset's when the episode ends, where
        `info["task_changed"]` is False: the new episode's task comes from the reset).
        """
        if params is None:
            params = self.default_params
        (obs_st, state_st, reward, terminated, info), new_task, init = self._step(
            draw_uniforms(key, self._step_uniforms), state, action, params
        )
        truncated = self.is_truncated(state_st, params)
        done = jnp.logical_or(terminated, truncated)
        state_re = self.initial_state_from_uniforms(init, params, new_task)
        obs_re = self.get_obs(state_re, params)
        state = jax.tree.map(lambda r, s: jnp.where(done, r, s), state_re, state_st)
        obs = jax.tree.map(lambda r, s: jnp.where(done, r, s), obs_re, obs_st)
        info = {
            **info,
            "task_changed": info["task_changed"] & ~done,
            "terminated": terminated,
            "truncated": truncated,
            "final_observation": obs_st,
        }
        return obs, state, reward, terminated, truncated, info

    def is_terminated(self, state: Any, params: Any) -> jax.Array:
        raise NotImplementedError("terminated is returned by transition_from_uniforms()")


class BoxTaskEnvironment(TaskEnvironment):
    """A family whose task μ is a vector in [-1, 1]^task_dim: uniform in train, from the pools otherwise."""

    task_dim: ClassVar[int]
    # The μ of the reference physics (gymnasium's): where `task_scale` = 0 holds every task.
    default_task: ClassVar[tuple[float, ...] | None] = None  # None: μ = 0

    def scaled_task(self, task: jax.Array, params: Any) -> jax.Array:
        """μ = task_scale · draw + (1 − task_scale) · default_task (exactly the draw at task_scale = 1)."""
        default = jnp.asarray(self.default_task or (0.0,) * self.task_dim, jnp.float32)
        return params.task_scale * task + (1.0 - params.task_scale) * default

    @property
    def task_uniforms(self) -> int:
        return self.task_dim

    def pool_draw(self, key: jax.Array) -> jax.Array:
        return jax.random.uniform(key, (self.task_dim,), minval=-1.0, maxval=1.0)

    def task_from_uniforms(self, uniforms: jax.Array, params: Any) -> TaskFields:
        fresh = 2.0 * uniforms - 1.0
        task = task_from_split(uniforms[0], params.split, fresh, self.eval_pools)
        return {"task": self.scaled_task(task, params)}

    def task_space(self, params: Any = None) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (self.task_dim,), jnp.float32)


def draw_uniforms(key: jax.Array, count: int) -> jax.Array:
    """`count` independent U[0, 1) float32 numbers from one Threefry-2x32 call.

    With jax's default (partitionable) threefry, `jax.random.uniform` spends one hash block per number;
    hashing the counters 0..count-1 with `jax.extend.random.threefry_2x32` yields two per block, which
    is what the per-step draws of the environments are bound by. Non-threefry keys use jax.random.
    """
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    if count == 0 or (typed and "threefry" not in str(jax.random.key_impl(key))):
        return jax.random.uniform(key, (count,))
    data = jax.random.key_data(key) if typed else key
    bits = jax.extend.random.threefry_2x32(data.astype(jnp.uint32), jnp.arange(count, dtype=jnp.uint32))
    # The 23 high bits fill the mantissa of a float in [1, 2), as jax.random.uniform does.
    return jax.lax.bitcast_convert_type((bits >> 9) | jnp.uint32(0x3F800000), jnp.float32) - 1.0


def stack_pools(val_pool: Any, test_pool: Any) -> Any:
    """The val and test pools stacked along the pool axis (val first), for one gather per draw."""
    return jax.tree.map(lambda v, t: jnp.concatenate([v, t]), val_pool, test_pool)


def inverted(component: jax.Array, task_scale: jax.Array) -> jax.Array:
    """Whether a sign-flipping task component inverts the control, continuous in `task_scale` = s.

    μ_i = s · d with d ~ U[-1, 1] inverts when d > 1 − s, i.e. μ_i > s · (1 − s): with probability s / 2,
    exactly μ_i > 0 at s = 1 and never at s = 0 (gymnasium's physics).
    """
    return component > task_scale * (1.0 - task_scale)


def uniform_index(uniform: jax.Array, size: int) -> jax.Array:
    """A uniform integer in [0, size) from one U[0, 1) number."""
    return jnp.minimum(jnp.floor(uniform * size).astype(jnp.int32), size - 1)


def pick_from_pools(uniform: jax.Array, split: jax.Array, pools: Any) -> Any:
    """A uniform element of the val pool (split val) or of the test pool (otherwise) of `stack_pools`."""
    size = jax.tree.leaves(pools)[0].shape[0] // 2
    index = uniform_index(uniform, size) + jnp.where(split == TEST, size, 0)
    return jax.tree.map(lambda leaf: leaf[index], pools)


def task_from_split(uniform: jax.Array, split: jax.Array, fresh: Any, pools: Any) -> Any:
    """`fresh` in train, else a pool element chosen by `uniform` (it may be one of fresh's uniforms:
    only one of the two is ever kept)."""
    picked = pick_from_pools(uniform, split, pools)
    return jax.tree.map(lambda f, p: jnp.where(split == TRAIN, f, p), fresh, picked)


def make_params(params_type: type, domains: Mapping[str, Domain], options: Mapping[str, Any]) -> Any:
    """Build params from keyword options, refusing unknown names and values outside their domains."""
    fields = {f.name for f in dataclasses.fields(params_type)}
    values = dict(options)
    for name, value in values.items():
        if name == "split":
            values[name] = split_index(value)
        elif name not in fields or name not in domains:
            allowed = ", ".join(sorted(n for n in fields if n in domains))
            raise TaskOptionError(f"env option: unknown {name!r}; allowed: {allowed}, split")
        else:
            values[name] = domains[name].check(name, value, TaskOptionError)
    return params_type(**values)


RHO = {"rho": PROBABILITY}
# μ = task_scale · (a draw in [-1, 1]^D) + (1 − task_scale) · the family's default task: 0 holds every task at
# gymnasium's physics.
TASK_SCALE = {"task_scale": PROBABILITY}
MAX_STEPS = {"max_steps_in_episode": integer(1, 100_000)}
