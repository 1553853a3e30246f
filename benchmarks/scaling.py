"""Scaling of the training step with the number of vmapped runs, at a small and a large envs-per-update.

    python benchmarks/scaling.py   # writes benchmarks/scaling.{json,md,png}
Per-run time should stay flat while the cores have slack, then grow linearly once they are saturated.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
from throughput import measure

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

HERE = Path(__file__).parent


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="bandit")
    parser.add_argument("--runs", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32, 64])
    parser.add_argument("--envs", type=int, nargs="+", default=[16, 256])
    parser.add_argument(
        "--env-steps", type=float, default=4e6, help="env steps per measurement (all runs together)"
    )
    args = parser.parse_args()
    rows = []
    for envs in args.envs:
        for runs in args.runs:
            updates = max(2, int(args.env_steps / (runs * envs * 100)))
            row = measure(args.scenario, envs, runs, updates, updates, ExecutionPolicy.for_backend(), False)
            row["seconds_per_run_update"] = row["run_s"] / (runs * row["updates"])
            rows.append(row)
            print(json.dumps(row), flush=True)
            jax.clear_caches()  # dozens of live CPU executables exhaust the JIT's memory mappings
    (HERE / "scaling.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = [
        "| envs/update | runs | env steps/s (all runs) | time per run-update (× 1 run) | compile s "
        "| peak RSS MiB |",
        "|---|---|---|---|---|---|",
    ]
    for envs in args.envs:
        part = [r for r in rows if r["envs_per_update"] == envs]
        for r in part:
            relative = r["seconds_per_run_update"] / part[0]["seconds_per_run_update"]
            lines.append(
                f"| {envs} | {r['runs']} | {r['env_steps_per_s']:,} | {relative:.2f} | {r['compile_s']} "
                f"| {r['peak_rss_mib']} |"
            )
    (HERE / "scaling.md").write_text("\n".join(lines) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), dpi=110)
    for envs in args.envs:
        part = [r for r in rows if r["envs_per_update"] == envs]
        runs = [r["runs"] for r in part]
        axes[0].plot(runs, [r["env_steps_per_s"] for r in part], marker="o", label=f"{envs} envs/update")
        base = part[0]["seconds_per_run_update"]
        axes[1].plot(
            runs, [r["seconds_per_run_update"] / base for r in part], marker="o", label=f"{envs} envs/update"
        )
    for ax, label in zip(axes, ("env steps / s (all runs)", "time per run-update (× 1 run)"), strict=True):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("vmapped runs")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{args.scenario}: IMPORT(β>0) training step, 2-core CPU")
    fig.tight_layout()
    fig.savefig(HERE / "scaling.png")


if __name__ == "__main__":
    main()
