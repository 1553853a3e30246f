"""The `importjax` command: sweep, reproduce, resume, report, plot. It parses, prints and delegates."""

from __future__ import annotations

import functools
import io
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import tyro

from envs_jax import FAMILIES
from envs_jax.domains import DomainError, describe_all
from importjax.cli.flags import (
    Run,
    RunFlags,
    check_given_once,
    one_line,
    parse_grid,
    parse_options,
)
from importjax.cli.group import Group, GroupFlags
from importjax.cli.monitor import Monitor
from importjax.io.directory import PARTIAL, RunDirectory, check_new, check_resumable, sweep_config
from importjax.io.files import WRITE_FAILED_EXIT, WriteError, write_atomic
from importjax.io.report import env_title, plot_curves, results_title, table_markdown, write_results
from importjax.io.runner import RunOptions, results_so_far, run_sweep
from importjax.paper.presets import PRESETS
from importjax.paper.reproduction import Reproduction, render_reproduction
from importjax.paper.reproduction import reproduce as run_reproduction
from importjax.sweeps.backend import configure_cpu_runtime
from importjax.sweeps.distributed import (
    PEER_LOST_EXIT,
    PeerLostError,
    ProcessGroupError,
    leave,
    primary,
    primary_value,
)
from importjax.sweeps.spec import FIELD_DOMAINS, SweepError, SweepSpec, check_positive_int
from importjax.sweeps.sweep import Sweep
from importjax.systems.config import GRID_DOMAINS
from importjax.systems.methods import METHODS

USAGE_ERROR = 2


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
    monitor = Monitor(sweep.total_env_steps, title, out, flags.quiet, flags.tensorboard)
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


def sweep(
    env: Annotated[str, tyro.conf.arg(help=ENV_HELP)] = "bandit",
    env_option: Annotated[tuple[str, ...], tyro.conf.arg(help=ENV_OPTION_HELP)] = (),
    methods: Annotated[tuple[str, ...], tyro.conf.arg(help=METHOD_HELP)] = ("import", "rnn", "ucb"),
    seeds: Annotated[int, _field_help("seeds", "independent seeds per configuration")] = 3,
    total_env_steps: Annotated[
        int, _field_help("total_env_steps", "budget of every run (π_μ's steps too)")
    ] = 300_000,
    grid: Annotated[tuple[str, ...], tyro.conf.arg(help=GRID_HELP)] = (),
    eval_every: Annotated[
        int | None, _field_help("eval_every", "updates between evaluations (default: about 40 per run)")
    ] = None,
    eval_episodes: Annotated[
        int, _field_help("eval_episodes", "validation and test episodes per evaluation")
    ] = 100,
    evals_per_chunk: Annotated[
        int,
        _field_help(
            "evals_per_chunk", "evaluation periods per compiled chunk (progress, checkpoints between)"
        ),
    ] = 5,
    algorithm: str | None = None,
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
        out: run directory (default runs/ENV-TIMESTAMP); must not exist unless --resume.
        resume: continue the run in --out from its latest checkpoint.
    """
    group.join()
    spec = SweepSpec(
        env=env,
        env_options=parse_options(env_option, "--env-option"),
        methods=methods,
        seeds=seeds,
        total_env_steps=total_env_steps,
        grid=parse_grid(grid),
        eval_every=eval_every,
        eval_episodes=eval_episodes,
        evals_per_chunk=evals_per_chunk,
        algorithm=algorithm,
    )
    check_positive_int("--checkpoint-every", run.checkpoint_every)
    config = sweep_config(spec, command="sweep")
    if out is None:  # in a group, process 0's time names the directory of every process
        started = primary_value(int(time.strftime("%Y%m%d%H%M%S")))  # runs/ENV-YYYYmmdd-HHMMSS
        out = Path("runs") / f"{env}-{started // 10**6:08d}-{started % 10**6:06d}"
    out = check_resumable(out, config).path if resume else check_new(out)
    title = env_title({"name": env, **spec.env_options})
    _run(Sweep.create(spec), out, config, resume, run, title)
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
    out: Path | None = None,
    resume: bool = False,
    run: Run = RunFlags(),
    group: Group = GroupFlags(),
) -> None:
    """Rerun one of the paper's tables or figures; writes one run directory per setting and table.md.

    Args:
        preset: the table or figure.
        budget: quick (one configuration; minutes to an hour on 2 cores, halfcheetah-vel about 1.5 h),
            paper (the paper's budget and grid), or a number of env steps (with the quick grid).
        seeds: seeds per configuration (the paper used 3).
        eval_episodes: validation and test episodes per evaluation (default: the preset's, the paper's
            100 for its tables).
        eval_every: model updates between evaluations (default: the preset's, the paper's 10 (its
            appendix C) for its tables).
        out: output directory (default runs/PRESET-BUDGET).
        resume: continue an interrupted reproduction in --out.
    """
    group.join()
    reproduction = Reproduction(preset, budget, seeds, eval_episodes, eval_every)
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
    settings in its config.json (the same as repeating the original command with --resume).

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
    if extension is None and saved.finished:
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
    summary = run.summary()
    table = table_markdown({results_title(summary, run.curves(), run.setting): summary})
    write_atomic(run.path / "table.md", table)
    print(table)


def plot(directory: Annotated[Path, tyro.conf.Positional]) -> None:
    """Re-render curves.png of a run directory (each setting of a reproduction) from its curves."""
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
        plot_curves(
            target.path / "curves.png", summary, curves, results_title(summary, curves, target.setting)
        )
        print(f"wrote {target.path / 'curves.png'}")


def enable_compilation_cache() -> None:
    """Compiled programs persist across invocations (a rerun or resume skips most compile time), in
    ~/.cache/importjax/xla unless jax's own cache is configured already (`JAX_COMPILATION_CACHE_DIR`,
    or a caller's `jax.config`), which is then left as it is."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return
    cache = Path.home() / ".cache" / "importjax" / "xla"
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def main(argv: list[str] | None = None) -> None:
    configure_cpu_runtime()
    enable_compilation_cache()
    # A scheduler's SIGTERM unwinds like an exception, so a run stopped before its first checkpoint is
    # removed and a later one says how to resume.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    stderr, parsing = sys.stderr, io.StringIO()

    def after_parsing(command: Callable) -> Callable:
        @functools.wraps(command)
        def run(*args: Any, **kwargs: Any) -> None:
            sys.stderr = stderr  # the arguments parsed: what follows writes to the real stderr
            command(*args, **kwargs)

        return run

    commands = {"sweep": sweep, "reproduce": reproduce, "resume": resume, "report": report, "plot": plot}
    try:
        check_given_once(sys.argv[1:] if argv is None else argv)
        sys.stderr = parsing  # tyro's usage errors are boxed over many lines: keep them for one_line
        try:
            tyro.extras.subcommand_cli_from_dict(
                {name: after_parsing(command) for name, command in commands.items()},
                prog="importjax",
                args=argv,
            )
        except SystemExit as exit_info:
            if sys.stderr is parsing and exit_info.code not in (0, None) and parsing.getvalue().strip():
                print(one_line(parsing.getvalue()), file=stderr)
                raise SystemExit(USAGE_ERROR) from None
            raise
        finally:
            sys.stderr = stderr
    except (DomainError, ProcessGroupError) as error:
        print(f"importjax: error: {error}", file=sys.stderr)
        exit_with(USAGE_ERROR)
    except (PeerLostError, WriteError) as error:  # exit codes: docs/architecture.md
        print(f"importjax: error: {error}", file=sys.stderr)
        status = PEER_LOST_EXIT if isinstance(error, PeerLostError) else WRITE_FAILED_EXIT
        exit_with(status, at_once=getattr(error, "background", False))  # a failed save's threads print
    except KeyboardInterrupt:
        print("importjax: interrupted", file=sys.stderr)
        exit_with(130)
    except SystemExit as exit_info:
        if exit_info.code not in (0, None):
            exit_with(exit_info.code if isinstance(exit_info.code, int) else 1)
        raise
    except Exception:
        import jax

        if jax.distributed.is_initialized():  # a member of a group leaves at once (see `exit_with`)
            traceback.print_exc()
            leave(1)
        raise


def exit_with(status: int, at_once: bool = False) -> None:
    """Exit with `status`; a member of a process group, or `at_once`, leaves now (`distributed.leave`)."""
    import jax

    if at_once or jax.distributed.is_initialized():
        leave(status)
    raise SystemExit(status) from None


if __name__ == "__main__":
    main()
