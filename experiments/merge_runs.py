"""One table and one figure for methods trained in separate runs of one env:
`python experiments/merge_runs.py OUT DIR...` writes OUT/table.md, OUT/curves.png and OUT/sources.md,
and the merged OUT/summary.json and OUT/curves.csv that `import_cells.py` reads.

Each DIR is a finished run directory (summary.json, curves.csv) of the same env and options; each
method is taken from the one DIR that trained it. Every method keeps its own selected configuration
and its own budget: the figure's x axis reaches the longest one, and sources.md lists each method's
directory and budget.

`--until S` compares the methods at a common budget: each run keeps its evaluations up to the first
one at or past S env steps and the paper's selection is made again on them, so a run still going (its
`partial/` results) can stand beside finished ones. A run that has not reached S is refused.

`--pool` lets a method be in several DIRs, each with other configurations (e.g. one η per run): its
configurations are pooled and the paper's selection (best mean over seeds of the best validation) is
made again over all of them, as if one run had trained the whole grid. A configuration in two DIRs is
refused.
"""

import argparse
import json
from pathlib import Path

from importjax.io.report import (
    curves_csv,
    method_label,
    plot_curves,
    read_curves,
    results_title,
    table_markdown,
    write_atomic,
    write_json,
)
from importjax.sweeps.results import SweepResult, config_label, method_result_from_rows


def until(directory: Path, part: dict, rows: list[dict], env_steps: int) -> tuple[dict, list[dict]]:
    """A run's summary and curve rows as if it had stopped at its first evaluation at or past
    `env_steps` env steps."""
    stops: dict[tuple, float] = {}
    for row in rows:
        run = (row["method"], row["config"], row["seed"])
        past = row["env_steps"] if row["env_steps"] >= env_steps else float("inf")
        stops[run] = min(stops.get(run, past), past)
    for (method, config, seed), stop in stops.items():
        if stop == float("inf"):
            raise SystemExit(
                f"merge_runs.py: error: {directory}: {method} seed {seed} ({config}) has not reached "
                f"--until {env_steps:,} env steps"
            )
    rows = [row for row in rows if row["env_steps"] <= stops[row["method"], row["config"], row["seed"]]]
    methods = {}
    for method, entry in part["methods"].items():
        diverged = {config_label(config) for config in entry["diverged_configs"]}
        methods[method] = method_result_from_rows(method, rows, part["num_seeds"], diverged)
    return SweepResult(part["env"], env_steps, part["num_seeds"], methods).summary(), rows


def merge(
    directories: list[Path], env_steps: int | None = None, pool: bool = False
) -> tuple[dict, list[dict], list[str]]:
    """The merged summary, curve rows and one sources line per method and directory; refuses mixed
    envs, and a method trained in two of the directories unless `pool`."""
    summary: dict | None = None
    rows: list[dict] = []
    sources: list[str] = []
    pooled: set[str] = set()
    for directory in directories:
        part = json.loads((directory / "summary.json").read_text())
        part_rows = read_curves(directory / "curves.csv")
        if env_steps is not None:
            part, part_rows = until(directory, part, part_rows, env_steps)
        if summary is None:
            summary = {**part, "methods": {}}
        elif part["env"] != summary["env"]:
            raise SystemExit(f"merge_runs.py: error: {directory}: env {part['env']} is not {summary['env']}")
        for method, entry in part["methods"].items():
            if method in summary["methods"]:
                if not pool:
                    raise SystemExit(f"merge_runs.py: error: {directory}: {method!r} is in two directories")
                seen = {row["config"] for row in rows if row["method"] == method}
                shared = seen & {row["config"] for row in part_rows if row["method"] == method}
                if shared:
                    raise SystemExit(
                        f"merge_runs.py: error: {directory}: {method!r} configuration {sorted(shared)[0]} "
                        "is in two directories"
                    )
                pooled.add(method)
                diverged = summary["methods"][method]["diverged_configs"] + entry["diverged_configs"]
                entry = {**entry, "diverged_configs": diverged}
            summary["methods"][method] = entry
            sources.append(f"| {method_label(method)} | `{directory}` | {part['total_env_steps']:,} |")
        summary["total_env_steps"] = max(summary["total_env_steps"], part["total_env_steps"])
        summary["num_seeds"] = max(summary["num_seeds"], part["num_seeds"])
        rows += part_rows
    if pooled:
        methods = {}
        for method, entry in summary["methods"].items():
            if method in pooled:
                diverged = {config_label(config) for config in entry["diverged_configs"]}
                methods[method] = method_result_from_rows(method, rows, summary["num_seeds"], diverged)
        reselected = SweepResult(summary["env"], summary["total_env_steps"], summary["num_seeds"], methods)
        summary["methods"].update(reselected.summary()["methods"])
    return summary, rows, sources


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("directories", type=Path, nargs="+")
    parser.add_argument("--until", type=int, metavar="ENV_STEPS", help="compare at this common budget")
    parser.add_argument(
        "--pool", action="store_true", help="select again over a method's configurations in all DIRs"
    )
    args = parser.parse_args()
    summary, rows, sources = merge(args.directories, args.until, args.pool)
    title = results_title(summary, rows)
    if args.until is not None:
        title += f", at {args.until:,} env steps per run"
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "summary.json", summary)
    write_atomic(args.out / "curves.csv", curves_csv(rows))
    write_atomic(args.out / "table.md", table_markdown({title: summary}))
    plot_curves(args.out / "curves.png", summary, rows, title)
    header = "| method | run directory | env steps per run |\n|---|---|---|\n"
    write_atomic(args.out / "sources.md", header + "\n".join(sources) + "\n")
    print((args.out / "table.md").read_text(), end="")


if __name__ == "__main__":
    main()
