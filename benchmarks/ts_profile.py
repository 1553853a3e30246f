"""Where Thompson sampling's time goes: one TS group, and the cost of its Beta belief's sampler.

    python benchmarks/ts_profile.py [--belief sampled|mean] [--method ts] [--repeats 3]
times one group (bandit K = 10, hs 32, M = 4, 3 vmapped runs, 50 updates) twice: with an evaluation
every 10 updates (5 per chunk) and with one per chunk, the best of `--repeats` calls each; `--belief
mean` replaces the Beta sample by the Beta's mean, so the difference is the sampler's share. One JSON
line per timing.

    python benchmarks/ts_profile.py --sampler-parts
times one `log_gamma_sample` call on 12,000 elements against drawing the random words the sampler
of 0c95549 drew (9 per element) and against its arithmetic alone.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

import importjax.networks as networks
from importjax.config import Shape, stack_hparams
from importjax.execution import ExecutionPolicy, configure_cpu_runtime, init_runs
from importjax.methods import METHODS
from importjax.problems import make_problem
from importjax.train import Trainer


def best_time_us(function, *args, calls: int = 200, repeats: int = 3) -> float:
    """Best mean time per call of jitted `function` over `repeats` runs of `calls` calls, in µs."""
    function = jax.jit(function)
    jax.block_until_ready(function(*args))
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(calls):
            result = function(*args)
        jax.block_until_ready(result)
        best = min(best, (time.perf_counter() - started) / calls * 1e6)
    return best


def sampler_parts(size: int = 12_000) -> dict:
    key = jax.random.PRNGKey(0)
    concentration = jnp.linspace(0.1, 5.0, size)
    normal, uniform = jax.random.normal(key, (4, size)), jax.random.uniform(key, (4, size))

    def arithmetic(x, u, alpha):
        d = alpha + 2.0 / 3.0
        v = (1.0 + x / jnp.sqrt(9.0 * d)) ** 3
        log_v = jnp.log(jnp.where(v > 0, v, 1.0))
        accepted = (v > 0) & (jnp.log(u) < 0.5 * x**2 + d - d * v + d * log_v)
        return jnp.take_along_axis(log_v, jnp.argmax(accepted, 0)[None], 0)[0]

    return {
        "elements": size,
        "log_gamma_sample_us": round(best_time_us(networks.log_gamma_sample, key, concentration)),
        "nine_words_per_element_us": round(best_time_us(lambda k: jax.random.bits(k, (9, size)), key)),
        "arithmetic_of_4_proposals_us": round(best_time_us(arithmetic, normal, uniform, concentration)),
    }


def group_program(method_name: str, eval_every: int, policy: ExecutionPolicy, updates: int = 50):
    """One group's chunk program (bandit K = 10, hs 32, M = 4, 3 vmapped runs, `updates` updates with an
    evaluation every `eval_every`), compiled: (compiled, its initial state, hparams, compile seconds)."""
    problem = make_problem("bandit", {"num_arms": 10})
    shape = Shape(hidden_size=32, task_embedding_size=32, episodes_per_update=4)
    method = METHODS[method_name](problem, shape)
    trainer = Trainer(method, total_env_steps=2**31 - 1, eval_every=eval_every)
    hparams = stack_hparams([{}] * 3)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(3))
    options = policy.jit_compiler_options
    state = init_runs(jax.jit(trainer.init, compiler_options=options), keys, hparams, one_at_a_time=True)
    chunk = jax.jit(jax.vmap(trainer.chunk, in_axes=(0, 0, None)), static_argnums=2, compiler_options=options)
    started = time.perf_counter()
    compiled = chunk.lower(state, hparams, updates // eval_every).compile()
    return compiled, state, hparams, time.perf_counter() - started


def time_group(method_name: str, eval_every: int, policy: ExecutionPolicy, repeats: int = 3) -> dict:
    compiled, state, hparams, compile_s = group_program(method_name, eval_every, policy)
    jax.block_until_ready(compiled(state, hparams))
    run_s = float("inf")
    for _ in range(repeats):  # the same chunk from the same state: the best of `repeats` calls
        started = time.perf_counter()
        final, records = compiled(state, hparams)
        jax.block_until_ready(records)
        run_s = min(run_s, time.perf_counter() - started)
    steps = int(final.env_steps.sum() - state.env_steps.sum())
    return {
        "method": method_name,
        "updates": 50,
        "evaluations": 50 // eval_every,
        "compile_s": round(compile_s, 1),
        "run_s": round(run_s, 3),
        "repeats": repeats,
        "env_steps_per_s": round(steps / run_s),
    }


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--belief", choices=["sampled", "mean"], default="sampled")
    parser.add_argument("--method", default="ts")
    parser.add_argument("--sampler-parts", action="store_true")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls per chunk; the best is printed")
    args = parser.parse_args()
    if args.sampler_parts:
        print(json.dumps(sampler_parts()))
        return
    if args.belief == "mean":  # not a sampler: the Beta's mean in its place, to measure the sampler's share
        networks.Beta._sample_n = lambda self, key, n: jnp.broadcast_to(self.mean(), (n, *self.batch_shape))
    policy = ExecutionPolicy.for_backend()
    for eval_every in (10, 50):
        timing = time_group(args.method, eval_every, policy, args.repeats)
        print(json.dumps({"belief": args.belief, **timing}), flush=True)


if __name__ == "__main__":
    main()
