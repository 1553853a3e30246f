"""Compile time of each program of a paper preset, tracing (jax's lowering) apart from XLA's compile.

    python -m benchmarks.compile_times --preset table1 [--methods ts] [--settings 2] [--evaluation off]
        [--xla-option NAME=VALUE ...]
lowers and compiles each group's chunk program (the quick grid, 3 seeds, an evaluation every 10
updates) as the sweep does, with the persistent cache off, and prints one JSON line per program: the
times, and the size of the lowered program (StableHLO lines, while loops, threefry functions).
`--evaluation off` replaces the evaluation by a constant, so the difference is the evaluation's cost.
Each program is timed through jax's public stages: `.lower()` (tracing), then `.compile()` (XLA).
With `--log`, one row for the whole run (its programs summarised per method in `by_method`) is appended
to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import json
import re
import time

import jax
import jax.numpy as jnp

import importjax
from benchmarks.log import add_argument, append, command
from benchmarks.xla_options import parse_compiler_option, with_compiler_options
from importjax.paper.presets import PRESETS
from importjax.sweeps.backend import ExecutionPolicy, configure_cpu_runtime
from importjax.sweeps.spec import FIELD_DOMAINS
from importjax.systems.train import Trainer


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=["table1", "table2", "table3", "table4"], default="table1")
    parser.add_argument("--methods", nargs="+", help="default: the preset's learning methods")
    parser.add_argument("--settings", type=int, help="only the first N settings")
    parser.add_argument("--evaluation", choices=["on", "off"], default="on")
    parser.add_argument(
        "--xla-option", type=parse_compiler_option, action="append", default=[], help="xla_NAME=VALUE"
    )
    add_argument(parser)
    args = parser.parse_args()
    if args.evaluation == "off":  # a constant in its place, to measure the evaluation's share
        Trainer.evaluate = lambda self, params, hparams, key: (jnp.zeros(()), jnp.zeros(()))
    jax.config.update("jax_enable_compilation_cache", False)
    preset = PRESETS[args.preset]
    methods = args.methods or [m for m in preset.methods if importjax.METHODS[m].learns]
    _, grid = preset.budget("quick")
    options = dict(args.xla_option)
    policy = with_compiler_options(ExecutionPolicy.for_backend(), options)
    rows = []
    for setting in preset.settings[: args.settings]:
        spec = importjax.SweepSpec(
            env=setting.env,
            env_options=setting.options,
            methods=methods,
            seeds=3,
            total_env_steps=int(FIELD_DOMAINS["total_env_steps"].high),
            grid=grid,
            eval_every=10,
        )
        sweep = importjax.Sweep.create(spec, policy)
        sweep.start()
        for name, run in sweep.group_runs:
            started = time.perf_counter()
            lowered = run.lower()
            traced = time.perf_counter()
            text = lowered.as_text()
            lowered.compile()
            compiled = time.perf_counter()
            row = {
                "preset": args.preset,
                "setting": setting.options,
                "method": name,
                "evaluation": args.evaluation,
                "runs": run.num_runs,
                "lower_s": round(traced - started, 2),
                "compile_s": round(compiled - traced, 2),
                "total_s": round(compiled - started, 2),
                "stablehlo_lines": text.count("\n"),
                "while_loops": text.count("stablehlo.while"),
                "threefry_functions": len(re.findall(r"func\.func private @threefry2x32", text)),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
        jax.clear_caches()
    if args.log:
        append("compile_times.py", command(), args.log, **summary(args.preset, rows))


def summary(preset: str, rows: list[dict]) -> dict:
    """The run's programs per method: how many, the slowest lowering and compile, the total's range."""
    by_method: dict[str, dict] = {}
    for row in rows:
        entry = by_method.setdefault(row["method"], {"programs": 0, "total_s_min": row["total_s"]})
        entry["programs"] += 1
        entry["total_s_min"] = min(entry["total_s_min"], row["total_s"])
        for key in ("total_s", "lower_s", "compile_s", "stablehlo_lines", "while_loops"):
            entry[f"{key}_max"] = max(entry.get(f"{key}_max", row[key]), row[key])
    slowest = max(by_method, key=lambda m: by_method[m]["total_s_max"])
    return {
        "preset": preset,
        "programs": len(rows),
        "slowest_method": slowest,
        "max_total_s": by_method[slowest]["total_s_max"],
        "by_method": by_method,
    }


if __name__ == "__main__":
    main()
