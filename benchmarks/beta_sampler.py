"""TS's Beta belief sampler at one sampling site: compile time and run time.

    python benchmarks/beta_sampler.py [--envs 200] [--arms 10] [--runs 3] [--steps 100]
samples a Beta belief per arm at every step of a `steps`-long scan, vmapped over `runs`, as an
evaluation of TS does, and prints one JSON line: compile_s (cold, level-2 CPU options as the sweep
compiles) and run_ms per scan. Run it from two checkouts back to back to compare sampler versions.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

from importjax.execution import ExecutionPolicy, configure_cpu_runtime
from importjax.networks import Beta


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=200)
    parser.add_argument("--arms", type=int, default=10)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()

    def site(key: jax.Array, concentration: jax.Array) -> jax.Array:
        def step(total, step_key):
            return total + Beta(concentration, concentration + 1.0).sample(seed=step_key).sum(), None

        return jax.lax.scan(step, jnp.zeros(()), jax.random.split(key, args.steps))[0]

    sample = jax.jit(jax.vmap(site), compiler_options=ExecutionPolicy.for_backend().jit_compiler_options)
    keys = jax.random.split(jax.random.PRNGKey(0), args.runs)
    concentration = jnp.broadcast_to(jnp.linspace(0.1, 5.0, args.arms), (args.runs, args.envs, args.arms))
    started = time.perf_counter()
    compiled = sample.lower(keys, concentration).compile()
    compile_s = time.perf_counter() - started
    jax.block_until_ready(compiled(keys, concentration))
    started = time.perf_counter()
    for _ in range(args.repeats):
        result = compiled(keys, concentration)
    jax.block_until_ready(result)
    run_ms = (time.perf_counter() - started) / args.repeats * 1e3
    print(json.dumps({"compile_s": round(compile_s, 2), "run_ms": round(run_ms, 2), **vars(args)}))


if __name__ == "__main__":
    main()
