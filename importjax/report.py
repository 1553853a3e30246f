"""Results files: curves.csv, summary.json, table.md and curves.png, all written atomically."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from importjax.methods import METHODS
from importjax.results import config_label
from importjax.selection import smooth

CURVE_COLUMNS = ("method", "config", "seed", "env_steps", "val_return", "test_return")


def method_label(method: str) -> str:
    """A method's row label (its id if it is not a method of this version)."""
    return METHODS[method].label if method in METHODS else method


def method_order(methods: set[str]) -> list[str]:
    """Known methods in the registry's order, then any others by name."""
    return [m for m in METHODS if m in methods] + sorted(methods - set(METHODS))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write to a temporary file beside `path`, then rename it over `path`."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, document: Any) -> None:
    write_atomic(path, json.dumps(document, indent=2, sort_keys=False) + "\n")


def curves_csv(rows: list[dict[str, Any]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def read_curves(path: Path) -> list[dict[str, Any]]:
    with open(path, newline="") as f:
        return [
            {
                **row,
                "seed": int(row["seed"]),
                "env_steps": int(row["env_steps"]),
                "val_return": float(row["val_return"]),
                "test_return": float(row["test_return"]),
            }
            for row in csv.DictReader(f)
        ]


def fmt(mean: float | None, std: float | None) -> str:
    if mean is None:
        return "diverged"
    return f"{mean:.2f}({std:.2f})"


def table_markdown(
    summaries: dict[str, dict[str, Any]],
    paper: dict[str, dict[str, list[float]]] | None = None,
    title: str = "",
) -> str:
    """Methods as rows, settings as columns, mean(std) over seeds; the paper's value beside ours."""
    settings = list(summaries)
    methods = method_order({m for s in summaries.values() for m in s["methods"]})
    columns = [(f"{name} ours", f"{name} paper") if paper else (name,) for name in settings]
    header = ["Method", *(c for pair in columns for c in pair)]
    lines = [f"## {title}\n" if title else "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method in methods:
        cells = [method_label(method)]
        for name in settings:
            entry = summaries[name]["methods"].get(method)
            cells.append(fmt(entry["test_return_mean"], entry["test_return_std"]) if entry else "—")
            if paper:
                value = paper.get(name, {}).get(method)
                cells.append(f"{value[0]:.2f}({value[1]:.2f})" if value else "—")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(line for line in lines if line != "") + "\n"


def best_curves(
    summary: dict[str, Any], rows: list[dict[str, Any]]
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per method, its selected config's test curve: (env_steps grid, mean, std) over seeds, each seed
    smoothed with a window of 11 and interpolated onto a common env-step grid."""
    curves = {}
    for method, entry in summary["methods"].items():
        if entry["best_config"] is None:
            continue
        label = config_label(entry["best_config"])
        seeds = {}
        for row in rows:
            if row["method"] == method and row["config"] == label:
                seeds.setdefault(row["seed"], []).append((row["env_steps"], row["test_return"]))
        if not seeds:
            continue
        series = [np.array(sorted(points)) for points in seeds.values()]
        if all(len(s) == 1 for s in series):  # a non-learning baseline: one value per seed
            values = np.array([s[0, 1] for s in series])
            grid = np.array([0.0, float(summary["total_env_steps"])])
            curves[method] = (grid, np.full(2, values.mean()), np.full(2, values.std()))
            continue
        end = min(s[-1, 0] for s in series)
        grid = np.linspace(max(s[0, 0] for s in series), end, 100)
        smoothed = np.stack([np.interp(grid, s[:, 0], smooth(s[:, 1])) for s in series])
        curves[method] = (grid, smoothed.mean(0), smoothed.std(0))
    return curves


def plot_curves(path: Path, summary: dict[str, Any], rows: list[dict[str, Any]], title: str = "") -> None:
    """curves.png: test return vs env steps, mean ± std over seeds, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for method, (x, mean, std) in best_curves(summary, rows).items():
        style = "--" if method in METHODS and METHODS[method].reference else "-"
        (line,) = ax.plot(x, mean, style, label=method_label(method))
        ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("test return")
    ax.set_title(title or summary["env"].get("name", ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    write_atomic(path, buffer.getvalue())


def results_title(summary: dict[str, Any], rows: list[dict[str, Any]], name: str | None = None) -> str:
    """The title of a run's table.md and curves.png: `name` (a reproduction's setting) or the env, and,
    for results of an unfinished run, how far its slowest learning run (diverged ones aside) got."""
    title = name or env_title(summary["env"])
    diverged = {
        (method, config_label(config))
        for method, entry in summary["methods"].items()
        for config in entry["diverged_configs"]
    }
    reached: dict[tuple, int] = {}
    for row in rows:
        learns = METHODS[row["method"]].learns if row["method"] in METHODS else True
        if learns and (row["method"], row["config"]) not in diverged:
            run = (row["method"], row["config"], row["seed"])
            reached[run] = max(reached.get(run, 0), row["env_steps"])
    total = summary["total_env_steps"]
    if reached and min(reached.values()) < total:
        title += f", unfinished: {min(reached.values()):,} of {total:,} env steps"
    return title


def write_results(directory: Path, result, name: str | None = None) -> dict[str, Any]:
    """curves.csv, table.md, curves.png and summary.json of a sweep's results; returns the summary."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    rows = result.curve_rows()
    title = results_title(summary, rows, name)
    write_atomic(directory / "curves.csv", curves_csv(rows))
    write_atomic(directory / "table.md", table_markdown({title: summary}))
    plot_curves(directory / "curves.png", summary, rows, title)
    write_json(directory / "summary.json", summary)  # last: summary.json marks a run finished
    return summary


def env_title(env: dict[str, Any]) -> str:
    options = ", ".join(f"{k}={v}" for k, v in env.items() if k != "name")
    return f"{env['name']} ({options})" if options else env["name"]
