"""Input handling: declared domains, the same refusal from the API and the CLI, resource checks, help
into a closed pipe."""

import dataclasses
import inspect
import os
import re
import subprocess
import sys

import jax
import pytest

import envs_jax
import importjax
from envs_jax.domains import DomainError, choice, integer, real
from importjax.cli.main import main
from importjax.sweeps import resources
from importjax.sweeps.spec import SweepSpec
from importjax.sweeps.sweep import Sweep
from importjax.systems.config import GRID_DOMAINS, GRID_KEYS

from tiny import TINY_ENV, tiny_grid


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
