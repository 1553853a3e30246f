"""The belief over μ_t of TS and TI: its distrax distribution, samples from pre-drawn randoms, targets."""

from __future__ import annotations

import math
from typing import Any

import distrax
import jax
import jax.numpy as jnp

from importjax.networks.sampling import Beta, beta_from_randoms, gamma_randoms

BELIEF_KINDS = ("Beta", "Normal", "Bernoulli", "Categorical")  # distrax distributions


def belief_distribution(kind: str, raw: jax.Array) -> distrax.Distribution:
    """The distrax belief over μ_t for the family's task kind, from BeliefHead's outputs."""
    if kind == "Beta":
        concentration1, concentration0 = jnp.split(jax.nn.softplus(raw) + 1e-3, 2, -1)
        return distrax.Independent(Beta(concentration1, concentration0), 1)
    if kind == "Normal":
        mean, variance = jnp.split(raw, 2, -1)
        return distrax.MultivariateNormalDiag(mean, jnp.sqrt(jax.nn.sigmoid(variance)) + 1e-3)
    if kind == "Bernoulli":
        return distrax.Independent(distrax.Bernoulli(logits=raw), 1)
    if kind == "Categorical":
        return distrax.Categorical(logits=raw)
    raise ValueError(f"belief kind: got {kind!r}, allowed: {', '.join(BELIEF_KINDS)}")


def belief_noise(kind: str, key: jax.Array, batch_shape: tuple[int, ...], task_dim: int) -> Any:
    """The randoms of a batch of belief samples (`belief_sample`), drawn from `key` as distrax would."""
    shape = (*batch_shape, task_dim)
    if kind == "Beta":
        return gamma_randoms(key, 2 * math.prod(shape))
    if kind == "Normal":
        return jax.random.normal(key, shape)
    if kind == "Bernoulli":
        return jax.random.uniform(key, shape)
    return key  # Categorical: distrax's own draw, from the key


def belief_sample(kind: str, raw: jax.Array, noise: Any) -> jax.Array:
    """A sample of `belief_distribution(kind, raw)` from `belief_noise`: distrax's sample, bit for bit."""
    if kind == "Beta":
        concentration1, concentration0 = jnp.split(jax.nn.softplus(raw) + 1e-3, 2, -1)
        return beta_from_randoms(noise, concentration1, concentration0)
    if kind == "Normal":
        mean, variance = jnp.split(raw, 2, -1)
        return mean + (jnp.sqrt(jax.nn.sigmoid(variance)) + 1e-3) * noise
    if kind == "Bernoulli":
        return jnp.less(noise, jax.nn.sigmoid(raw)).astype(jnp.int32)
    return belief_distribution(kind, raw).sample(seed=noise)


def belief_target(kind: str, task: jax.Array) -> jax.Array:
    """μ_t expressed in the belief's support (clipped into (0, 1), {0, 1} or an id)."""
    if kind == "Beta":
        return jnp.clip(task, 1e-3, 1 - 1e-3)
    if kind == "Bernoulli":
        return (task > 0).astype(jnp.int32)
    if kind == "Categorical":
        return jnp.argmax(task, -1)
    return task


def belief_sample_to_task(kind: str, sample: jax.Array, task_dim: int) -> jax.Array:
    """A belief sample μ̃ in the task descriptor's own encoding."""
    if kind == "Bernoulli":
        return 2.0 * sample.astype(jnp.float32) - 1.0
    if kind == "Categorical":
        return jax.nn.one_hot(sample, task_dim)
    return sample
