"""An exact Gamma and Beta sampler whose random words are drawn before a rollout's loop."""

from __future__ import annotations

from typing import NamedTuple

import distrax
import jax
import jax.numpy as jnp


class GammaRandoms(NamedTuple):
    """`log_gamma_sample`'s random words for `size` elements, drawn ahead of the concentrations: its
    first proposal, its first retry round (`retry_proposals` per gathered slot), the boost's uniform,
    and the key of any later round (drawn only when that round runs)."""

    first_normal: jax.Array  # (size,)
    first_uniform: jax.Array  # (size,), in (0, 1]
    retry_normal: jax.Array  # (retry_proposals, capacity)
    retry_uniform: jax.Array  # (retry_proposals, capacity), in (0, 1]
    boost_uniform: jax.Array  # (size,), in (0, 1]
    key_rounds: jax.Array


def _proposal_words(key: jax.Array, shape: tuple[int, ...]) -> tuple[jax.Array, jax.Array]:
    key_normal, key_uniform = jax.random.split(key)
    return jax.random.normal(key_normal, shape), 1.0 - jax.random.uniform(key_uniform, shape)


def gamma_randoms(
    key: jax.Array, size: int, retry_proposals: int = 4, retry_share: float = 0.1
) -> GammaRandoms:
    """The words of `size` Gamma samples (`log_gamma_from_randoms`), which a rollout draws for all its
    steps before its loop: inside a loop on the CPU each threefry call is a loop of its own."""
    key_first, key_rounds, key_boost = jax.random.split(key, 3)
    capacity = int(retry_share * size) + 16
    first = _proposal_words(key_first, (1, size))
    retry = _proposal_words(jax.random.fold_in(key_rounds, 0), (retry_proposals, capacity))
    boost = 1.0 - jax.random.uniform(key_boost, (size,))
    return GammaRandoms(first[0][0], first[1][0], *retry, boost, key_rounds)


def log_gamma_from_randoms(randoms: GammaRandoms, concentration: jax.Array) -> jax.Array:
    """log of an exact Gamma(concentration, 1) sample per element, vectorised, from `gamma_randoms`.

    Marsaglia and Tsang's rejection sampler for Gamma(α + 1), times U^(1/α) (exact for every α > 0),
    in log space so that small α does not underflow. The random words are what it costs on the CPU, so
    it draws few: one proposal per element, accepted at a rate ≥ 0.95; then the rejected elements, up
    to `capacity` of them, gathered and given `retry_proposals` more each; then, while some element has
    none accepted (a while loop that rarely runs), further such rounds from `key_rounds`. Each element
    takes the first accepted proposal of its own independent sequence, so the sample is exact.
    jax.random.gamma runs a while loop per element, which under vmap and scan costs every element the
    slowest one's iterations; this was most of Thompson sampling's time on the bandits.
    """
    alpha = concentration.reshape(-1)
    size = alpha.shape[0]
    d = alpha + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    retry_proposals, capacity = randoms.retry_normal.shape

    def propose(x, u, d, c):
        """Whether any of the candidates (rows) per element was accepted, and the first accepted."""
        v = (1.0 + c * x) ** 3
        log_v = jnp.log(jnp.where(v > 0, v, 1.0))
        accepted = (v > 0) & (jnp.log(u) < 0.5 * x**2 + d - d * v + d * log_v)
        first = jnp.argmax(accepted, 0)
        return accepted.any(0), jnp.take_along_axis(log_v, first[None], 0)[0]

    def retry(round_index, done, log_v, x, u):
        # Padding rows hold the index `size`: their gathers clip and their scatters are dropped.
        (rejected,) = jnp.nonzero(~done, size=capacity, fill_value=size)
        retried, retry_log_v = propose(
            x, u, jnp.take(d, rejected, mode="clip"), jnp.take(c, rejected, mode="clip")
        )
        return (
            round_index + 1,
            done.at[rejected].set(retried, mode="drop"),
            log_v.at[rejected].set(retry_log_v, mode="drop"),
        )

    def later_round(loop):
        words = _proposal_words(jax.random.fold_in(randoms.key_rounds, loop[0]), (retry_proposals, capacity))
        return retry(*loop, *words)

    done, log_v = propose(randoms.first_normal[None], randoms.first_uniform[None], d, c)
    loop = retry(0, done, log_v, randoms.retry_normal, randoms.retry_uniform)
    _, _, log_v = jax.lax.while_loop(lambda loop: ~jnp.all(loop[1]), later_round, loop)
    boost = jnp.log(randoms.boost_uniform) / alpha
    return (jnp.log(d) + log_v + boost).reshape(concentration.shape)


def log_gamma_sample(
    key: jax.Array, concentration: jax.Array, retry_proposals: int = 4, retry_share: float = 0.1
) -> jax.Array:
    """log of an exact Gamma(concentration, 1) sample per element (`log_gamma_from_randoms`)."""
    randoms = gamma_randoms(key, concentration.size, retry_proposals, retry_share)
    return log_gamma_from_randoms(randoms, concentration)


def beta_from_randoms(
    randoms: GammaRandoms, concentration1: jax.Array, concentration0: jax.Array
) -> jax.Array:
    """A Beta(concentration1, concentration0) sample per element from the words of twice as many Gammas."""
    log_1, log_0 = log_gamma_from_randoms(randoms, jnp.stack([concentration1, concentration0]))
    return jax.nn.sigmoid(log_1 - log_0)  # G₁ / (G₁ + G₀), without logaddexp's slow log1p


class Beta(distrax.Beta):
    """distrax's Beta with `log_gamma_sample`'s sampler (the same distribution, sampled faster)."""

    def _sample_n(self, key: jax.Array, n: int) -> jax.Array:
        shape = (n, *self.batch_shape)
        alpha, beta = jnp.broadcast_to(self.alpha, shape), jnp.broadcast_to(self.beta, shape)
        return beta_from_randoms(gamma_randoms(key, 2 * alpha.size), alpha, beta)
