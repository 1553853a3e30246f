"""Per-element cost of elementwise functions on the CPU: a jitted 200-step loop over 3 x 200 x 20 floats.

taskset -c 1 python elementwise_costs.py
"""

import time

import jax
import jax.numpy as jnp

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
opts = ExecutionPolicy.for_backend().jit_compiler_options
x = jax.random.normal(jax.random.PRNGKey(0), (3, 200, 20))


def t(name, f, n=200):
    g = jax.jit(
        lambda x: jax.lax.fori_loop(0, n, lambda i, x: f(x) * 0.999 + 0.001, x), compiler_options=opts
    )
    jax.block_until_ready(g(x))
    best = 1e9
    for _ in range(5):
        s = time.perf_counter()
        jax.block_until_ready(g(x))
        best = min(best, time.perf_counter() - s)
    print(f"{name:28s} {best / n * 1e6:8.1f} us per call, {best / n / x.size * 1e9:6.2f} ns/elem")


t("copy", lambda x: x + 1.0)
t("exp", jnp.exp)
t("log", lambda x: jnp.log(jnp.abs(x) + 1))
t("log1p(exp)", lambda x: jnp.log1p(jnp.exp(-jnp.abs(x))))
t("softplus", jax.nn.softplus)
t("erfinv", lambda x: jax.lax.erf_inv(jnp.tanh(x)))
t("sqrt", lambda x: jnp.sqrt(jnp.abs(x)))
