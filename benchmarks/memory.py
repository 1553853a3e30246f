"""Memory of one full paper grid on one bandit setting: every method, the paper's Table 5 grid, 3 seeds.

    python -m benchmarks.memory [--num-arms 10] [--run]

For every (method, shape) group, XLA's memory analysis of its compiled chunk (arguments, outputs and
temporaries); with --run, also one chunk of every group, and the process's peak resident memory.
With `--log`, the summary line (and the largest chunk's method) is appended to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import jax

import importjax
from benchmarks.log import add_argument, append, command
from importjax.paper.presets import PAPER_GRID, PRESETS
from importjax.sweeps.backend import configure_cpu_runtime

GIB = 2**30


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-arms", type=int, default=10)
    parser.add_argument("--run", action="store_true", help="also run one chunk of every group")
    add_argument(parser)
    args = parser.parse_args()
    options = {"num_arms": args.num_arms, "mu_max": 0.9, "mu_min": 0.1, "rho": 0.05}
    methods = PRESETS["table1"].methods
    spec = importjax.SweepSpec(
        "bandit", options, methods, seeds=3, total_env_steps=40_000_000, grid=PAPER_GRID
    )
    sweep = importjax.Sweep.create(spec)
    sweep.start()
    states_bytes = sum(x.nbytes for _, run in sweep.group_runs for x in jax.tree.leaves(run.state))
    worst, worst_method = 0, None
    for name, run in sweep.group_runs:
        started = time.perf_counter()
        compiled = run.lower().compile()
        memory = compiled.memory_analysis()
        total = memory.argument_size_in_bytes + memory.output_size_in_bytes + memory.temp_size_in_bytes
        if total > worst:
            worst, worst_method = total, name
        row = {
            "method": name,
            "runs": run.num_runs,
            "shape": str(run.group.shape),
            "compile_s": round(time.perf_counter() - started, 1),
            "arguments_gib": round(memory.argument_size_in_bytes / GIB, 3),
            "temporaries_gib": round(memory.temp_size_in_bytes / GIB, 3),
            "chunk_total_gib": round(total / GIB, 3),
        }
        if args.run:
            started = time.perf_counter()
            run.step()
            jax.block_until_ready(run.state)
            row["chunk_run_s"] = round(time.perf_counter() - started, 1)
        print(json.dumps(row), flush=True)
        jax.clear_caches()
    summary = {
        "groups": len(sweep.group_runs),
        "runs": sum(run.num_runs for _, run in sweep.group_runs),
        "all_train_states_gib": round(states_bytes / GIB, 3),
        "largest_chunk_gib": round(worst / GIB, 3),
        "largest_chunk_method": worst_method,
        "bound_gib": round((states_bytes + worst) / GIB, 3),  # groups run one after another
        "peak_rss_gib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, 3),
    }
    print(json.dumps(summary), flush=True)
    if args.log:
        append("memory.py", command(), args.log, num_arms=args.num_arms, **summary)


if __name__ == "__main__":
    main()
