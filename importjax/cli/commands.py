"""The `importjax` commands (sweep, reproduce, resume, report, plot, rollout): each parses its
flags, delegates and prints."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import jax
import tyro

import envs_jax
from envs_jax import FAMILIES
from envs_jax.core import split_index
from envs_jax.domains import describe_all
from importjax.cli.flags import (
    Run,
    RunFlags,
    parse_grid,
    parse_options,
    spec_from_file,
)
from importjax.cli.group import Group, GroupFlags
from importjax.cli.monitor import Monitor
from importjax.errors import SweepError
from importjax.io.directory import PARTIAL, RunDirectory, check_new, check_resumable, sweep_config
from importjax.io.files import write_atomic
from importjax.io.render import render_episodes
from importjax.io.report import (
    INTERVALS_FILE,
    curves_metric,
    env_title,
    has_intervals,
    intervals_markdown,
    metrics,
    plot_curves,
    plot_intervals,
    results_title,
    run_table,
    selected_cells,
    write_results,
)
from importjax.io.runner import RunOptions, recorded_checkpoint_lost, results_so_far, run_sweep
from importjax.io.trained import load
from importjax.paper.presets import PRESETS
from importjax.paper.reproduction import Reproduction, render_reproduction
from importjax.paper.reproduction import reproduce as run_reproduction
from importjax.sweeps.distributed import (
    primary,
    primary_value,
)
from importjax.sweeps.spec import FIELD_DOMAINS, SPEC_DEFAULTS, SweepSpec, check_positive_int
from importjax.sweeps.sweep import Sweep
from importjax.systems.config import GRID_DOMAINS
from importjax.systems.methods import METHODS


def _run(
    sweep: Sweep,
    out: Path,
    config: dict,
    resume: bool,
    flags: RunFlags,
    title: str,
    hint: str | None = "",
    extension: dict | None = None,
) -> None:
    """Run one sweep in its directory with the monitor its flags ask for."""
    monitor = Monitor(sweep.total_env_steps, title, out, flags.quiet, flags.tensorboard, flags.wandb, config)
    options = RunOptions(flags.checkpoint_every, monitor, title, hint)
    try:
        run_sweep(sweep, out, config, resume, options, extension)
    finally:
        monitor.close()


def _field_help(field: str, text: str):
    return tyro.conf.arg(help=f"{text}; {FIELD_DOMAINS[field].describe()}.")


METHOD_HELP = f"any of {' '.join(METHODS)}."
ENV_HELP = f"{', '.join(FAMILIES)}."
GRID_HELP = f"hyperparameter values as KEY=V1,V2 with KEY among: {describe_all(GRID_DOMAINS)}."
ENV_OPTION_HELP = "environment options as KEY=VALUE, by family: " + " | ".join(
    f"{name}: {describe_all(family.option_domains)}" for name, family in FAMILIES.items()
)


D = SPEC_DEFAULTS  # every spec flag's default is the spec's own (`importjax.sweep` shares them)


def sweep(
    env: Annotated[str, tyro.conf.arg(help=ENV_HELP)] = D["env"],
    env_option: Annotated[tuple[str, ...], tyro.conf.arg(help=ENV_OPTION_HELP)] = (),
    methods: Annotated[tuple[str, ...], tyro.conf.arg(help=METHOD_HELP)] = D["methods"],
    seeds: Annotated[int, _field_help("seeds", "independent seeds per configuration")] = D["seeds"],
    first_seed: Annotated[
        int, _field_help("first_seed", "the first seed: runs are keyed by FIRST_SEED, FIRST_SEED + 1, ...")
    ] = D["first_seed"],
    total_env_steps: Annotated[
        int, _field_help("total_env_steps", "budget of every run (π_μ's steps too)")
    ] = D["total_env_steps"],
    grid: Annotated[tuple[str, ...], tyro.conf.arg(help=GRID_HELP)] = (),
    eval_every: Annotated[
        int | None, _field_help("eval_every", "updates between evaluations (default: about 40 per run)")
    ] = D["eval_every"],
    eval_episodes: Annotated[
        int, _field_help("eval_episodes", "validation and test episodes per evaluation")
    ] = D["eval_episodes"],
    evals_per_chunk: Annotated[
        int,
        _field_help(
            "evals_per_chunk", "evaluation periods per compiled chunk (progress, checkpoints between)"
        ),
    ] = D["evals_per_chunk"],
    algorithm: str | None = D["algorithm"],
    test_curve: bool = D["test_curve"],
    config: Path | None = None,
    dump_config: bool = False,
    out: Path | None = None,
    resume: bool = False,
    run: Run = RunFlags(),
    group: Group = GroupFlags(),
) -> None:
    """Train and evaluate methods over seeds × a grid; write a run directory and print its table.

    Args:
        env: the environment family.
        env_option: environment options as KEY=VALUE (e.g. num_arms=10 rho=0.05 scenario=B).
        methods: the methods to train.
        grid: hyperparameter values.
        algorithm: a2c or reinforce (default: the family's, as in the paper: reinforce for the mazes).
        test_curve: play the test pool at every evaluation, for curves.png's test curve (default: only at
            each run's new best validation, where the selection reads it; the table is the same).
        config: the sweep spec from a .json, .toml or .yaml file (its keys are SweepSpec's fields, as
            --dump-config prints them); the flags above then stay unset.
        dump_config: print the sweep spec as JSON (the form --config reads) and exit.
        out: run directory (default runs/ENV-DATE-TIME); must not exist unless --resume.
        resume: continue the run in --out from its latest checkpoint.
    """
    group.join()
    flags = dict(
        env=env, env_options=parse_options(env_option, "--env-option"), methods=methods, seeds=seeds,
        first_seed=first_seed, total_env_steps=total_env_steps, grid=parse_grid(grid), eval_every=eval_every,
        eval_episodes=eval_episodes, evals_per_chunk=evals_per_chunk, algorithm=algorithm,
        test_curve=test_curve,
    )  # fmt: skip
    spec = SweepSpec(**flags) if config is None else spec_from_file(config, flags)
    if dump_config:
        print(json.dumps(spec.to_json(), indent=2))
        return
    check_positive_int("--checkpoint-every", run.checkpoint_every)
    document = sweep_config(spec, command="sweep")
    if out is None:  # in a group, process 0's time names the directory of every process
        started = primary_value(int(time.strftime("%Y%m%d%H%M%S")))  # runs/ENV-YYYYmmdd-HHMMSS
        out = Path("runs") / f"{spec.env}-{started // 10**6:08d}-{started % 10**6:06d}"
    out = check_resumable(out, document).path if resume else check_new(out)
    title = env_title({"name": spec.env, **spec.env_options})
    _run(Sweep.create(spec), out, document, resume, run, title)
    print_results(out)


def print_results(directory: Path) -> None:
    """A finished run's table and where it is (process 0 of a group only)."""
    if primary():
        print((directory / "table.md").read_text())
        print(f"results in {directory}/")


def reproduce(
    preset: Annotated[str, tyro.conf.Positional, tyro.conf.arg(help=f"one of {', '.join(PRESETS)}.")],
    budget: str = "quick",
    seeds: int = 3,
    eval_episodes: int | None = None,
    eval_every: int | None = None,
    test_curve: bool = False,
    out: Path | None = None,
    resume: bool = False,
    run: Run = RunFlags(),
    group: Group = GroupFlags(),
) -> None:
    """Rerun one of the paper's tables or figures; writes one run directory per setting and table.md.

    Args:
        preset: the table or figure.
        budget: quick (one configuration; minutes to an hour on 2 cores), paper (the paper's budget and
            grid; for the halfcheetah families, the comparison's), or a number of env steps (with the
            quick grid).
        seeds: seeds per configuration (the paper used 3).
        eval_episodes: validation and test episodes per evaluation (default: the preset's, the paper's
            100 for its tables).
        eval_every: model updates between evaluations (default: the preset's, the paper's 10 (its
            appendix C) for its tables).
        test_curve: play the test pool at every evaluation, for curves.png's test curve (default: only at
            each run's new best validation, where the selection reads it; the table is the same).
        out: output directory (default runs/PRESET-BUDGET).
        resume: continue an interrupted reproduction in --out.
    """
    group.join()
    reproduction = Reproduction(preset, budget, seeds, eval_episodes, eval_every, test_curve=test_curve)
    _reproduce(reproduction, out or Path("runs") / f"{preset}-{budget}", resume, run)


def _reproduce(reproduction: Reproduction, out: Path, resume: bool, flags: RunFlags) -> None:
    """`reproduce` (or `resume` of a reproduction) once the process group is joined."""
    check_positive_int("--checkpoint-every", flags.checkpoint_every)
    started = time.perf_counter()

    def run_setting(sweep, directory, config, again, options):
        _run(sweep, directory, config, again, flags, options.title, options.resume_hint)

    table = run_reproduction(reproduction, out, resume, run_setting=run_setting)
    if primary():
        print(table)
        print(f"{reproduction.preset} ({reproduction.budget}) took {time.perf_counter() - started:.0f} s; "
              f"results in {out}/")  # fmt: skip


def resume(
    directory: Annotated[Path, tyro.conf.Positional],
    total_env_steps: int | None = None,
    run: Run = RunFlags(),
    group: Group = GroupFlags(),
) -> None:
    """Continue an interrupted `sweep` or `reproduce` in DIRECTORY from its latest checkpoint, with the
    settings in its config.json (the same as repeating the original command with --resume); a finished
    sweep whose summary.json names an unreadable checkpoint computes it again from its newest readable one.

    Args:
        directory: the run (or reproduction) directory.
        total_env_steps: a larger budget for every run of a sweep, finished or not: it goes on from its
            latest checkpoint (exactly as a run made with that budget, where the old one ended at an
            evaluation), and the results at the old budget move to DIRECTORY/budget-OLD/.
    """
    group.join()
    check_positive_int("--checkpoint-every", run.checkpoint_every)
    saved = RunDirectory.load(directory)
    if saved.kind == "reproduction" and total_env_steps is None:
        _reproduce(Reproduction.of(saved), saved.path, True, run)
        return
    extension = None if total_env_steps is None else saved.extended(total_env_steps)
    if extension is None and saved.finished and not recorded_checkpoint_lost(saved):
        raise SweepError(
            f"directory: {str(directory)!r} has finished (summary.json); allowed: an unfinished run"
        )
    saved.check_group()
    spec = saved.spec if extension is None else SweepSpec.from_json(extension)
    title = saved.setting or env_title({"name": spec.env, **spec.env_options})
    _run(Sweep.create(spec), saved.path, extension or saved.config, True, run, title, extension=extension)
    print_results(saved.path)


def report(directory: Annotated[Path, tyro.conf.Positional]) -> None:
    """Re-render table.md of a run (or reproduction) directory from its summary.json files, and print it.

    A run that has not finished (interrupted, or still going) gets its results so far, from its latest
    checkpoint, written to DIRECTORY/partial/; the run itself is left as it is and can be resumed.
    """
    run = RunDirectory.load(directory)
    if run.kind == "reproduction":
        print(render_reproduction(run))
        return
    if not run.finished:
        result = results_so_far(run)
        if result is None:
            raise SweepError(f"directory: {str(directory)!r} has no checkpoint yet; allowed: a run with one")
        write_results(run.path / PARTIAL, result, run.setting)
        print((run.path / PARTIAL / "table.md").read_text())
        print(f"results so far in {run.path / PARTIAL}/")
        return
    summary, curves = run.summary(), run.curves()
    title = results_title(summary, curves, run.setting)
    table = run_table(summary, curves, run.setting)
    write_atomic(run.path / "table.md", table)
    print(table)
    if has_intervals(curves):  # from MIN_SEEDS seeds: each cell's interval and the verdicts
        cells = selected_cells(curves)
        intervals = intervals_markdown(cells, title)
        write_atomic(run.path / INTERVALS_FILE, intervals)
        plot_intervals(run.path / "intervals.png", cells, title)
        print(intervals)


def plot(
    directory: Annotated[Path, tyro.conf.Positional], metric: str | None = None, per_seed: bool = False
) -> None:
    """Re-render curves.png of a run directory (each setting of a reproduction) from its curves, or
    another metric's curves to curves-METRIC.png.

    Args:
        metric: test_return (a run made with --test-curve), val_return, or a diagnostic the records hold
            (entropy, grad_norm, critic_loss, train_return, loss, a loss term, informed_val_return, ...);
            default: curves.png's (test_return where recorded at every evaluation, else val_return).
        per_seed: one line per seed of each method's selected configuration instead of the mean ± std,
            to curves[-METRIC]-per-seed.png.
    """
    run = RunDirectory.load(directory)
    targets = run.settings() if run.kind == "reproduction" else [run]
    finished = [target for target in targets if target.finished]
    if not finished:
        raise SweepError(
            f"directory: {str(directory)!r} has no results yet; allowed: a finished run "
            "(`importjax report` writes an unfinished run's results so far)"
        )
    for target in finished:
        summary, curves = target.summary(), target.curves()
        shown = metric or curves_metric(curves)
        if shown not in metrics(curves):
            held = " (its test return only at new best validations: made without --test-curve)"
            raise SweepError(
                f"--metric: got {shown!r}, allowed: {', '.join(metrics(curves))}"
                + (held if shown == "test_return" else "")
            )
        title = results_title(summary, curves, target.setting)
        stem = "curves" if shown == curves_metric(curves) else f"curves-{shown}"
        path = target.path / (f"{stem}-per-seed.png" if per_seed else f"{stem}.png")
        plot_curves(path, summary, curves, title, shown, per_seed)
        print(f"wrote {path}")


def rollout(
    directory: Annotated[Path, tyro.conf.Positional],
    method: str = "import",
    seed: int = 0,
    config: str = "selected",
    episodes: int = 2,
    split: str = "test",
    out: Path | None = None,
) -> None:
    """Watch a trained policy: render episodes of it to a GIF (mazes, cartpole, acrobot, pendulum), a
    PNG strip (the bandit) or brax's HTML viewer (halfcheetah), each frame with the step, μ_t and the
    reward, a task change marked.

    Args:
        directory: a finished (or checkpointed) sweep directory, or one setting of a reproduction.
        method: the method whose policy acts.
        seed: which seed's run.
        config: "selected" (what the table reports) or a configuration's index.
        episodes: how many episodes, one after another.
        split: the tasks: test, val or train.
        out: the file (default DIRECTORY/rollout-METHOD-seedS, with the family's suffix).
    """
    run = load(directory)
    chosen: str | int = int(config) if config.removeprefix("-").isdigit() else config
    policy = run.policy(method, seed, chosen)
    env, params = envs_jax.make(run.spec.env, **run.spec.env_options)
    params = params.replace(split=split_index(split))
    path = out or run.path / f"rollout-{method}-seed{seed}"
    written = render_episodes(env, params, policy, jax.random.PRNGKey(seed), episodes, path, run.spec.env)
    print(f"wrote {written}")
