"""Training throughput of the full training step (rollouts, losses, Adam, evaluation), compile apart.

    python -m benchmarks.throughput --scenario bandit --envs 256 --runs 4 --updates 40
prints one JSON line per scenario: env_steps_per_s (compile excluded), compile_s, run_s, peak memory.
BENCHMARKS.md compares it with a lean reference probe run back to back on the same machine.
`--optimization-level N` compiles at XLA's `xla_backend_optimization_level` N instead of the execution
policy's (2 on the CPU; XLA's default is 3); `--xla-option NAME=VALUE` (repeatable) sets any other.

    python -m benchmarks.throughput --scenario paper-table1 [--eval-every 10] [--chunks 3]
runs a paper table at the paper's protocol as `importjax reproduce TABLE` does (its settings one after
another, the quick grid: M = 4, one configuration, 3 seeds, every learning method, a fresh persistent
compilation cache): one JSON line per method, per setting and for the whole, env steps/s compile excluded.
With `--log`, each scenario's line (or, for paper-*, the whole table's, with its methods and settings in
`by_method` and `by_setting`) is appended to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import tempfile
import time

import jax
import jax.numpy as jnp

import importjax
from benchmarks.log import add_argument, append, command
from benchmarks.xla_options import parse_compiler_option, with_compiler_options
from importjax.paper.presets import PRESETS
from importjax.sweeps.backend import ExecutionPolicy, configure_cpu_runtime
from importjax.sweeps.execution import init_runs
from importjax.sweeps.spec import FIELD_DOMAINS
from importjax.systems.config import Shape, stack_hparams
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem
from importjax.systems.train import Trainer

SCENARIOS = {
    "bandit": ("bandit", {"num_arms": 10}, "import", 32),
    "cartpole": ("cartpole", {"rho": 0.05}, "import", 16),
    "acrobot": ("acrobot", {"rho": 0.05}, "import", 64),
    "maze3d": ("maze3d", {"scenario": "A"}, "import", 32),
}


def measure(
    scenario: str, envs: int, runs: int, updates: int, eval_every: int, policy: ExecutionPolicy, direct: bool
) -> dict:
    family, options, method_name, hidden = SCENARIOS[scenario]
    problem = make_problem(family, options)
    shape = Shape(hidden_size=hidden, task_embedding_size=hidden, episodes_per_update=envs)
    method = METHODS[method_name](problem, shape, replay=not direct or len(problem.obs_shape) == 3)
    trainer = Trainer(method, total_env_steps=2**31 - 1, eval_every=eval_every)
    hparams = stack_hparams([{}] * runs)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(runs))
    options = policy.jit_compiler_options
    state = init_runs(jax.jit(trainer.init, compiler_options=options), keys, hparams, one_at_a_time=True)
    chunk = jax.jit(jax.vmap(trainer.chunk, in_axes=(0, 0, None)), static_argnums=2, compiler_options=options)
    num_evals = max(1, updates // eval_every)
    started = time.perf_counter()
    compiled = chunk.lower(state, hparams, num_evals).compile()
    compiled_at = time.perf_counter()
    final, records = compiled(state, hparams)
    jax.block_until_ready(records)
    finished = time.perf_counter()
    steps = int(final.env_steps.sum())
    # One evaluation as the chunk plays it, timed alone: the validation pool (with the test pool where the
    # policy's draws couple them), and its share of the test pool played once per chunk.
    apart = trainer.plays_test_apart(final.params, jax.tree.map(lambda x: x[0], hparams))
    parts = (trainer.validation_return, trainer.test_return) if apart else (trainer.evaluate,)
    per_part = []
    for part in parts:
        compiled_part = jax.jit(jax.vmap(part), compiler_options=options)
        compiled_part = compiled_part.lower(final.params, hparams, final.eval_key).compile()
        jax.block_until_ready(compiled_part(final.params, hparams, final.eval_key))
        part_started = time.perf_counter()
        jax.block_until_ready(compiled_part(final.params, hparams, final.eval_key))
        per_part.append(time.perf_counter() - part_started)
    eval_s = per_part[0] + sum(per_part[1:]) / num_evals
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


PAPER_SCENARIOS = {"paper-table1": "table1", "paper-table2": "table2", "paper-table3": "table3"}


def measure_preset(
    scenario: str, eval_every: int, chunks: int, policy: ExecutionPolicy, only: list[str] | None = None
) -> list[dict]:
    """Every learning method of the preset, each setting in turn as `reproduce` runs it: one chunk of
    every group to compile, then `chunks` timed chunks. Per method: its env steps over the time its
    groups' chunks took (they may overlap in time: `concurrent_groups`); per setting and for the whole:
    every env step over the wall time of the timed chunks. `only` keeps a subset of the preset's
    learning methods."""
    preset = PRESETS[PAPER_SCENARIOS[scenario]]
    methods = [m for m in preset.methods if importjax.METHODS[m].learns and (only is None or m in only)]
    _, grid = preset.budget("quick")
    totals = {m: {"env_steps": 0, "busy_s": 0.0, "compile_s": 0.0} for m in methods}
    wall, compile_wall, setting_rows = 0.0, 0.0, []
    for setting in preset.settings:
        spec = importjax.SweepSpec(
            env=setting.env,
            env_options=setting.options,
            methods=methods,
            seeds=3,
            total_env_steps=int(FIELD_DOMAINS["total_env_steps"].high),  # the most allowed; never reached
            grid=grid,
            eval_every=eval_every,
        )
        sweep = importjax.Sweep.create(spec, policy)
        sweep.start()
        started = time.perf_counter()
        sweep.step()
        first_wall = time.perf_counter() - started
        before = {id(run): (int(run.state.env_steps.sum()), run.busy_seconds) for _, run in sweep.group_runs}
        started = time.perf_counter()
        for _ in range(chunks):
            sweep.step()
        timed_wall = time.perf_counter() - started
        wall += timed_wall
        compile_wall += first_wall - timed_wall / chunks
        taken = sum(int(run.state.env_steps.sum()) - before[id(run)][0] for _, run in sweep.group_runs)
        setting_rows.append(
            {
                "scenario": scenario,
                "method": "all",
                "setting": setting.name,
                "env_steps": taken,
                "wall_s": round(timed_wall, 2),
                "env_steps_per_s": round(taken / timed_wall),
            }
        )
        for name, run in sweep.group_runs:
            steps, busy = before[id(run)]
            total = totals[name]
            total["env_steps"] += int(run.state.env_steps.sum()) - steps
            total["busy_s"] += run.busy_seconds - busy
            total["compile_s"] = max(total["compile_s"], busy - (run.busy_seconds - busy) / chunks)
        jax.clear_caches()
    rows = [
        {
            "scenario": scenario,
            "method": name,
            "eval_every": eval_every,
            "concurrent_groups": policy.concurrent_groups,
            "env_steps": total["env_steps"],
            "busy_s": round(total["busy_s"], 2),
            "env_steps_per_busy_s": round(total["env_steps"] / total["busy_s"]),
            "max_compile_s": round(total["compile_s"], 1),
        }
        for name, total in totals.items()
    ]
    steps = sum(r["env_steps"] for r in rows)
    rows.extend(setting_rows)
    rows.append(
        {
            "scenario": scenario,
            "method": "all",
            "eval_every": eval_every,
            "concurrent_groups": policy.concurrent_groups,
            "env_steps": steps,
            "wall_s": round(wall, 2),
            "env_steps_per_s": round(steps / wall),
            "compile_wall_s": round(compile_wall, 1),
            "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
        }
    )
    return rows


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=[*SCENARIOS, *PAPER_SCENARIOS, "all"], default="all")
    parser.add_argument("--envs", type=int, default=256, help="episodes per update")
    parser.add_argument("--runs", type=int, default=4, help="vmapped runs")
    parser.add_argument("--updates", type=int, default=40)
    parser.add_argument(
        "--eval-every", type=int, help="updates between evaluations (default 40; paper-*: 10, the paper's)"
    )
    parser.add_argument("--direct", action="store_true", help="differentiate through the rollouts themselves")
    parser.add_argument("--chunks", type=int, default=3, help="timed chunks per setting (paper-*)")
    parser.add_argument(
        "--concurrent-groups", type=int, help="paper-*: groups at a time (default: the policy's)"
    )
    parser.add_argument("--methods", nargs="+", help="paper-*: only these of the preset's learning methods")
    parser.add_argument(
        "--optimization-level",
        type=int,
        choices=range(4),
        help="XLA's xla_backend_optimization_level (default: the policy's; XLA's own is 3)",
    )
    parser.add_argument(
        "--xla-option", type=parse_compiler_option, action="append", default=[], help="xla_NAME=VALUE"
    )
    add_argument(parser)
    args = parser.parse_args()
    policy = ExecutionPolicy.for_backend()
    if args.concurrent_groups is not None:
        policy = dataclasses.replace(policy, concurrent_groups=args.concurrent_groups)
    if args.optimization_level is not None:
        policy = with_compiler_options(policy, {"xla_backend_optimization_level": args.optimization_level})
    policy = with_compiler_options(policy, dict(args.xla_option))
    if args.scenario in PAPER_SCENARIOS:
        learning = [m for m in PRESETS[PAPER_SCENARIOS[args.scenario]].methods if importjax.METHODS[m].learns]
        unknown = sorted(set(args.methods or []) - set(learning))
        if unknown:
            parser.error(f"--methods: {', '.join(unknown)} not among {args.scenario}'s learners {learning}")
        cache = tempfile.mkdtemp(prefix="importjax-bench-cache-")  # cold, as a first reproduction is
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
        rows = measure_preset(args.scenario, args.eval_every or 10, args.chunks, policy, args.methods)
        for row in rows:
            print(json.dumps(row), flush=True)
        if args.log:
            append("throughput.py", command(), args.log, **preset_summary(rows, args.chunks))
        return
    for scenario in SCENARIOS if args.scenario == "all" else [args.scenario]:
        row = measure(
            scenario, args.envs, args.runs, args.updates, args.eval_every or 40, policy, args.direct
        )
        print(json.dumps(row), flush=True)
        if args.log:
            append("throughput.py", command(), args.log, **row)


def preset_summary(rows: list[dict], chunks: int) -> dict:
    """One log row for a paper table: the whole table's figures, the methods' and the settings' beside."""
    whole = next(r for r in rows if r["method"] == "all" and "setting" not in r)
    by_method = {
        r["method"]: {k: r[k] for k in ("env_steps_per_busy_s", "busy_s", "max_compile_s")}
        for r in rows
        if r["method"] != "all"
    }
    by_setting = {
        r["setting"]: {k: r[k] for k in ("env_steps_per_s", "wall_s")} for r in rows if "setting" in r
    }
    return {**whole, "chunks": chunks, "by_method": by_method, "by_setting": by_setting}


if __name__ == "__main__":
    main()
