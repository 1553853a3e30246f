"""Random-action throughput of brax's own environments per physics pipeline (needs the brax extra).

    python -m benchmarks.brax_pipelines [--envs 128] [--steps 50] halfcheetah:spring hopper:positional ...

Each ENV:PIPELINE runs `--envs` copies of brax's `env.step`, vmapped inside one jitted `lax.scan` over
`--steps` steps of uniform random actions. The first call (compile and one run) is timed apart from a
second run. Prints one JSON line per environment; with `--log` (after the environments), one row per
environment is appended to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
from brax import envs

from benchmarks.log import add_argument, append, command


def build_rollout(env, num_envs: int, num_steps: int):
    """A jitted (state, key) -> (state, summed reward) of a random-action rollout."""

    def rollout(state, key):
        def step(state, key):
            action = jax.random.uniform(key, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
            state = jax.vmap(env.step)(state, action)
            return state, state.reward.sum()

        state, rewards = jax.lax.scan(step, state, jax.random.split(key, num_steps))
        return state, rewards.sum()

    return jax.jit(rollout)


def measure(name: str, num_envs: int, num_steps: int) -> dict:
    env_name, pipeline = name.split(":")
    env = envs.get_environment(env_name, backend=pipeline)
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_envs))
    rollout = build_rollout(env, num_envs, num_steps)
    started = time.perf_counter()
    state, _ = jax.block_until_ready(rollout(state, jax.random.PRNGKey(1)))
    first = time.perf_counter() - started
    started = time.perf_counter()
    jax.block_until_ready(rollout(state, jax.random.PRNGKey(2)))
    seconds = time.perf_counter() - started
    return {
        "env": env_name,
        "pipeline": pipeline,
        "envs": num_envs,
        "steps_per_s": round(num_envs * num_steps / seconds),
        "compile_and_first_run_s": round(first, 1),
        "dt": float(env.dt),
    }


def main() -> None:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=formatter)
    parser.add_argument("envs_pipelines", nargs="+", metavar="ENV:PIPELINE")
    parser.add_argument("--envs", type=int, default=128)
    parser.add_argument("--steps", type=int, default=50)
    add_argument(parser)
    args = parser.parse_args()
    for name in args.envs_pipelines:
        row = measure(name, args.envs, args.steps)
        print(json.dumps(row), flush=True)
        if args.log:
            append("brax_pipelines.py", command(), args.log, steps=args.steps, **row)


if __name__ == "__main__":
    main()
