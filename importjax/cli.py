"""The `importjax` command: sweep, reproduce, resume, report, plot. It parses, prints and delegates."""

from __future__ import annotations

import dataclasses
import functools
import io
import math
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
from importjax.config import GRID_DOMAINS
from importjax.distributed import (
    PEER_LOST_EXIT,
    PeerLostError,
    ProcessGroup,
    ProcessGroupError,
    leave,
    primary,
    primary_value,
)
from importjax.execution import configure_cpu_runtime
from importjax.methods import METHODS
from importjax.presets import PRESETS
from importjax.report import (
    env_title,
    plot_curves,
    results_title,
    table_markdown,
    write_atomic,
    write_results,
)
from importjax.reproduction import render_reproduction, slug
from importjax.reproduction import reproduce as run_reproduction
from importjax.runs import (
    PARTIAL,
    extended_config,
    prepare_directory,
    read_config,
    read_curves_file,
    read_reproduction,
    read_spec,
    read_summary,
    restore_partial,
    run_sweep,
    sweep_config,
)
from importjax.spec import FIELD_DOMAINS, SweepError, SweepSpec, check_positive_int
from importjax.sweeps import Sweep

USAGE_ERROR = 2


@dataclasses.dataclass(frozen=True)
class GroupFlags:
    """Several processes (one per host, or several on one host) as one `jax.distributed` group: every
    process runs the same command, the runs are spread over all their devices, process 0 writes --out
    (a directory every process can reach)."""

    distributed: bool = False
    """join a process group: the options below (or their variables), else the group jax detects (SLURM,
    Open MPI)"""
    coordinator_address: str | None = None
    """HOST:PORT of process 0 (default: $JAX_COORDINATOR_ADDRESS)"""
    num_processes: int | None = None
    """processes in the group, 1..4096 (default: $JAX_NUM_PROCESSES)"""
    process_id: int | None = None
    """this process, 0..N-1 (default: $JAX_PROCESS_ID)"""

    def join(self) -> None:
        """Join the group these flags (or the JAX_* variables) describe, if any, unless `entry` has."""
        import jax

        if jax.distributed.is_initialized():
            return
        group = ProcessGroup.from_options(
            self.coordinator_address, self.num_processes, self.process_id, self.distributed
        )
        if group is not None:
            group.join()


Group = Annotated[GroupFlags, tyro.conf.OmitArgPrefixes]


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
        if key in options:
            raise SweepError(f"{field}: {key!r} given twice; allowed: each key once")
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
        if key in grid:
            raise SweepError(f"--grid: {key!r} given twice; allowed: each key once, with all its values")
        grid[key] = parsed
    return grid


def scores_so_far(sweep: Sweep) -> dict[str, tuple[float, float]]:
    """Per method, the selection so far (as summary.json makes it): best validation score and test return."""
    scores = {}
    for name, entry in sweep.result().summary()["methods"].items():
        if entry["val_return_best_mean"] is not None:
            scores[name] = (entry["val_return_best_mean"], entry["test_return_mean"])
    return scores


class Progress:
    """A tqdm bar over the env steps of the furthest-behind run, since the sweep ends with it, with
    steps/s, ETA and the selected validation score so far per method. Its rate counts from the first
    chunk this process finished, so a resumed sweep's earlier steps and the first compile do not
    inflate it."""

    def __init__(self, total: int, label: str):
        from tqdm import tqdm

        self.started = False
        self.bar = tqdm(total=total, desc=label, unit="step", unit_scale=True, dynamic_ncols=True)

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        steps = sweep.total_env_steps - sweep.env_steps_left()
        if not self.started:  # the rate from here: tqdm's is (n - initial) / time since the reset
            self.bar.reset(total=sweep.total_env_steps)
            self.bar.initial, self.started = steps, True
        self.bar.n = steps
        self.bar.set_postfix({k: f"{val:.1f}" for k, (val, _) in scores_so_far(sweep).items()}, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


class TensorBoard:
    """Scalars per method after every chunk: the selected validation score so far and its test return."""

    def __init__(self, directory: Path):
        try:
            from tensorboardX import SummaryWriter
        except ImportError as error:
            raise SweepError(
                "--tensorboard: needs tensorboardX; allowed: pip install -e '.[tensorboard]'"
            ) from error
        self.directory, self.make_writer, self.writer = directory, SummaryWriter, None

    def __call__(self, sweep: Sweep, chunk: int, elapsed: float) -> None:
        if self.writer is None:  # after the first chunk: the run directory exists and is ours
            self.writer = self.make_writer(str(self.directory))
        reached = sweep.env_steps_reached()
        for name, (val, test) in scores_so_far(sweep).items():
            step = min(reached[name], sweep.total_env_steps)
            self.writer.add_scalar(f"{name}/best_val_return", val, step)
            if test is not None:
                self.writer.add_scalar(f"{name}/test_return_at_best_val", test, step)
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _driver(checkpoint_every: int, quiet: bool, tensorboard: bool, extension: dict | None = None):
    """Runs one sweep in its directory with a progress bar and TensorBoard as asked (`extension`: see
    `run_sweep`)."""

    def run(sweep: Sweep, out: Path, config: dict, resume: bool, title: str, hint: str | None = "") -> None:
        callbacks = ([] if quiet else [Progress(sweep.total_env_steps, title)]) + (
            [TensorBoard(out / "tensorboard")] if tensorboard else []
        )
        callbacks = callbacks if primary() else []  # one progress bar and one writer per group

        def progress(sweep, chunk, elapsed):
            for callback in callbacks:
                callback(sweep, chunk, elapsed)

        try:
            run_sweep(
                sweep, out, config, resume, checkpoint_every, progress, title, resume_hint=hint,
                extension=extension,
            )  # fmt: skip
        finally:
            for callback in callbacks:
                callback.close()

    return run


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
    checkpoint_every: int = 1,
    quiet: bool = False,
    tensorboard: bool = False,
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
        checkpoint_every: chunks between checkpoints.
        quiet: no progress bar.
        tensorboard: also log per-method scalars to OUT/tensorboard (needs the tensorboard extra).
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
    check_positive_int("--checkpoint-every", checkpoint_every)
    config = sweep_config(spec, command="sweep")
    if out is None:  # in a group, process 0's time names the directory of every process
        started = str(primary_value(int(time.strftime("%Y%m%d%H%M%S"))))
        out = Path("runs") / f"{env}-{started[:8]}-{started[8:]}"
    out = prepare_directory(out, config, resume)
    title = env_title({"name": env, **spec.env_options})
    _driver(checkpoint_every, quiet, tensorboard)(Sweep.create(spec), out, config, resume, title)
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
    checkpoint_every: int = 1,
    quiet: bool = False,
    tensorboard: bool = False,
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
        checkpoint_every: chunks between checkpoints.
        quiet: no progress bar.
        tensorboard: also log per-method scalars to OUT/SETTING/tensorboard (needs the tensorboard extra).
    """
    group.join()
    _reproduce(
        preset, budget, seeds, eval_episodes, eval_every, out, resume, checkpoint_every, quiet, tensorboard
    )


def _reproduce(
    preset: str,
    budget: str,
    seeds: int,
    eval_episodes: int | None,
    eval_every: int | None,
    out: Path | None,
    resume: bool,
    checkpoint_every: int,
    quiet: bool,
    tensorboard: bool,
    grid: dict[str, list[float]] | None = None,
) -> None:
    """`reproduce` once the process group is joined; `grid` (default: the budget's) is a resume's."""
    check_positive_int("--checkpoint-every", checkpoint_every)
    out = out or Path("runs") / f"{preset}-{budget}"
    started = time.perf_counter()
    driver = _driver(checkpoint_every, quiet, tensorboard)
    if eval_every is not None:
        check_positive_int("--eval-every", eval_every)
    table = run_reproduction(preset, budget, seeds, eval_episodes, out, resume, driver, eval_every, grid)
    if primary():
        print(table)
        print(f"{preset} ({budget}) took {time.perf_counter() - started:.0f} s; results in {out}/")


def resume(
    directory: Annotated[Path, tyro.conf.Positional],
    checkpoint_every: int = 1,
    quiet: bool = False,
    tensorboard: bool = False,
    total_env_steps: int | None = None,
    group: Group = GroupFlags(),
) -> None:
    """Continue an interrupted `sweep` or `reproduce` in DIRECTORY from its latest checkpoint, with the
    settings in its config.json (the same as repeating the original command with --resume).

    Args:
        directory: the run (or reproduction) directory.
        checkpoint_every: chunks between checkpoints.
        quiet: no progress bar.
        tensorboard: also log per-method scalars (needs the tensorboard extra).
        total_env_steps: a larger budget for every run of a sweep, finished or not: it goes on from its
            latest checkpoint (exactly as a run made with that budget, where the old one ended at an
            evaluation), and the results at the old budget move to DIRECTORY/budget-OLD/.
    """
    group.join()
    check_positive_int("--checkpoint-every", checkpoint_every)
    extension = None if total_env_steps is None else extended_config(directory, total_env_steps)
    config = read_config(directory)
    if read_reproduction(directory) is not None:
        _reproduce(
            config["preset"], config["budget"], config["seeds"], config["eval_episodes"],
            config.get("eval_every", 10), directory, True, checkpoint_every, quiet, tensorboard,
            config.get("grid"),
        )  # fmt: skip
        return
    if extension is None and (directory / "summary.json").is_file():
        raise SweepError(
            f"directory: {str(directory)!r} has finished (summary.json); allowed: an unfinished run"
        )
    prepare_directory(directory, config, resume=True)
    spec = read_spec(directory) if extension is None else SweepSpec.from_json(extension)
    config = extension or config
    title = config.get("setting") or env_title({"name": spec.env, **spec.env_options})
    driver = _driver(checkpoint_every, quiet, tensorboard, extension)
    driver(Sweep.create(spec), directory, config, True, title)
    print_results(directory)


def report(directory: Annotated[Path, tyro.conf.Positional]) -> None:
    """Re-render table.md of a run (or reproduction) directory from its summary.json files, and print it.

    A run that has not finished (interrupted, or still going) gets its results so far, from its latest
    checkpoint, written to DIRECTORY/partial/; the run itself is left as it is and can be resumed.
    """
    config = read_config(directory)
    if read_reproduction(directory) is not None:
        print(render_reproduction(directory, config["preset"]))
        return
    if not (directory / "summary.json").is_file():
        sweep = Sweep.create(read_spec(directory), check_memory=False)  # nothing but states is allocated
        if restore_partial(directory, sweep) == 0:
            raise SweepError(f"directory: {str(directory)!r} has no checkpoint yet; allowed: a run with one")
        write_results(directory / PARTIAL, sweep.result(), config.get("setting"))
        print((directory / PARTIAL / "table.md").read_text())
        print(f"results so far in {directory / PARTIAL}/")
        return
    summary = read_summary(directory / "summary.json")
    title = results_title(summary, read_curves_file(directory / "curves.csv"), config.get("setting"))
    table = table_markdown({title: summary})
    write_atomic(directory / "table.md", table)
    print(table)


def plot(directory: Annotated[Path, tyro.conf.Positional]) -> None:
    """Re-render curves.png of a run directory (each setting of a reproduction) from curves.csv."""
    config = read_config(directory)
    targets = (
        [directory / slug(s.name) for s in PRESETS[config["preset"]].settings]
        if read_reproduction(directory) is not None
        else [directory]
    )
    if not any((target / "summary.json").is_file() for target in targets):
        raise SweepError(
            f"directory: {str(directory)!r} has no results yet; allowed: a finished run "
            "(`importjax report` writes an unfinished run's results so far)"
        )
    for target in targets:
        if (target / "summary.json").is_file():
            summary = read_summary(target / "summary.json")
            rows = read_curves_file(target / "curves.csv")
            setting = read_config(target).get("setting") if (target / "config.json").is_file() else None
            plot_curves(target / "curves.png", summary, rows, results_title(summary, rows, setting))
            print(f"wrote {target / 'curves.png'}")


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


LIST_FLAGS = ("--methods", "--grid", "--env-option")  # flags taking several values


def check_given_once(argv: list[str]) -> None:
    """Refuse a list flag given twice: the parser would keep only its last values."""
    names = [arg.partition("=")[0].replace("_", "-") for arg in argv if arg.startswith("--")]
    for flag in LIST_FLAGS:
        if names.count(flag) > 1:
            given = names.count(flag)
            raise SweepError(f"{flag}: given {given} times; allowed: once, followed by all its values")


def one_line(usage_error: str) -> str:
    """tyro's boxed usage error as one line: its message, without the box and the help text."""
    lines = [line.strip(" │╭╮╰╯─") for line in usage_error.splitlines()]  # a rule or a gap: ""
    title, body = (lines[0], lines[1:]) if lines else ("", [])
    start = next((i for i, line in enumerate(body) if line), len(body))
    end = next((i for i in range(start, len(body)) if not body[i]), len(body))
    message = " ".join(body[start:end]) or title  # the first paragraph, however the box wrapped it
    return f"importjax: error: {message} (see importjax --help)"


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
    except PeerLostError as error:
        print(f"importjax: error: {error}; the checkpoints are kept: rerun every process with --resume",
              file=sys.stderr)  # fmt: skip
        exit_with(PEER_LOST_EXIT)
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


def exit_with(status: int) -> None:
    """Exit with `status`; a member of a process group leaves at once (see `distributed.leave`)."""
    import jax

    if jax.distributed.is_initialized():
        leave(status)
    raise SystemExit(status) from None


if __name__ == "__main__":
    main()
