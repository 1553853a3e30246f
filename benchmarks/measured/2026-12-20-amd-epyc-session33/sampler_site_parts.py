"""One TS sampling site (as benchmarks/beta_sampler.py): the sampler, its random words, its raw bits.

python with_lowering.py rolled|unrolled sampler_site_parts.py current words bits [current-varying ...]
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
    """The random words the sampler draws in its first round: a normal, a uniform and a boost per Gamma."""
    normal_key, uniform_key, boost_key = jax.random.split(key, 3)
    normal = jax.random.normal(normal_key, alpha.shape)
    uniform = jax.random.uniform(uniform_key, alpha.shape)
    return normal + uniform + jax.random.uniform(boost_key, alpha.shape)


def bits_only(key, alpha):
    return jax.random.bits(key, (3, *alpha.shape)).sum(0).astype(jnp.float32)


VARIANTS = {"current": networks.log_gamma_sample, "words": words_only, "bits": bits_only}


def run(name):
    varying = name.endswith("-varying")
    sampler = VARIANTS[name.removesuffix("-varying")]

    def site(key, concentration):
        def step(total, step_key):
            both = jnp.stack([concentration, concentration + 1.0])
            if varying:  # concentrations that change every step, as a belief's do
                noise = jax.random.uniform(jax.random.fold_in(step_key, 1), both.shape)
                both = both * (1.0 + 0.01 * noise)
            return total + sampler(step_key, both).sum(), None

        return jax.lax.scan(step, jnp.zeros(()), jax.random.split(key, STEPS))[0]

    options = ExecutionPolicy.for_backend().jit_compiler_options
    function = jax.jit(jax.vmap(site), compiler_options=options)
    keys = jax.random.split(jax.random.PRNGKey(0), RUNS)
    concentration = jnp.broadcast_to(jnp.linspace(0.1, 5.0, ARMS), (RUNS, ENVS, ARMS))
    started = time.perf_counter()
    compiled = function.lower(keys, concentration).compile()
    compile_s = time.perf_counter() - started
    jax.block_until_ready(compiled(keys, concentration))
    best = float("inf")
    for _ in range(3):
        started = time.perf_counter()
        for _ in range(10):
            result = compiled(keys, concentration)
        jax.block_until_ready(result)
        best = min(best, (time.perf_counter() - started) / 10 * 1e3)
    print(
        json.dumps({"variant": name, "compile_s": round(compile_s, 2), "run_ms": round(best, 1)}), flush=True
    )


for variant_name in sys.argv[1:]:
    run(variant_name)
