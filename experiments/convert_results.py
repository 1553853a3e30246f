"""Convert every committed results directory to the current files: curves.csv to curves.npz (checked
lossless, record by record), and config.json to the form `RunDirectory.load` reads (a reproduction's
setting as its full sweep spec, a reproduction with its grid and evaluation interval).

`python experiments/convert_results.py [ROOT]` (default experiments/results); prints one line per change.
"""

import csv
import json
import sys
from pathlib import Path

import numpy as np

from importjax.io.curves import read_curves, write_curves
from importjax.io.report import results_title, table_markdown
from importjax.io.summary import read_summary
from importjax.paper.presets import PRESETS
from importjax.sweeps.results import MethodResult, config_label, parse_config_label
from importjax.systems.config import GRID_DOMAINS


def methods_from_csv(path: Path, summary: dict) -> dict[str, MethodResult]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    seeds, methods = summary["num_seeds"], {}
    for name in dict.fromkeys(row["method"] for row in rows):
        runs: dict[str, dict[int, list[dict]]] = {}
        for row in rows:
            if row["method"] == name:
                runs.setdefault(row["config"], {}).setdefault(int(row["seed"]), []).append(row)
        labels = list(runs)
        width = max(len(records) for by_seed in runs.values() for records in by_seed.values())
        shape = (len(labels), seeds, width)
        arrays = {f: np.zeros(shape) for f in ("env_steps", "val_return", "test_return")}
        valid = np.zeros(shape, bool)
        for c, label in enumerate(labels):
            for seed, records in runs[label].items():
                for e, record in enumerate(sorted(records, key=lambda r: int(r["env_steps"]))):
                    for f in arrays:
                        arrays[f][c, seed, e] = float(record[f])
                    valid[c, seed, e] = True
        entry = summary["methods"].get(name, {})
        diverged_labels = {config_label(c) for c in entry.get("diverged_configs", [])}
        diverged = np.array([[label in diverged_labels] * seeds for label in labels], bool).reshape(-1, seeds)
        configs = [parse_config_label(label) for label in labels]
        methods[name] = MethodResult(name, configs, valid=valid, diverged=diverged, **arrays)
    return methods


def records(methods: dict[str, MethodResult]) -> set[tuple]:
    return {
        (name, config_label(config), s, float(r.env_steps[c, s, e]), float(r.val_return[c, s, e]),
         float(r.test_return[c, s, e]))
        for name, r in methods.items()
        for c, config in enumerate(r.configs)
        for s in range(r.valid.shape[1])
        for e in np.flatnonzero(r.valid[c, s])
    }  # fmt: skip


def convert_curves(directory: Path) -> None:
    source = directory / "curves.csv"
    summary = read_summary(directory / "summary.json")
    methods = methods_from_csv(source, summary)
    write_curves(directory / "curves.npz", methods)
    back = read_curves(directory / "curves.npz")
    if records(back) != records(methods):
        raise SystemExit(f"{directory}: curves.npz does not hold curves.csv's records exactly")
    print(f"{directory}: curves.npz, {len(records(back))} records, {source.stat().st_size} -> "
          f"{(directory / 'curves.npz').stat().st_size} bytes")  # fmt: skip


def convert_config(directory: Path) -> None:
    path = directory / "config.json"
    config = json.loads(path.read_text())
    if config.get("command") == "reproduce" and "setting" not in config:
        preset = PRESETS[config["preset"]]
        settings_grid = next(
            (json.loads(p.read_text()).get("grid") for p in sorted(directory.glob("*/config.json"))), None
        )
        changed = {
            "eval_every": config.get("eval_every", 10),
            "grid": config.get("grid") or settings_grid or preset.budget(config["budget"])[1],
        }
        if all(config.get(k) == v for k, v in changed.items()):
            return
        order = ["command", "preset", "budget", "seeds", "eval_episodes", "eval_every", "grid"]
        full = {**config, **changed}
        path.write_text(json.dumps({**{k: full[k] for k in order}, **full}, indent=2) + "\n")
        print(f"{path}: records its grid and evaluation interval")
    elif "setting" in config and "total_env_steps" not in config:
        preset = PRESETS[config["preset"]]
        setting = next(s for s in preset.settings if s.name == config["setting"])
        grid = grid_run(directory)
        spec = preset.spec(setting, config["budget"], config["seeds"], config["eval_episodes"], None, grid)
        path.write_text(json.dumps({**config, "grid": grid, **spec.to_json()}, indent=2) + "\n")
        print(f"{path}: holds its sweep spec, grid {grid}")


def grid_run(directory: Path) -> dict[str, list]:
    """Every hyperparameter value the run's configurations (curves.csv's labels) hold, as a grid: a
    configuration file written before it recorded its grid trains those values again."""
    with (directory / "curves.csv").open(newline="") as f:
        configs = [
            parse_config_label(label) for label in dict.fromkeys(row["config"] for row in csv.DictReader(f))
        ]
    keys = sorted({k for c in configs for k in c if k in GRID_DOMAINS})
    return {k: sorted({c[k] for c in configs if k in c}) for k in keys}


def check_table(directory: Path) -> None:
    """table.md as `importjax report` renders it from summary.json and curves.npz."""
    table = directory / "table.md"
    if not (directory / "config.json").is_file() or not table.is_file():
        return  # not a run directory `importjax report` renders
    config = json.loads((directory / "config.json").read_text())
    summary = read_summary(directory / "summary.json")
    methods = read_curves(directory / "curves.npz")
    rendered = table_markdown({results_title(summary, methods, config.get("setting")): summary})
    if rendered != table.read_text():
        raise SystemExit(f"{table}: differs from what summary.json and curves.npz render")


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "experiments/results")
    for config in sorted(root.rglob("config.json")):
        convert_config(config.parent)
    for source in sorted(root.rglob("curves.csv")):
        convert_curves(source.parent)
        check_table(source.parent)


if __name__ == "__main__":
    main()
