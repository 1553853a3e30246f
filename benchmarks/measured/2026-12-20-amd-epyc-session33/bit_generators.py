"""Words per call by generator, flat (36,000 words): python bit_generators.py."""

import time

import jax
import jax.numpy as jnp

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
opts = ExecutionPolicy.for_backend().jit_compiler_options


def t(f, *a, n=50):
    f = jax.jit(f, compiler_options=opts)
    jax.block_until_ready(f(*a))
    best = 1e9
    for _ in range(3):
        s = time.perf_counter()
        for _ in range(n):
            r = f(*a)
        jax.block_until_ready(r)
        best = min(best, (time.perf_counter() - s) / n)
    return best * 1e6


key = jax.random.PRNGKey(0)
N = 36000
print("flat bits 36k us", t(lambda k: jax.random.bits(k, (N,)), key))
keys = jax.random.split(key, 3)
print("vmap3 bits 12k us", t(jax.vmap(lambda k: jax.random.bits(k, (N // 3,))), keys))
print("flat uniform 36k", t(lambda k: jax.random.uniform(k, (N,)), key))
print("flat normal 36k", t(lambda k: jax.random.normal(k, (N,)), key))
pk = jax.random.key(0, impl="philox4x32")
print("philox flat bits 36k", t(lambda k: jax.random.bits(k, (N,)), pk))
print(
    "rbg lax flat 36k",
    t(lambda s: jax.lax.rng_bit_generator(s, (N,), jnp.uint32)[1], jnp.zeros(4, jnp.uint32)),
)
print(
    "rbg philox flat 36k",
    t(
        lambda s: jax.lax.rng_bit_generator(
            s, (N,), jnp.uint32, algorithm=jax.lax.RandomAlgorithm.RNG_PHILOX
        )[1],
        jnp.zeros(4, jnp.uint32),
    ),
)
print(
    "rbg threefry flat 36k",
    t(
        lambda s: jax.lax.rng_bit_generator(
            s, (N,), jnp.uint32, algorithm=jax.lax.RandomAlgorithm.RNG_THREE_FRY
        )[1],
        jnp.zeros(4, jnp.uint32),
    ),
)


def mix(k):
    x = jnp.arange(N, dtype=jnp.uint32) * jnp.uint32(0x9E3779B9) + k[0]
    x = (x ^ (x >> 16)) * jnp.uint32(0x85EBCA6B)
    x = (x ^ (x >> 13)) * jnp.uint32(0xC2B2AE35)
    return x ^ (x >> 16)


print("fmix32 flat 36k", t(mix, jnp.zeros(2, jnp.uint32)))
