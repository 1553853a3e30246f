"""Tables and plots of results: table.md (ours beside the paper's), intervals.md (cells with their
bootstrap intervals, `sweeps.intervals`) and curves.png, and the results files a finished sweep writes
(curves.npz, table.md, intervals.md and intervals.png from `MIN_SEEDS` seeds, curves.png, summary.json)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import jax
import numpy as np

from importjax.io.curves import FILE as CURVES_FILE
from importjax.io.curves import write_curves
from importjax.io.files import write_atomic
from importjax.io.policies import FILE as POLICIES_FILE
from importjax.io.policies import write_policies
from importjax.io.summary import CHECKPOINT_FIELD, write_summary
from importjax.io.summary import FILE as SUMMARY_FILE
from importjax.sweeps.intervals import (
    CONFIDENCE,
    MIN_SEEDS,
    REPS,
    improvement_interval,
    mean_interval,
    verdict,
)
from importjax.sweeps.results import MethodResult, SweepResult, config_label
from importjax.sweeps.selection import smooth
from importjax.systems.methods import METHODS

SEED_STYLES = ("-", "--", ":", "-.")
INTERVALS_FILE = "intervals.md"
REFERENCE = "import"  # the method intervals.md compares every other with, where the run has it


def method_label(method: str) -> str:
    """A method's row label (its id if it is not a method of this version)."""
    return METHODS[method].label if method in METHODS else method


def method_order(methods: set[str]) -> list[str]:
    """Known methods in the registry's order, then any others by name."""
    return [m for m in METHODS if m in methods] + sorted(methods - set(METHODS))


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


def selected_cells(methods: dict[str, MethodResult]) -> dict[str, np.ndarray]:
    """Per method, each seed's test return at its best validation, in the selected configuration (the
    selection of summary.json); methods whose every configuration diverged are left out."""
    cells = {}
    for name, result in methods.items():
        selection = result.selection()
        if selection.best_config >= 0:
            cells[name] = selection.test_at_best_val[selection.best_config]
    return cells


def has_intervals(methods: dict[str, MethodResult]) -> bool:
    """Whether the run has seeds enough for intervals."""
    return any(result.test_return.shape[1] >= MIN_SEEDS for result in methods.values())


def intervals_markdown(cells: dict[str, np.ndarray], title: str = "", reference: str = REFERENCE) -> str:
    """Methods as rows: the mean over seeds [95 % interval]; beside it P(reference > method) [95 %
    interval] and the verdict it gives (reference ahead, level or behind)."""
    order = method_order(set(cells))
    reference = reference if reference in cells else order[0]
    label = method_label(reference)
    lines = [
        f"## {title}\n" if title else "",
        f"Mean over {max(len(v) for v in cells.values())} seeds of the test return at each seed's best "
        f"validation, [{CONFIDENCE:.0%} percentile interval of {REPS:,} stratified bootstrap resamples]; "
        f"P({label} > X) and its interval likewise; {label} ahead when that interval lies above 0.5, "
        "behind when below, level otherwise.\n",
        f"| Method | test return | P({label} > X) | {label} is |",
        "|---|---|---|---|",
    ]
    comparable = np.isfinite(cells[reference]).all()
    for method in order:
        scores = np.asarray(cells[method], float)
        cell = str(mean_interval(scores)) if np.isfinite(scores).all() else "diverged"
        if method == reference or not (comparable and np.isfinite(scores).all()):
            lines.append(f"| {method_label(method)} | {cell} | — | — |")
            continue
        improvement = improvement_interval(cells[reference], scores)
        lines.append(f"| {method_label(method)} | {cell} | {improvement} | {verdict(improvement)} |")
    return "\n".join(line for line in lines if line != "") + "\n"


def plot_intervals(path: Path, cells: dict[str, np.ndarray], title: str = "") -> None:
    """intervals.png: rliable's interval-estimate figure of the cells, their mean and IQM over seeds
    with 95 % bootstrap intervals, one row per method."""
    from matplotlib import pyplot
    from rliable import plot_utils

    from importjax.sweeps.intervals import iqm_interval

    order = [m for m in method_order(set(cells)) if np.isfinite(cells[m]).all()]
    estimates = {m: (mean_interval(cells[m]), iqm_interval(np.reshape(cells[m], (-1, 1)))) for m in order}
    labels = {m: method_label(m) for m in order}
    fig, _ = plot_utils.plot_interval_estimates(
        {labels[m]: np.array([e.point for e in estimates[m]]) for m in order},
        {labels[m]: np.array([[e.low for e in estimates[m]], [e.high for e in estimates[m]]]) for m in order},
        metric_names=["Mean", "IQM"],
        algorithms=[labels[m] for m in order],
        xlabel=f"test return{', ' + title if title else ''}",
        xlabel_y_coordinate=-0.45 / max(1, len(order) / 3),
    )
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    pyplot.close(fig)  # rliable draws on pyplot's figures: this one is not left open
    write_atomic(path, palette_png(buffer.getvalue()))


def metric_values(result: MethodResult, metric: str) -> np.ndarray | None:
    """(C, S, E) values of `metric`: `test_return`, `val_return` or a diagnostic; None if it has none."""
    if metric in ("test_return", "val_return"):
        return getattr(result, metric)
    return result.diagnostics.get(metric)


def metrics(methods: dict[str, MethodResult]) -> list[str]:
    """Every metric the records hold (the test return where it is a curve, `has_test_curve`)."""
    diagnostics = sorted({m for r in methods.values() for m in r.diagnostics})
    return [*(["test_return"] if has_test_curve(methods) else []), "val_return", *diagnostics]


def has_test_curve(methods: dict[str, MethodResult]) -> bool:
    """Whether every evaluation with a validation return holds its test return: a run made without
    `test_curve` holds it only at each run's new best validation, where the selection reads it."""
    return all(
        np.isfinite(r.test_return[r.valid & np.isfinite(r.val_return)]).all() for r in methods.values()
    )


def curves_metric(methods: dict[str, MethodResult]) -> str:
    """curves.png's metric: the test return where the records hold its curve, else the validation return."""
    return "test_return" if has_test_curve(methods) else "val_return"


def seed_series(
    summary: dict[str, Any], methods: dict[str, MethodResult], metric: str = "test_return"
) -> dict[str, list[np.ndarray]]:
    """Per method, each seed's (evaluations, 2) array of (env steps, `metric`) for its selected config,
    the evaluations that hold a finite value only."""
    series = {}
    for method, entry in summary["methods"].items():
        result = methods.get(method)
        if entry["best_config"] is None or result is None or metric_values(result, metric) is None:
            continue
        labels = [config_label(c) for c in result.configs]
        label = config_label(entry["best_config"])
        if label not in labels:
            continue
        c = labels.index(label)
        values = metric_values(result, metric)
        runs = [
            np.stack([result.env_steps[c, s][keep], values[c, s][keep]], 1)
            for s, valid in enumerate(result.valid[c])
            if (keep := valid & np.isfinite(values[c, s])).any()
        ]
        if runs:
            series[method] = runs
    return series


def best_curves(
    summary: dict[str, Any], methods: dict[str, MethodResult], metric: str = "test_return"
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per method, its selected config's curve of `metric`: (env_steps grid, mean, std) over seeds, each
    seed smoothed with a window of 11 and interpolated onto a common env-step grid."""
    curves = {}
    for method, series in seed_series(summary, methods, metric).items():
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


def plot_curves(
    path: Path, summary: dict[str, Any], methods: dict[str, MethodResult], title: str = "",
    metric: str = "test_return", per_seed: bool = False,
) -> None:  # fmt: skip
    """curves.png: `metric` (`curves_metric`'s) vs env steps, mean ± std over seeds, one line per method;
    with `per_seed`, one line per seed (smoothed as the mean is), so a seed that fails stands out."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # A figure of its own, not pyplot's: the process's backend (a notebook's inline one) stays as it is.
    fig = Figure(figsize=(6.4, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    if per_seed:
        for method, series in seed_series(summary, methods, metric).items():
            colour = None  # one colour per method, one line style per seed
            for seed, run in enumerate(series):
                style, label = SEED_STYLES[seed % len(SEED_STYLES)], f"{method_label(method)} seed {seed}"
                (line,) = ax.plot(run[:, 0], smooth(run[:, 1]), style, color=colour, lw=1, label=label)
                colour = line.get_color()
    else:
        for method, (x, mean, std) in best_curves(summary, methods, metric).items():
            style = "--" if method in METHODS and METHODS[method].reference else "-"
            (line,) = ax.plot(x, mean, style, label=method_label(method))
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(title or summary["env"].get("name", ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    write_atomic(path, palette_png(buffer.getvalue()))


def palette_png(png: bytes) -> bytes:
    """`png` with a 256-colour palette: a third of the bytes of matplotlib's RGBA, no visible change."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.open(io.BytesIO(png)).convert("RGB").quantize(256).save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def results_title(summary: dict[str, Any], methods: dict[str, MethodResult], name: str | None = None) -> str:
    """The title of a run's table.md and curves.png: `name` (a reproduction's setting) or the env, and,
    for results of an unfinished run, how far its slowest learning run (diverged ones aside) got."""
    title = name or env_title(summary["env"])
    diverged = {
        (method, config_label(config))
        for method, entry in summary["methods"].items()
        for config in entry["diverged_configs"]
    }
    reached = []
    for method, result in methods.items():
        if method in METHODS and not METHODS[method].learns:
            continue
        for c, config in enumerate(result.configs):
            if (method, config_label(config)) in diverged:
                continue
            for s, valid in enumerate(result.valid[c]):
                if valid.any():
                    reached.append(int(result.env_steps[c, s][valid].max()))
    total = summary["total_env_steps"]
    if reached and min(reached) < total:
        title += f", unfinished: {min(reached):,} of {total:,} env steps"
    return title


def run_table(summary: dict[str, Any], methods: dict[str, MethodResult], name: str | None = None) -> str:
    """A run's table.md, from its summary and records (`name`: a reproduction's setting)."""
    return table_markdown({results_title(summary, methods, name): summary})


def write_results(
    directory: Path, result: SweepResult, name: str | None = None, checkpoint: int | None = None
) -> dict[str, Any]:
    """curves.npz, table.md, curves.png, policies.npz (of a run in this process) and summary.json of a
    sweep's results; returns the summary. `checkpoint`: the checkpoint holding them (its chunk
    count), recorded in summary.json."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    if checkpoint is not None:
        summary[CHECKPOINT_FIELD] = checkpoint
    title = results_title(summary, result.methods, name)
    write_curves(directory / CURVES_FILE, result.methods)
    write_atomic(directory / "table.md", run_table(summary, result.methods, name))
    if has_intervals(result.methods):
        cells = selected_cells(result.methods)
        write_atomic(directory / INTERVALS_FILE, intervals_markdown(cells, title))
        plot_intervals(directory / "intervals.png", cells, title)
    plot_curves(directory / "curves.png", summary, result.methods, title, curves_metric(result.methods))
    if result.sweep is not None and jax.process_count() == 1:  # a group's are spread over processes
        write_policies(directory / POLICIES_FILE, result)
    write_summary(directory / SUMMARY_FILE, summary)  # last: summary.json marks a run finished
    return summary


def env_title(env: dict[str, Any]) -> str:
    options = ", ".join(f"{k}={v}" for k, v in env.items() if k != "name")
    return f"{env['name']} ({options})" if options else env["name"]
