"""One table and one figure for methods trained in separate runs of one env:
`python -m experiments.merge_runs OUT DIR...` writes OUT/table.md, OUT/curves.png and OUT/sources.md,
and the merged OUT/summary.json and OUT/curves.npz.

Each DIR is a finished run directory (summary.json, curves.npz) of the same env and options; each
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
import dataclasses
from pathlib import Path

import numpy as np

from importjax.io.curves import read_curves, write_curves
from importjax.io.files import write_atomic, write_json
from importjax.io.report import method_label, plot_curves, results_title, table_markdown
from importjax.io.summary import read_summary
from importjax.sweeps.results import MethodResult, SweepResult, config_label


def until(directory: Path, result: MethodResult, env_steps: int) -> MethodResult:
    """A method's records as if each run had stopped at its first evaluation at or past `env_steps`."""
    past = result.valid & (result.env_steps >= env_steps)
    short = np.argwhere(result.valid.any(-1) & ~past.any(-1))
    if len(short):
        (c, s) = short[0]
        label = config_label(result.configs[c])
        raise SystemExit(
            f"merge_runs.py: error: {directory}: {result.method} seed {s} ({label}) has not reached "
            f"--until {env_steps:,} env steps"
        )
    stop = np.where(past, result.env_steps, np.inf).min(-1, keepdims=True)
    return dataclasses.replace(result, valid=result.valid & (result.env_steps <= stop))


def pooled(first: MethodResult, second: MethodResult) -> MethodResult:
    """One method's configurations from two runs side by side (evaluations padded to the longer)."""
    width = max(first.valid.shape[-1], second.valid.shape[-1])

    def padded(array: np.ndarray) -> np.ndarray:
        return np.pad(array, [(0, 0), (0, 0), (0, width - array.shape[-1])])

    fields = {
        f: np.concatenate([padded(getattr(first, f)), padded(getattr(second, f))])
        for f in ("env_steps", "val_return", "test_return", "valid")
    }
    diverged = np.concatenate([first.diverged, second.diverged])
    return MethodResult(first.method, [*first.configs, *second.configs], diverged=diverged, **fields)


def reselected(summary: dict, methods: dict[str, MethodResult], names: set[str], env_steps: int) -> None:
    """Make the paper's selection again for `names`, in place."""
    chosen = {name: methods[name] for name in names}
    again = SweepResult(summary["env"], env_steps, summary["num_seeds"], chosen).summary()["methods"]
    summary["methods"].update(again)


def merge(
    directories: list[Path], env_steps: int | None = None, pool: bool = False
) -> tuple[dict, dict[str, MethodResult], list[str]]:
    """The merged summary, records and one sources line per method and directory; refuses mixed envs,
    and a method trained in two of the directories unless `pool`."""
    summary: dict | None = None
    methods: dict[str, MethodResult] = {}
    sources: list[str] = []
    pooled_names: set[str] = set()
    for directory in directories:
        part, records = read_summary(directory / "summary.json"), read_curves(directory / "curves.npz")
        if env_steps is not None:
            records = {name: until(directory, result, env_steps) for name, result in records.items()}
            part = {**part, "total_env_steps": env_steps}
            reselected(part, records, set(records), env_steps)
        if summary is None:
            summary = {**part, "methods": {}}
        elif part["env"] != summary["env"]:
            raise SystemExit(f"merge_runs.py: error: {directory}: env {part['env']} is not {summary['env']}")
        for method, entry in part["methods"].items():
            if method in summary["methods"]:
                if not pool:
                    raise SystemExit(f"merge_runs.py: error: {directory}: {method!r} is in two directories")
                seen = {config_label(c) for c in methods[method].configs}
                shared = seen & {config_label(c) for c in records[method].configs}
                if shared:
                    raise SystemExit(
                        f"merge_runs.py: error: {directory}: {method!r} configuration {sorted(shared)[0]} "
                        "is in two directories"
                    )
                pooled_names.add(method)
                methods[method] = pooled(methods[method], records[method])
            else:
                methods[method] = records[method]
            summary["methods"][method] = entry
            sources.append(f"| {method_label(method)} | `{directory}` | {part['total_env_steps']:,} |")
        summary["total_env_steps"] = max(summary["total_env_steps"], part["total_env_steps"])
        summary["num_seeds"] = max(summary["num_seeds"], part["num_seeds"])
    if pooled_names:
        reselected(summary, methods, pooled_names, summary["total_env_steps"])
    return summary, methods, sources


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("directories", type=Path, nargs="+")
    parser.add_argument("--until", type=int, metavar="ENV_STEPS", help="compare at this common budget")
    parser.add_argument(
        "--pool", action="store_true", help="select again over a method's configurations in all DIRs"
    )
    args = parser.parse_args()
    summary, methods, sources = merge(args.directories, args.until, args.pool)
    title = results_title(summary, methods)
    if args.until is not None:
        title += f", at {args.until:,} env steps per run"
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "summary.json", summary)
    write_curves(args.out / "curves.npz", methods)
    write_atomic(args.out / "table.md", table_markdown({title: summary}))
    plot_curves(args.out / "curves.png", summary, methods, title)
    header = "| method | run directory | env steps per run |\n|---|---|---|\n"
    write_atomic(args.out / "sources.md", header + "\n".join(sources) + "\n")
    print((args.out / "table.md").read_text(), end="")


if __name__ == "__main__":
    main()
