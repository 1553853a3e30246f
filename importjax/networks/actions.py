"""Action heads: what the policy head's outputs mean for an action space, chosen from the env's.

A head says how many outputs the policy network emits per step, the distribution they parameterise
(distrax), how to sample it, how the GRU reads a previous action, and what the env is given.
- `Categorical` (a `Discrete` space): the outputs are logits.
- `Gaussian` (a `Box` space): the outputs are the mean and the log-std of a diagonal Normal; the
  log-std is a learned state-independent parameter (the policy head's `log_std`, initialised at 0).
  The env is given the sample clipped to the box; the loss scores the unclipped sample, so the policy
  gradient stays that of the Normal (clipping belongs to the env, as in most PPO/A2C code).
"""

from __future__ import annotations

import dataclasses

import distrax
import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments import spaces


@dataclasses.dataclass(frozen=True)
class Categorical:
    """Discrete actions 0..num_actions−1; the policy's outputs are logits."""

    num_actions: int

    @property
    def mean_size(self) -> int:
        """The policy head's state-dependent outputs."""
        return self.num_actions

    @property
    def log_std_size(self) -> int:
        """The policy head's state-independent outputs (none)."""
        return 0

    @property
    def input_size(self) -> int:
        """Width of a previous action as the GRU reads it."""
        return self.num_actions

    def distribution(self, outputs: jax.Array) -> distrax.Distribution:
        return distrax.Categorical(logits=outputs)

    def noise(self, key: jax.Array, batch_shape: tuple[int, ...]) -> jax.Array:
        """The randoms of a batch of samples: one uniform per sample (distrax's Gumbel trick draws one
        per action, and at K = 10 arms that sampling alone was a quarter of a training step)."""
        return jax.random.uniform(key, (*batch_shape, 1))

    def sample_from_noise(self, noise: jax.Array, outputs: jax.Array) -> jax.Array:
        """Sample softmax(logits) by inverse CDF."""
        cdf = jnp.cumsum(jax.nn.softmax(outputs), -1)
        uniform = noise * cdf[..., -1:]
        return jnp.minimum(jnp.sum(cdf <= uniform, -1), outputs.shape[-1] - 1).astype(jnp.int32)

    def sample(self, key: jax.Array, outputs: jax.Array) -> jax.Array:
        return self.sample_from_noise(self.noise(key, outputs.shape[:-1]), outputs)

    def first_action(self, num_envs: int) -> jax.Array:
        """The 'previous action' at an episode's first step: −1, read as a zero one-hot."""
        return jnp.full((num_envs,), -1, jnp.int32)

    def as_input(self, action: jax.Array) -> jax.Array:
        return jax.nn.one_hot(action, self.num_actions)

    def env_action(self, action: jax.Array) -> jax.Array:
        return action


@dataclasses.dataclass(frozen=True)
class Gaussian:
    """Actions in a box [low, high]^d; the policy's outputs are a mean and a log-std per dimension."""

    action_dim: int
    low: tuple[float, ...]
    high: tuple[float, ...]

    @property
    def mean_size(self) -> int:
        return self.action_dim

    @property
    def log_std_size(self) -> int:
        return self.action_dim

    @property
    def input_size(self) -> int:
        return self.action_dim

    def distribution(self, outputs: jax.Array) -> distrax.Distribution:
        mean, log_std = jnp.split(outputs, 2, -1)
        return distrax.MultivariateNormalDiag(mean, jnp.exp(log_std))

    def noise(self, key: jax.Array, batch_shape: tuple[int, ...]) -> jax.Array:
        """The randoms of a batch of samples: a standard normal per dimension, as distrax draws them."""
        return jax.random.normal(key, (*batch_shape, self.action_dim))

    def sample_from_noise(self, noise: jax.Array, outputs: jax.Array) -> jax.Array:
        mean, log_std = jnp.split(outputs, 2, -1)
        return mean + jnp.exp(log_std) * noise

    def sample(self, key: jax.Array, outputs: jax.Array) -> jax.Array:
        """distrax's `distribution(outputs).sample(seed=key)`, bit for bit."""
        return self.sample_from_noise(self.noise(key, outputs.shape[:-1]), outputs)

    def first_action(self, num_envs: int) -> jax.Array:
        return jnp.zeros((num_envs, self.action_dim), jnp.float32)

    def as_input(self, action: jax.Array) -> jax.Array:
        """The previous action as the env took it (clipped)."""
        return self.env_action(action)

    def env_action(self, action: jax.Array) -> jax.Array:
        return jnp.clip(action, jnp.asarray(self.low), jnp.asarray(self.high))


ActionHead = Categorical | Gaussian


def action_head(space: spaces.Space) -> ActionHead:
    """The head for a gymnax action space: `Discrete` → Categorical, a 1-D `Box` → Gaussian."""
    if isinstance(space, spaces.Discrete):
        return Categorical(int(space.n))
    if isinstance(space, spaces.Box) and len(space.shape) == 1:
        size = space.shape[0]
        low = tuple(float(v) for v in np.broadcast_to(np.asarray(space.low), (size,)))
        high = tuple(float(v) for v in np.broadcast_to(np.asarray(space.high), (size,)))
        return Gaussian(size, low, high)
    raise TypeError(f"action space {space!r}: allowed: Discrete, or a one-dimensional Box")
