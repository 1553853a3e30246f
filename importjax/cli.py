"""The `importjax` command: sweep, reproduce, report, plot."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import jax
import numpy as np
import tyro

from envs_jax import TaskOptionError
from importjax.presets import PRESETS
from importjax.report import env_title, plot_curves, read_curves, table_markdown, write_atomic, write_results
from importjax.runs import PARTIAL, prepare_directory, restore_partial, run_sweep
from importjax.sweep import Sweep, SweepError

USAGE_ERROR = 2


def parse_value(text: str) -> int | float | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_options(items: tuple[str, ...], field: str) -> dict[str, Any]:
    """KEY=VALUE pairs (numbers where they parse)."""
    options = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SweepError(f"{field}: got {item!r}, allowed: KEY=VALUE")
        options[key] = parse_value(value)
    return options


def parse_grid(items: tuple[str, ...]) -> dict[str, list[float]]:
    """KEY=V1,V2,... pairs of numbers."""
    grid = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key or not values:
            raise SweepError(f"--grid: got {item!r}, allowed: KEY=V1,V2,...")
        parsed = [parse_value(v) for v in values.split(",")]
        for v in parsed:
            if isinstance(v, str) or not math.isfinite(v):
                raise SweepError(f"grid.{key}: got {v!r}, allowed: finite numbers")
        grid[key] = parsed
    return grid


class Progress:
    """A tqdm bar over env steps with steps/s, ETA and the best validation score so far per method."""

    def __init__(self, total: int, label: str):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=label, unit="step", unit_scale=True, dynamic_ncols=True)

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        fractions, best = [], {}
        for name, run in sweep.group_runs:
            steps = np.asarray(run.state.env_steps)
            fractions.append(
                min(float(steps.min()) / sweep.total_env_steps, 1.0) if run.trainer.method.learns else 1.0
            )
            record = run.stacked()
            val = np.where(record.valid, record.val_return, -np.inf)
            if val.size and np.isfinite(val).any():
                best[name] = max(best.get(name, -np.inf), float(np.nanmax(val)))
        self.bar.n = int(np.mean(fractions) * self.bar.total)
        self.bar.set_postfix({k: f"{v:.1f}" for k, v in best.items()}, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


def method_scores(sweep: Sweep) -> dict[str, dict[str, float]]:
    """Per method: env steps reached (slowest run), best validation return so far, latest test return."""
    scores: dict[str, dict[str, float]] = {}
    for name, run in sweep.group_runs:
        record = run.stacked()
        entry = scores.setdefault(name, {"env_steps": np.inf, "best_val": -np.inf, "test": -np.inf})
        entry["env_steps"] = min(entry["env_steps"], float(np.asarray(run.state.env_steps).min()))
        val = np.where(record.valid, record.val_return, -np.inf)
        if val.size and np.isfinite(val).any():
            entry["best_val"] = max(entry["best_val"], float(np.nanmax(val)))
            entry["test"] = max(entry["test"], float(np.nanmean(record.test_return[:, -1])))
    return scores


class TensorBoard:
    """Scalars per method after every chunk: best validation return so far and latest test return."""

    def __init__(self, directory: Path):
        try:
            from tensorboardX import SummaryWriter
        except ImportError as error:
            raise SweepError(
                "--tensorboard: needs tensorboardX; allowed: pip install -e '.[tensorboard]'"
            ) from error
        self.writer = SummaryWriter(str(directory))

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        for name, entry in method_scores(sweep).items():
            if np.isfinite(entry["best_val"]):
                step = int(min(entry["env_steps"], sweep.total_env_steps))
                self.writer.add_scalar(f"{name}/best_val_return", entry["best_val"], step)
                self.writer.add_scalar(f"{name}/test_return", entry["test"], step)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def _run(
    sweep: Sweep,
    out: Path,
    config: dict,
    resume: bool,
    checkpoint_every: int,
    title: str,
    quiet: bool,
    tensorboard: bool,
):
    callbacks = ([] if quiet else [Progress(sweep.total_env_steps, title)]) + (
        [TensorBoard(out / "tensorboard")] if tensorboard else []
    )

    def progress(sweep, chunk, elapsed):
        for callback in callbacks:
            callback(sweep, chunk, elapsed)

    try:
        return run_sweep(sweep, out, config, resume, checkpoint_every, progress, title)
    finally:
        for callback in callbacks:
            callback.close()


def sweep(
    env: str = "bandit",
    env_option: tuple[str, ...] = (),
    methods: tuple[str, ...] = ("import", "rnn", "ucb"),
    seeds: int = 3,
    total_env_steps: int = 300_000,
    grid: tuple[str, ...] = (),
    eval_every: int | None = None,
    eval_episodes: int = 100,
    evals_per_chunk: int = 5,
    out: Path | None = None,
    resume: bool = False,
    checkpoint_every: int = 1,
    quiet: bool = False,
    tensorboard: bool = False,
) -> None:
    """Train and evaluate methods over seeds × a grid; write a run directory and print its table.

    Args:
        env: bandit, cartpole, cartpole-task, acrobot, maze2d or maze3d.
        env_option: environment options as KEY=VALUE (e.g. num_arms=10 rho=0.05 scenario=B).
        methods: any of ucb sw-ucb ts rnn ti import-b0 import informed.
        seeds: independent seeds per configuration.
        total_env_steps: budget of every run (π_μ's steps count too).
        grid: hyperparameter values as KEY=V1,V2 (lr entropy_coef critic_coef beta informed_fraction
            gamma ucb_c window hidden_size task_embedding_size episodes_per_update).
        eval_every: updates between evaluations (default: about 40 evaluations per run).
        eval_episodes: validation and test episodes per evaluation.
        evals_per_chunk: evaluation periods per compiled chunk (progress and checkpoints come between chunks).
        out: run directory (default runs/ENV-TIMESTAMP); must not exist unless --resume.
        resume: continue the run in --out from its latest checkpoint.
        checkpoint_every: chunks between checkpoints.
        quiet: no progress bar.
        tensorboard: also log per-method scalars to OUT/tensorboard (needs the tensorboard extra).
    """
    options = parse_options(env_option, "--env-option")
    grid_values = parse_grid(grid)
    run = Sweep.create(
        env, options, methods, seeds, total_env_steps, grid_values, eval_every, eval_episodes, evals_per_chunk
    )
    config = {
        "command": "sweep",
        "env": env,
        "env_options": options,
        "methods": list(methods),
        "seeds": seeds,
        "total_env_steps": total_env_steps,
        "grid": grid_values,
        "eval_every": eval_every,
        "eval_episodes": eval_episodes,
        "evals_per_chunk": evals_per_chunk,
    }
    _check_positive("checkpoint_every", checkpoint_every)
    out = prepare_directory(out or Path("runs") / f"{env}-{time.strftime('%Y%m%d-%H%M%S')}", config, resume)
    _run(run, out, config, resume, checkpoint_every, env_title({"name": env, **options}), quiet, tensorboard)
    print((out / "table.md").read_text())
    print(f"results in {out}/")


def reproduce(
    preset: Annotated[str, tyro.conf.Positional],
    budget: str = "quick",
    seeds: int = 3,
    eval_episodes: int = 100,
    out: Path | None = None,
    resume: bool = False,
    checkpoint_every: int = 1,
    quiet: bool = False,
    tensorboard: bool = False,
) -> None:
    """Rerun one of the paper's tables or figures; writes one run directory per setting and table.md.

    Args:
        preset: table1 (bandits), table2 (cartpole), table3 (acrobot), table4 (cartpole-task),
            maze2d-a, maze2d-b, maze3d-a, maze3d-b.
        budget: quick (minutes on 2 cores, one configuration), paper (the paper's budget and grid),
            or a number
            of env steps (with the quick grid).
        seeds: seeds per configuration (the paper used 3).
        eval_episodes: validation and test episodes per evaluation.
        out: output directory (default runs/PRESET-BUDGET).
        resume: continue an interrupted reproduction in --out.
        checkpoint_every: chunks between checkpoints.
        quiet: no progress bar.
        tensorboard: also log per-method scalars to OUT/SETTING/tensorboard (needs the tensorboard extra).
    """
    if preset not in PRESETS:
        raise SweepError(f"preset: got {preset!r}, allowed: {', '.join(PRESETS)}")
    if budget not in ("quick", "paper") and not (budget.isdigit() and int(budget) > 0):
        raise SweepError(f"--budget: got {budget!r}, allowed: quick, paper or a positive number of env steps")
    spec = PRESETS[preset]
    config = {
        "command": "reproduce",
        "preset": preset,
        "budget": budget,
        "seeds": seeds,
        "eval_episodes": eval_episodes,
    }

    def setting_config(setting) -> dict[str, Any]:
        return {**config, "setting": setting.name, "env": setting.env, "env_options": setting.options}

    for setting in spec.settings:  # every setting is validated before anything runs
        planned_sweep(setting_config(setting))
    _check_positive("checkpoint_every", checkpoint_every)
    out = prepare_directory(out or Path("runs") / f"{preset}-{budget}", config, resume)
    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        write_atomic(out / "config.json", json.dumps(config, indent=2) + "\n")
    started = time.perf_counter()
    for setting in spec.settings:
        directory = out / slug(setting.name)
        if (directory / "summary.json").is_file():
            continue  # finished before an interruption
        _run(
            planned_sweep(setting_config(setting)),
            directory,
            setting_config(setting),
            resume and directory.exists(),
            checkpoint_every,
            setting.name,
            quiet,
            tensorboard,
        )
        # Free this setting's compiled programs: XLA's CPU JIT keeps memory mappings per executable,
        # and a whole table's worth of them exhausts the process's map count.
        jax.clear_caches()
    table = render_reproduction(out, preset)
    print(table)
    print(f"{preset} ({budget}) took {time.perf_counter() - started:.0f} s; results in {out}/")


def planned_sweep(config: dict[str, Any]) -> Sweep:
    """The sweep a run directory's config.json describes (a `sweep` run, or one setting of `reproduce`)."""
    if config["command"] == "sweep":
        keys = ("env", "env_options", "methods", "seeds", "total_env_steps", "grid", "eval_every")
        return Sweep.create(
            *(config[k] for k in keys),
            eval_episodes=config["eval_episodes"],
            evals_per_chunk=config["evals_per_chunk"],
        )
    spec = PRESETS[config["preset"]]
    setting = next(s for s in spec.settings if s.name == config["setting"])
    total_env_steps, grid = spec.budget(config["budget"])
    return Sweep.create(
        setting.env,
        setting.options,
        spec.methods,
        config["seeds"],
        total_env_steps,
        grid,
        eval_episodes=config["eval_episodes"],
    )


def slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "_" for c in name).strip("_")


def render_reproduction(out: Path, preset: str) -> str:
    spec = PRESETS[preset]
    summaries, paper = {}, {}
    for setting in spec.settings:
        path = out / slug(setting.name) / "summary.json"
        if path.is_file():
            summaries[setting.name] = json.loads(path.read_text())
            paper[setting.name] = setting.paper
    table = table_markdown(summaries, paper if any(paper.values()) else None, spec.title)
    write_atomic(out / "table.md", table)
    return table


def report(directory: Annotated[Path, tyro.conf.Positional]) -> None:
    """Re-render table.md of a run (or reproduction) directory from its summary.json files, and print it.

    A run that has not finished (interrupted, or still going) gets its results so far, from its latest
    checkpoint, written to DIRECTORY/partial/; the run itself is left as it is and can be resumed.
    """
    config = _read_config(directory)
    if config.get("command") == "reproduce" and "setting" not in config:
        print(render_reproduction(directory, config["preset"]))
        return
    if not (directory / "summary.json").is_file():
        sweep = planned_sweep(config)
        chunks = restore_partial(directory, sweep)
        if chunks == 0:
            raise SweepError(f"directory: {str(directory)!r} has no checkpoint yet; allowed: a run with one")
        reached = min(int(np.asarray(run.state.env_steps).min()) for _, run in sweep.group_runs)
        name = config.get("setting") or env_title({"name": config["env"], **config["env_options"]})
        title = f"{name}, unfinished: {reached:,} of {sweep.total_env_steps:,} env steps"
        write_results(directory / PARTIAL, sweep.result(), title)
        print((directory / PARTIAL / "table.md").read_text())
        print(f"results so far in {directory / PARTIAL}/")
        return
    summary = json.loads((directory / "summary.json").read_text())
    table = table_markdown({env_title(summary["env"]): summary})
    write_atomic(directory / "table.md", table)
    print(table)


def plot(directory: Annotated[Path, tyro.conf.Positional]) -> None:
    """Re-render curves.png of a run directory (each setting of a reproduction) from curves.csv."""
    config = _read_config(directory)
    targets = (
        [directory / slug(s.name) for s in PRESETS[config["preset"]].settings]
        if config.get("command") == "reproduce"
        else [directory]
    )
    for target in targets:
        if (target / "summary.json").is_file():
            summary = json.loads((target / "summary.json").read_text())
            plot_curves(
                target / "curves.png", summary, read_curves(target / "curves.csv"), env_title(summary["env"])
            )
            print(f"wrote {target / 'curves.png'}")


def _read_config(directory: Path) -> dict:
    path = Path(directory) / "config.json"
    if not path.is_file():
        raise SweepError(f"directory: {str(directory)!r} holds no config.json; allowed: a run directory")
    return json.loads(path.read_text())


def _check_positive(name: str, value: int) -> None:
    if value < 1:
        raise SweepError(f"--{name.replace('_', '-')}: got {value!r}, allowed: an integer >= 1")


def enable_compilation_cache() -> None:
    """Compiled programs persist across invocations (a rerun or resume skips most compile time)."""
    cache = Path.home() / ".cache" / "importjax" / "xla"
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def main(argv: list[str] | None = None) -> None:
    enable_compilation_cache()
    commands = {"sweep": sweep, "reproduce": reproduce, "report": report, "plot": plot}
    try:
        tyro.extras.subcommand_cli_from_dict(commands, prog="importjax", args=argv)
    except (SweepError, TaskOptionError) as error:
        print(f"importjax: error: {error}", file=sys.stderr)
        raise SystemExit(USAGE_ERROR) from None


if __name__ == "__main__":
    main()
