"""Env steps per second of `Sweep` itself, as `importjax sweep` runs it: its chunks timed after the first.

    python -m benchmarks.sweep_chunks --env maze3d --env-option scenario=A --method import --seeds 3
        [--episodes-per-update 4] [--eval-every 10] [--eval-episodes 100] [--chunks 2]

One group (one method, one configuration, `--seeds` vmapped runs) under the backend's execution policy.
The first chunk (compile included) is timed apart from the next `--chunks`. Prints one JSON line; with
`--log`, also appends it to benchmarks/results.jsonl.
"""

from __future__ import annotations

import argparse
import json
import time

from benchmarks.log import add_argument, append, command
from importjax.cli.flags import parse_options
from importjax.sweeps.backend import configure_cpu_runtime
from importjax.sweeps.spec import SweepSpec
from importjax.sweeps.sweep import Sweep


def env_steps(sweep: Sweep) -> int:
    return sum(int(run.progress.env_steps.sum()) for _, run in sweep.group_runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="maze3d")
    parser.add_argument("--env-option", nargs="*", default=[], metavar="NAME=VALUE")
    parser.add_argument("--method", default="import")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes-per-update", type=int, default=4)
    parser.add_argument("--eval-every", type=int, default=10)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--chunks", type=int, default=2)
    add_argument(parser)
    args = parser.parse_args()
    configure_cpu_runtime()
    spec = SweepSpec(
        env=args.env,
        env_options=parse_options(tuple(args.env_option), "--env-option"),
        methods=(args.method,),
        seeds=args.seeds,
        total_env_steps=10**9,
        grid={"episodes_per_update": [args.episodes_per_update]},
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
    )
    sweep = Sweep.create(spec)
    sweep.start()
    started = time.perf_counter()
    sweep.step()
    first = time.perf_counter() - started
    steps_before = env_steps(sweep)
    started = time.perf_counter()
    for _ in range(args.chunks):
        sweep.step()
    seconds = time.perf_counter() - started
    steps = env_steps(sweep) - steps_before
    row = {"env": args.env, "env_options": spec.env_options, "method": args.method, "runs": args.seeds}
    row.update(first_chunk_s=round(first, 1), timed_s=round(seconds, 1), env_steps=steps)
    row["env_steps_per_s"] = round(steps / seconds)
    print(json.dumps(row), flush=True)
    if args.log:
        append("sweep_chunks.py", command(), args.log, **row)


if __name__ == "__main__":
    main()
