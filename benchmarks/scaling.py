"""Scaling of the training step with the number of vmapped runs, at a small and a large envs-per-update.

    python -m benchmarks.scaling [--env-steps 1e6] [--runs 1 2 4 ...] [--envs 16 256] [--log]
prints one JSON line per (envs per update, runs): `throughput.py`'s figures and the time per run-update.
Per-run time should stay flat while the cores have slack, then grow linearly once they are saturated.
With `--log`, one row (every point in `points`) is appended to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import json

import jax
from throughput import measure

from benchmarks.log import add_argument, append, command
from importjax.sweeps.backend import ExecutionPolicy, configure_cpu_runtime

POINT_FIELDS = (
    "envs_per_update",
    "runs",
    "updates",
    "env_steps_per_s",
    "compile_s",
    "eval_share",
    "peak_rss_mib",
)


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="bandit")
    parser.add_argument("--runs", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32, 64])
    parser.add_argument("--envs", type=int, nargs="+", default=[16, 256])
    parser.add_argument(
        "--env-steps", type=float, default=4e6, help="env steps per measurement (all runs together)"
    )
    add_argument(parser)
    args = parser.parse_args()
    points = []
    for envs in args.envs:
        for runs in args.runs:
            updates = max(2, int(args.env_steps / (runs * envs * 100)))
            row = measure(args.scenario, envs, runs, updates, updates, ExecutionPolicy.for_backend(), False)
            row["seconds_per_run_update"] = row["run_s"] / (runs * row["updates"])
            print(json.dumps(row), flush=True)
            point = {key: row[key] for key in POINT_FIELDS}
            points.append({**point, "seconds_per_run_update": round(row["seconds_per_run_update"], 6)})
            jax.clear_caches()  # dozens of live CPU executables exhaust the JIT's memory mappings
    if args.log:
        append("scaling.py", command(), args.log, scenario=args.scenario, points=points)


if __name__ == "__main__":
    main()
