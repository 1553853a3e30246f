"""The episodes a drawing shows: N episodes of T steps of a trained policy, every state kept."""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np


class TrainedPolicy(Protocol):
    """A pure, jittable policy for one environment at a time (vmapped over episodes here)."""

    def initial_carry(self) -> Any: ...

    def first_action(self) -> jax.Array: ...

    def act(
        self, key: jax.Array, carry: Any, obs: jax.Array, prev_action: jax.Array, prev_reward: jax.Array
    ) -> tuple[jax.Array, Any]: ...


class Episodes(NamedTuple):
    """Step t of episode n at [n, t]: the state s_t and what happened from it.

    After a termination the last state is held and `alive` is False (reward 0): every episode has
    exactly T steps, so a drawing has T frames per episode.
    """

    states: Any  # the env's state pytree, leaves (N, T, ...)
    observations: jax.Array  # (N, T, *obs shape): o_t, what the policy saw
    tasks: jax.Array  # (N, T, task dim): μ_t, the task the step from s_t runs under
    actions: jax.Array  # (N, T, *action shape): a_t
    rewards: jax.Array  # (N, T): r_t, the reward a_t earned (0 once the episode is over)
    alive: jax.Array  # (N, T) bool: the episode was running at s_t

    @property
    def task_changed(self) -> np.ndarray:
        """(N, T) bool: μ_t differs from μ_{t-1} (never at an episode's first step)."""
        tasks = np.asarray(self.tasks).reshape(*self.tasks.shape[:2], -1)
        changed = np.zeros(tasks.shape[:2], bool)
        changed[:, 1:] = np.any(tasks[:, 1:] != tasks[:, :-1], -1)
        return changed

    def episode(self, n: int) -> Episodes:
        """Episode n alone, leaves (T, ...)."""
        return jax.tree.map(lambda leaf: leaf[n], self)


def collect(
    env: Any, env_params: Any, policy: TrainedPolicy, key: jax.Array, episodes: int, steps: int
) -> Episodes:
    """`episodes` independent episodes of `steps` steps from resets, the policy's memory fresh in each."""

    def one_episode(key):
        reset_key, step_key = jax.random.split(key)
        obs, state = env.reset_env(reset_key, env_params)

        def step(carry, key):
            state, obs, memory, prev_action, prev_reward, alive = carry
            act_key, env_key = jax.random.split(key)
            # Only the informed oracle reads the true task (`reads_task`); every other policy must not.
            task = {"task": env.task(state)} if getattr(policy, "reads_task", False) else {}
            action, memory = policy.act(act_key, memory, obs, prev_action, prev_reward=prev_reward, **task)
            # A copy of s_t's containers: brax's step updates its input state's metrics dict in place.
            recorded = jax.tree.map(lambda leaf: leaf, state)
            next_obs, next_state, reward, done, _ = env.step_env(env_key, state, action, env_params)
            record = (recorded, obs, env.task(state), action, jnp.where(alive, reward, 0.0), alive)
            # An ended episode holds its last state: its frames repeat it, marked as over.
            keep = lambda new, old: jnp.where(alive, new, old)  # noqa: E731
            carry = (
                jax.tree.map(keep, next_state, state),
                keep(next_obs, obs),
                memory,
                action,
                jnp.where(alive, reward, 0.0),
                alive & ~done,
            )
            return carry, record

        first = (policy.first_action(), jnp.zeros((), jnp.float32))
        start = (state, obs, policy.initial_carry(), *first, jnp.asarray(True))
        _, record = jax.lax.scan(step, start, jax.random.split(step_key, steps))
        return Episodes(*record)

    return jax.jit(jax.vmap(one_episode))(jax.random.split(key, episodes))
