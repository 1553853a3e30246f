"""Input handling: declared domains, the same refusal from the API and the CLI, resource checks, run
directories that are never left partial, damaged ones diagnosed, one writer per run, the stall watchdog."""

import dataclasses
import inspect
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import pytest

import envs_jax
import importjax
from envs_jax.domains import DomainError, choice, integer, real
from importjax.cli.main import main
from importjax.io.directory import new_directory, writer_lock
from importjax.io.runner import RunOptions, run_sweep
from importjax.paper.reproduction import Reproduction, reproduce
from importjax.sweeps import resources
from importjax.sweeps.spec import SweepSpec
from importjax.sweeps.sweep import Sweep
from importjax.systems.config import GRID_DOMAINS, GRID_KEYS

from tiny import TINY_ENV, TINY_GRID, tiny_cli_args, tiny_grid

TINY = tiny_cli_args(evals_per_chunk=1)


def test_domains_describe_and_check_their_bounds():
    probability = real(0.0, 1.0)
    assert probability.describe() == "a number in [0, 1]" and probability.check("p", 1) == 1
    open_unit = real(0.0, 1.0, low_open=True, high_open=True)
    assert open_unit.describe() == "a number in (0, 1)"
    for bad in (0.0, 1.0, float("nan"), float("inf"), "0.5", True, None):
        with pytest.raises(DomainError, match=r"^f: got .*, allowed: a number in \(0, 1\)$"):
            open_unit.check("f", bad)
    sizes = integer(1, 4096)
    assert sizes.check("h", 32.0) == 32 and isinstance(sizes.check("h", 32.0), int)
    for bad in (0, 4097, 32.5, "32"):
        with pytest.raises(DomainError, match="allowed: an integer in"):
            sizes.check("h", bad)
    assert integer(1).describe() == "an integer >= 1" and real(0.0).describe() == "a number >= 0"
    assert choice("A", "B").check("s", "B") == "B"
    with pytest.raises(DomainError, match="allowed: one of A, B"):
        choice("A", "B").check("s", "C")


def test_every_grid_key_and_env_option_has_one_declared_domain():
    assert set(GRID_DOMAINS) == set(GRID_KEYS)
    for name, family in envs_jax.FAMILIES.items():
        constructor = {
            p
            for cls in family.__mro__
            if "__init__" in vars(cls) and issubclass(cls, envs_jax.TaskEnvironment)
            for p in inspect.signature(cls.__init__).parameters
            if p not in ("self", "param_options")
        }
        fields = {f.name for f in dataclasses.fields(family.params_type)} - {"split"}
        assert set(family.option_domains) == constructor | fields, name


# (API arguments, the field the one-line message names): the inputs a user tried (issue 18) and more.
REFUSED = [
    ({"grid": {"lr": [-1e-3]}}, "grid.lr"),
    ({"grid": {"lr": [0.0]}}, "grid.lr"),
    ({"grid": {"gamma": [1.5]}}, "grid.gamma"),
    ({"grid": {"entropy_coef": [-0.1]}}, "grid.entropy_coef"),
    ({"grid": {"critic_coef": [-1.0]}}, "grid.critic_coef"),
    ({"grid": {"beta": [-1.0]}}, "grid.beta"),
    ({"grid": {"hidden_size": [32.5]}}, "grid.hidden_size"),
    ({"grid": {"hidden_size": [0]}}, "grid.hidden_size"),
    ({"grid": {"task_embedding_size": [-4]}}, "grid.task_embedding_size"),
    ({"grid": {"episodes_per_update": [0]}}, "grid.episodes_per_update"),
    ({"grid": {"informed_fraction": [1.5]}}, "grid.informed_fraction"),
    ({"grid": {"informed_fraction": [0.1]}}, "grid.informed_fraction"),  # 0.1 of 4: no informed episode
    ({"grid": {"return_steps": [-1]}}, "grid.return_steps"),
    ({"methods": ("ucb",), "grid": {"ucb_c": [-1.0]}}, "grid.ucb_c"),
    ({"methods": ("sw-ucb",), "grid": {"window": [0]}}, "grid.window"),
    ({"env_options": {**TINY_ENV, "num_arms": 10**7}}, "num_arms"),
    ({"env_options": {**TINY_ENV, "max_steps_in_episode": 0}}, "max_steps_in_episode"),
    ({"env_options": {**TINY_ENV, "rho": -0.5}}, "rho"),
    ({"env": "maze3d", "env_options": {"width": 10**5}}, "width"),
    ({"env": "maze3d", "env_options": {"field_of_view_degrees": 180}}, "field_of_view_degrees"),
    ({"env": "acrobot", "env_options": {"torque_noise_max": -1.0}}, "torque_noise_max"),
    ({"seeds": 1001}, "seeds"),
    ({"total_env_steps": 10**12}, "total_env_steps"),
    ({"eval_episodes": 0}, "eval_episodes"),
    ({"grid": {"hidden_size": [4096]}, "seeds": 40}, "memory"),  # 40 GRUs of 4096 units: ~30 GiB of states
]


def cli_args(arguments: dict) -> list[str]:
    """The `importjax sweep` options of `importjax.sweep()` keyword arguments."""
    args = ["--env", arguments.get("env", "bandit"), "--methods", *arguments.get("methods", ("import",))]
    options = arguments.get("env_options", TINY_ENV)
    args += ["--env-option", *(f"{k}={v}" for k, v in options.items())] if options else []
    grid = {**tiny_grid(arguments.get("methods", ("import",))), **arguments.get("grid", {})}
    args += ["--grid", *(f"{k}={','.join(map(str, v))}" for k, v in grid.items())]
    args += ["--total-env-steps", str(arguments.get("total_env_steps", 40))]
    for field in ("seeds", "eval_episodes"):
        if field in arguments:
            args += [f"--{field.replace('_', '-')}", str(arguments[field])]
    return args


@pytest.mark.parametrize(("arguments", "field"), REFUSED)
def test_the_api_and_the_cli_refuse_the_same_input_with_the_same_line(tmp_path, capsys, arguments, field):
    compiled = []

    def listen(event, duration, fun_name=None, **_):
        if event == "/jax/core/compile/backend_compile_duration":
            compiled.append(fun_name)

    # A refusal comes before any group initialises (`init`) or runs a chunk (`run`): no program of
    # theirs is compiled (the persistent cache is off, so that a compile is never a cache hit instead).
    jax.config.update("jax_enable_compilation_cache", False)
    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        refused_alike(tmp_path, capsys, arguments, field)
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
        jax.config.update("jax_enable_compilation_cache", True)
    assert not {"init", "run"} & set(compiled)


def refused_alike(tmp_path, capsys, arguments, field):
    api = {"env": "bandit", "methods": ("import",), "env_options": TINY_ENV, "total_env_steps": 40}
    api.update(arguments)
    api["grid"] = {**tiny_grid(api["methods"]), **arguments.get("grid", {})}
    with pytest.raises(ValueError) as refused:
        importjax.sweep(**api)
    message = str(refused.value)
    assert isinstance(refused.value, DomainError) and message.startswith(field) and "\n" not in message
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), *cli_args(arguments)])
    assert exit_info.value.code == 2
    # The same line, but for the memory available, which other processes change meanwhile.
    assert without_available(capsys.readouterr().err) == without_available(f"importjax: error: {message}\n")
    assert not out.exists() and not list(tmp_path.iterdir())


def without_available(line: str) -> str:
    return re.sub(r"[0-9.]+ GiB is available", "N GiB is available", line)


def test_integral_floats_of_integer_options_are_normalised():
    spec = SweepSpec("bandit", {"num_arms": 10.0}, ("import",), grid={"hidden_size": [16.0]})
    assert spec.env_options == {"num_arms": 10} and spec.grid == {"hidden_size": (16,)}
    assert isinstance(spec.env_options["num_arms"], int)


def test_memory_estimate_bounds_xla_analysis_and_refuses_beyond_the_limit():
    spec = SweepSpec("bandit", TINY_ENV, ("ti",), seeds=2, total_env_steps=400, grid=tiny_grid(["ti"]))
    sweep = Sweep.create(spec)
    sweep.start()
    (_, run), *_ = sweep.group_runs
    memory = run.lower().compile().memory_analysis()
    actual = memory.argument_size_in_bytes + memory.output_size_in_bytes + memory.temp_size_in_bytes
    estimate = resources.estimate_bytes([run], 1)
    assert actual <= estimate <= 20 * actual
    with pytest.raises(importjax.SweepError, match=r"^memory: the plan needs about .* GiB is available"):
        resources.check_memory([run], 1, limit=estimate - 1)
    jax.clear_caches()


def fail_after(chunks: int):
    """A progress callback that raises once `chunks` chunks are done: a fault in the middle of a run."""

    def progress(sweep, chunk, elapsed):
        if chunk >= chunks:
            raise RuntimeError("injected failure")

    return progress


def tiny_sweep(total_env_steps: int, out: Path) -> tuple[Sweep, Path, dict]:
    """`run_sweep`'s sweep, directory and config of a tiny run."""
    spec = SweepSpec("bandit", TINY_ENV, ("import",), 2, total_env_steps, TINY_GRID, 5, 10, 1)
    return Sweep.create(spec), out, {"command": "sweep", **spec.to_json()}


def test_a_failure_before_the_first_checkpoint_leaves_nothing(tmp_path):
    out = tmp_path / "deep" / "run"
    options = RunOptions(checkpoint_every=2, progress=fail_after(1))  # fails after chunk 1, unsaved
    with pytest.raises(RuntimeError, match="injected"):
        run_sweep(*tiny_sweep(400, out), options=options)
    assert not list(tmp_path.iterdir())


def test_a_failure_later_leaves_a_run_that_resume_finishes(tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="injected"):
        run_sweep(*tiny_sweep(800, out), options=RunOptions(progress=fail_after(2)))
    assert f"continue with: importjax resume {out}" in capsys.readouterr().err
    assert (out / "config.json").is_file() and not (out / "summary.json").exists()
    main(["resume", str(out), "--quiet"])
    assert json.loads((out / "summary.json").read_text())["total_env_steps"] == 800


def stopped_run(directory: Path, **grid) -> Path:
    """A tiny run stopped after its first checkpoint."""
    spec = SweepSpec("bandit", TINY_ENV, ("import",), 2, 800, {**TINY_GRID, **grid}, 5, 10, 1)
    config = {"command": "sweep", **spec.to_json()}
    assert run_sweep(Sweep.create(spec), directory, config, options=RunOptions(stop_after=1)) is None
    return directory


def snapshot(directory: Path) -> dict[str, bytes]:
    files = sorted(p for p in directory.rglob("*") if p.is_file())
    return {str(p.relative_to(directory)): p.read_bytes() for p in files}


def refused(capsys, argv: list[str], names: str) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert names in err and "Traceback" not in err


@pytest.mark.parametrize("damage", ["not json {", "[1, 2]", '{"command": "sweep", "env": "pong"}'])
def test_a_damaged_config_json_is_named_and_nothing_changes(tmp_path, capsys, damage):
    out = stopped_run(tmp_path / "run")
    (out / "config.json").write_text(damage)
    before = snapshot(out)
    for argv in (["resume", str(out)], ["report", str(out)]):
        refused(capsys, argv, "config.json")
    refused(capsys, ["plot", str(out)], "config.json")
    refused(capsys, ["sweep", "--quiet", "--out", str(out), "--resume", *TINY], "config.json")
    assert snapshot(out) == before


def test_damaged_results_and_foreign_checkpoints_are_named_and_nothing_changes(tmp_path, capsys):
    out = stopped_run(tmp_path / "run")
    foreign = stopped_run(tmp_path / "foreign", hidden_size=[16])
    for step in (out / "checkpoints").iterdir():
        if step.name.isdigit():
            shutil.rmtree(step)
    for step in (foreign / "checkpoints").iterdir():
        if step.name.isdigit():
            os.rename(step, out / "checkpoints" / step.name)
    before = snapshot(out)
    refused(capsys, ["resume", str(out), "--quiet"], "checkpoints: no checkpoint matches this sweep")
    assert snapshot(out) == before
    done = tmp_path / "done"
    main(["sweep", "--methods", "import", *TINY, "--total-env-steps", "400", "--out", str(done)])
    summary = json.loads((done / "summary.json").read_text())
    no_env = {k: v for k, v in summary.items() if k != "env"}
    text_mean = {**summary, "methods": {"import": {**summary["methods"]["import"], "test_return_mean": "x"}}}
    damaged = [
        ("summary.json", '{"schema": 1}'),
        ("summary.json", '{"schema": 1, "methods": {"rnn": {}}}'),
        ("summary.json", json.dumps(no_env)),
        ("summary.json", json.dumps(text_mean)),
        ("curves.npz", "PK not a zip"),
    ]
    for name, damage in damaged:
        kept = (done / name).read_bytes()
        (done / name).write_text(damage)
        before = snapshot(done)
        for command in ("report", "plot"):
            refused(capsys, [command, str(done)], name)
        assert snapshot(done) == before
        (done / name).write_bytes(kept)


def test_one_writer_per_run_directory_and_a_crashed_writers_lock_is_free(tmp_path, capsys):
    out = stopped_run(tmp_path / "run")
    holder = textwrap.dedent(
        f"""
        import sys
        from importjax.io.directory import writer_lock
        with writer_lock({str(out)!r}):
            print("held", flush=True)
            sys.stdin.read()
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", holder], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout.readline().strip() == "held"
        before = snapshot(out)
        refused(capsys, ["resume", str(out), "--quiet"], f"is being written by process {process.pid}")
        assert {k: v for k, v in snapshot(out).items() if k != ".lock"} == {
            k: v for k, v in before.items() if k != ".lock"
        }
    finally:
        process.kill()  # a crash: the kernel releases its lock
        process.wait()
    with writer_lock(out):
        pass
    main(["resume", str(out), "--quiet"])
    assert (out / "summary.json").is_file()


WATCHED = """
import sys, time
from importjax.sweeps.backend import Watchdog
with Watchdog(0.5, lambda: "stalled", interval=0.1):
    if sys.argv[1] == "idle":
        time.sleep(10)
    else:
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            pass
print("finished")
"""


def test_the_watchdog_ends_an_idle_process_and_spares_a_busy_one():
    idle = subprocess.run([sys.executable, "-c", WATCHED, "idle"], capture_output=True, text=True, timeout=60)
    assert idle.returncode == 3 and idle.stderr.strip() == "stalled" and "finished" not in idle.stdout
    busy = subprocess.run([sys.executable, "-c", WATCHED, "busy"], capture_output=True, text=True, timeout=60)
    assert busy.returncode == 0 and busy.stdout.strip() == "finished"


@pytest.mark.slow  # a maze reproduction's chunk; a sweep's early failure is in the default suite
def test_a_reproduction_that_fails_before_its_first_checkpoint_leaves_nothing(tmp_path):
    out = tmp_path / "maze"

    def run_setting(sweep, directory, config, resume, options):
        options = dataclasses.replace(options, checkpoint_every=2, progress=fail_after(1))
        run_sweep(sweep, directory, config, resume, options)

    with pytest.raises(RuntimeError, match="injected"):
        reproduction = Reproduction("maze2d-a", "3200", 1, eval_episodes=10, eval_every=1)  # 4 chunks
        reproduce(reproduction, out, False, run_setting=run_setting)
    assert not out.exists()


def test_a_failed_new_run_removes_its_own_directory_only(tmp_path):
    sibling = tmp_path / "new" / "b" / "checkpoints" / "1"
    with pytest.raises(KeyboardInterrupt), new_directory(tmp_path / "new" / "a", resume=False):
        sibling.mkdir(parents=True)  # another run, started meanwhile in the same new parent
        raise KeyboardInterrupt
    assert sibling.is_dir() and not (tmp_path / "new" / "a").exists()


def test_an_interrupt_while_the_first_checkpoint_is_written_leaves_a_resumable_run(tmp_path, capsys):
    spec = SweepSpec("bandit", TINY_ENV, ("import",), 2, 800, TINY_GRID, 5, 10, 1)
    out = tmp_path / "run"

    def interrupt(sweep, chunk, elapsed):
        raise KeyboardInterrupt  # right after the first (asynchronous) save starts

    with pytest.raises(KeyboardInterrupt):
        options = RunOptions(progress=interrupt)
        run_sweep(Sweep.create(spec), out, {"command": "sweep", **spec.to_json()}, options=options)
    assert f"continue with: importjax resume {out}" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["1"]
    main(["resume", str(out), "--quiet"])
    assert (out / "summary.json").is_file()


def test_help_into_a_closed_pipe_is_not_a_traceback():
    """`importjax reproduce --help | head -1`: the reader has gone; one exit status, no BrokenPipeError."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # every write now fails with EPIPE, as once `head` has exited
    command = [sys.executable, "-c", "from importjax.cli.entry import main; main()", "reproduce", "--help"]
    try:
        done = subprocess.run(command, stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=60)
    finally:
        os.close(write_end)
    assert "Traceback" not in done.stderr and "BrokenPipeError" not in done.stderr, done.stderr
    assert done.returncode == 1
