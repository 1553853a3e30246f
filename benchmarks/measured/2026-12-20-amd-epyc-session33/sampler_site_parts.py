"""One TS sampling site (as benchmarks/beta_sampler.py): the sampler, its random words, its raw bits.

python with_lowering.py rolled|unrolled sampler_site_parts.py current words bits
"""

import json
import sys
import time

import jax
import jax.numpy as jnp

from importjax import networks
from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
ENVS, ARMS, RUNS, STEPS = 200, 10, 3, 100


def words_only(key, alpha):
    # the same random words the sampler draws in its first round: normal, uniform, boost per Gamma
    k1, k2, k3 = jax.random.split(key, 3)
    x = jax.random.normal(k1, alpha.shape)
    u = jax.random.uniform(k2, alpha.shape)
    b = jax.random.uniform(k3, alpha.shape)
    return x + u + b


def bits_only(key, alpha):
    return jax.random.bits(key, (3, *alpha.shape)).sum(0).astype(jnp.float32)


VARIANTS = {"current": networks.log_gamma_sample, "words": words_only, "bits": bits_only}


def run(name):
    fn = VARIANTS[name]

    def site(key, conc):
        def step(total, k):
            c = jnp.stack([conc, conc + 1.0])
            return total + fn(k, c).sum(), None

        return jax.lax.scan(step, jnp.zeros(()), jax.random.split(key, STEPS))[0]

    f = jax.jit(jax.vmap(site), compiler_options=ExecutionPolicy.for_backend().jit_compiler_options)
    keys = jax.random.split(jax.random.PRNGKey(0), RUNS)
    conc = jnp.broadcast_to(jnp.linspace(0.1, 5.0, ARMS), (RUNS, ENVS, ARMS))
    t = time.perf_counter()
    c = f.lower(keys, conc).compile()
    comp = time.perf_counter() - t
    jax.block_until_ready(c(keys, conc))
    best = 1e9
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(10):
            r = c(keys, conc)
        jax.block_until_ready(r)
        best = min(best, (time.perf_counter() - t) / 10 * 1e3)
    print(json.dumps({"variant": name, "compile_s": round(comp, 2), "run_ms": round(best, 1)}), flush=True)


for n in sys.argv[1:]:
    run(n)
