"""Random-policy throughput of the envs_jax families, next to gymnax's own CartPole-v1.

    python -m benchmarks.envs [--envs 4096] [--steps 1000] [--repeats 3]

Each environment runs `--envs` copies vmapped inside one jitted `lax.scan` over `--steps` steps, with
gymnax's auto-resetting `env.step`. Compile time is measured apart from run time (best of `--repeats`,
run round-robin over the environments).
Prints one JSON line per environment, then one line with the ratio of our cartpole to gymnax's.
For maze3d (32 × 24 pixels by default) `frames_per_s` counts the first-person frames delivered; the
auto-resetting step renders two per step (the next state's and the reset's), a rollout's `step_env` one.
With `--log`, one row (every environment's figures in `by_env`) is appended to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnax
import jax
import jax.numpy as jnp

import envs_jax
from benchmarks.log import add_argument, append, command


def build_rollout(env, params, num_envs: int, num_steps: int):
    """A jitted function key -> summed reward, episode ends and observations of a random rollout."""
    space = env.action_space(params)
    reset = jax.vmap(env.reset, in_axes=(0, None))
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    def rollout(key):
        key_reset, key_loop = jax.random.split(key)
        _, state = reset(jax.random.split(key_reset, num_envs), params)

        def body(carry, _):
            state, key = carry
            key, key_action, key_step = jax.random.split(key, 3)
            actions = jax.vmap(space.sample)(jax.random.split(key_action, num_envs))  # arms, moves, torques
            obs, state, reward, terminated, truncated, _ = step(
                jax.random.split(key_step, num_envs), state, actions, params
            )
            # The observations are summed and returned, so XLA cannot skip them (e.g. maze3d's frames).
            return (state, key), (reward.sum(), (terminated | truncated).sum(), obs.sum())

        _, (rewards, dones, obs_sums) = jax.lax.scan(body, (state, key_loop), None, length=num_steps)
        return rewards.sum(), dones.sum(), obs_sums.sum()

    return jax.jit(rollout)


def compile_rollout(env, params, num_envs: int, num_steps: int):
    """The compiled rollout and its compile time (tracing, lowering and XLA compilation)."""
    start = time.perf_counter()
    compiled = build_rollout(env, params, num_envs, num_steps).lower(jax.random.PRNGKey(0)).compile()
    return compiled, time.perf_counter() - start


def time_run(compiled, seed: int):
    start = time.perf_counter()
    reward, dones, _ = jax.block_until_ready(compiled(jax.random.PRNGKey(seed)))
    return time.perf_counter() - start, reward, dones


def main(argv: list[str] | None = None) -> dict[str, dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--envs", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--only", nargs="*", default=None, help="subset of: gymnax-cartpole " + " ".join(envs_jax.FAMILIES)
    )
    add_argument(parser)
    args = parser.parse_args(argv)

    cases = {"gymnax-cartpole": gymnax.make("CartPole-v1")}
    for family in envs_jax.FAMILIES:
        options = {"rho": 0.05} if family in ("cartpole", "cartpole-task") else {}
        cases[family] = envs_jax.make(family, **options)
    names = [name for name in cases if args.only is None or name in args.only]
    compiled = {name: compile_rollout(*cases[name], args.envs, args.steps) for name in names}
    # Round-robin repeats, best time per env, so that load changes hit every env alike.
    best: dict[str, tuple] = {}
    for repeat in range(args.repeats):
        for name in names:
            run = time_run(compiled[name][0], repeat + 1)
            if name not in best or run[0] < best[name][0]:
                best[name] = run
    results = {}
    steps = args.envs * args.steps
    for name in names:
        run_s, reward, dones = best[name]
        results[name] = {
            "env": name,
            "num_envs": args.envs,
            "num_steps": args.steps,
            "compile_s": round(compiled[name][1], 3),
            "run_s": round(run_s, 4),
            "steps_per_s": round(steps / run_s),
            "episodes_ended": int(dones),
            "mean_reward": round(float(reward) / steps, 4),
            "device": jax.devices()[0].platform,
        }
        if len(cases[name][0].observation_space(cases[name][1]).shape) == 3:
            results[name]["frames_per_s"] = results[name]["steps_per_s"]
        print(json.dumps(results[name]), flush=True)
    figures: dict = {"envs": args.envs, "steps": args.steps}
    if "cartpole" in results and "gymnax-cartpole" in results:
        ratio = results["cartpole"]["steps_per_s"] / results["gymnax-cartpole"]["steps_per_s"]
        print(json.dumps({"ratio_cartpole_to_gymnax": round(ratio, 3), "target": 0.8, "ok": ratio >= 0.8}))
        figures["ratio_cartpole_to_gymnax"] = round(ratio, 3)
    if args.log:
        keep = ("steps_per_s", "compile_s", "frames_per_s")
        by_env = {name: {k: r[k] for k in keep if k in r} for name, r in results.items()}
        append("envs.py", command(), args.log, **figures, by_env=by_env)
    return results


if __name__ == "__main__":
    jnp.zeros(())  # initialise the backend before timing
    main()
