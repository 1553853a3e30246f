"""Training throughput of the full training step (rollouts, losses, Adam, evaluation), compile apart.

    python benchmarks/throughput.py --scenario bandit --envs 256 --runs 4 --updates 40
prints one JSON line per scenario: env_steps_per_s (compile excluded), compile_s, run_s, peak memory.
BENCHMARKS.md compares it with a lean reference probe run in the same sitting.
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import jax
import jax.numpy as jnp

from importjax.config import Shape, stack_hparams
from importjax.execution import configure_cpu_runtime, init_runs
from importjax.methods import METHODS
from importjax.problems import make_problem
from importjax.train import Trainer

SCENARIOS = {
    "bandit": ("bandit", {"num_arms": 10}, "import", 32),
    "cartpole": ("cartpole", {"rho": 0.05}, "import", 16),
    "acrobot": ("acrobot", {"rho": 0.05}, "import", 64),
}


def measure(scenario: str, envs: int, runs: int, updates: int, eval_every: int, replay: bool = False) -> dict:
    family, options, method_name, hidden = SCENARIOS[scenario]
    problem = make_problem(family, options)
    shape = Shape(hidden_size=hidden, task_embedding_size=hidden, episodes_per_update=envs)
    method = METHODS[method_name](problem, shape, replay=replay or len(problem.obs_shape) == 3)
    trainer = Trainer(method, total_env_steps=2**31 - 1, eval_every=eval_every)
    hparams = stack_hparams([{}] * runs)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(runs))
    state = init_runs(jax.jit(trainer.init), keys, hparams, one_at_a_time=True)
    chunk = jax.jit(jax.vmap(trainer.chunk, in_axes=(0, 0, None)), static_argnums=2)
    num_evals = max(1, updates // eval_every)
    started = time.perf_counter()
    compiled = chunk.lower(state, hparams, num_evals).compile()
    compiled_at = time.perf_counter()
    final, records = compiled(state, hparams)
    jax.block_until_ready(records)
    finished = time.perf_counter()
    steps = int(final.env_steps.sum())
    # One evaluation (100 validation + 100 test episodes per run) timed alone: its share of the run.
    evaluate = jax.jit(jax.vmap(trainer.evaluate)).lower(final.params, hparams, final.eval_key).compile()
    jax.block_until_ready(evaluate(final.params, hparams, final.eval_key))
    eval_started = time.perf_counter()
    jax.block_until_ready(evaluate(final.params, hparams, final.eval_key))
    eval_s = time.perf_counter() - eval_started
    return {
        "scenario": scenario,
        "method": method_name,
        "envs_per_update": envs,
        "replay": method.replay,
        "runs": runs,
        "updates": num_evals * eval_every,
        "env_steps": steps,
        "compile_s": round(compiled_at - started, 2),
        "run_s": round(finished - compiled_at, 3),
        "env_steps_per_s": round(steps / (finished - compiled_at)),
        "eval_s": round(eval_s, 3),
        "eval_share": round(num_evals * eval_s / (finished - compiled_at), 3),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
    }


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=[*SCENARIOS, "all"], default="all")
    parser.add_argument("--envs", type=int, default=256, help="episodes per update")
    parser.add_argument("--runs", type=int, default=4, help="vmapped runs")
    parser.add_argument("--updates", type=int, default=40)
    parser.add_argument("--eval-every", type=int, default=40, help="updates between evaluations")
    parser.add_argument("--replay", action="store_true", help="train through replayed rollouts")
    args = parser.parse_args()
    for scenario in SCENARIOS if args.scenario == "all" else [args.scenario]:
        row = measure(scenario, args.envs, args.runs, args.updates, args.eval_every, args.replay)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
