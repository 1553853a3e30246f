"""Variants of `networks.log_gamma_sample` measured in session 31 (not kept; see BENCHMARKS.md)."""

import jax
import jax.numpy as jnp
from jax import lax


def _uniform(bits: jax.Array) -> jax.Array:
    """[0, 1) from uint32 words, as jax.random.uniform makes them."""
    return lax.bitcast_convert_type((bits >> 9) | jnp.uint32(0x3F800000), jnp.float32) - 1.0


def _normal(bits: jax.Array) -> jax.Array:
    low = jnp.nextafter(jnp.float32(-1.0), jnp.float32(0.0))
    u = _uniform(bits) * (1.0 - low) + low  # in (-1, 1)
    return jnp.sqrt(2.0) * lax.erf_inv(jnp.maximum(u, low))


def _propose(words: jax.Array, d: jax.Array, c: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Marsaglia-Tsang: whether any of the proposals per element was accepted, and the first accepted."""
    x, u = _normal(words[0]), 1.0 - _uniform(words[1])
    v = (1.0 + c * x) ** 3
    log_v = jnp.log(jnp.where(v > 0, v, 1.0))
    accepted = (v > 0) & (jnp.log(u) < 0.5 * x**2 + d - d * v + d * log_v)
    first = jnp.argmax(accepted, 0)
    return accepted.any(0), jnp.take_along_axis(log_v, first[None], 0)[0]


def rbg(key: jax.Array, concentration: jax.Array, retry_proposals: int = 4, retry_share: float = 0.1):
    """This version's algorithm (exact), its words from XLA's RngBitGenerator instead of threefry."""
    alpha = concentration.reshape(-1)
    size = alpha.shape[0]
    d = alpha + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    state, words = lax.rng_bit_generator(jax.random.bits(key, (4,), jnp.uint32), (3, 1, size), jnp.uint32)
    done, log_v = _propose(words[:2], d, c)
    boost = jnp.log(1.0 - _uniform(words[2, 0])) / alpha
    capacity = int(retry_share * size) + 16

    def retry(loop):
        state, done, log_v = loop
        (rejected,) = jnp.nonzero(~done, size=capacity, fill_value=size)
        state, words = lax.rng_bit_generator(state, (2, retry_proposals, capacity), jnp.uint32)
        d_rejected, c_rejected = jnp.take(d, rejected, mode="clip"), jnp.take(c, rejected, mode="clip")
        retried, retry_log_v = _propose(words, d_rejected, c_rejected)
        done = done.at[rejected].set(retried, mode="drop")
        return state, done, log_v.at[rejected].set(retry_log_v, mode="drop")

    _, _, log_v = lax.while_loop(lambda loop: ~jnp.all(loop[1]), retry, (state, done, log_v))
    return (jnp.log(d) + log_v + boost).reshape(concentration.shape)


def no_loop(key: jax.Array, concentration: jax.Array) -> jax.Array:
    """`rbg` without its retry loop: NOT exact (a rejected proposal is kept); the loop's share."""
    alpha = concentration.reshape(-1)
    d = alpha + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    _, words = lax.rng_bit_generator(jax.random.bits(key, (4,), jnp.uint32), (3, alpha.shape[0]), jnp.uint32)
    v = (1.0 + c * _normal(words[0])) ** 3
    log_v = jnp.log(jnp.where(v > 0, v, 1.0))
    boost = jnp.log(1.0 - _uniform(words[2])) / alpha
    return (jnp.log(d) + log_v + boost).reshape(concentration.shape)


def mean(key: jax.Array, concentration: jax.Array) -> jax.Array:
    """No sampler: the log of the concentration, so that only the site's scan is left."""
    return jnp.log(concentration)
