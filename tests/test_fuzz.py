"""Fuzzing the CLI and `importjax.sweep()`: any input either trains (a complete run directory) or is
refused with one line (exit 2), no traceback and no files; inputs inside their domains that meet the
documented cross-field rules must train. A few examples by default, many with -m slow. Spec files,
user families and the Python API's other arguments too (the run directory commands' refusals:
tests/test_cli_refusals.py)."""

import json
import string
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import envs_jax
import importjax
from envs_jax.bandit import BanditParams
from envs_jax.domains import Domain, DomainError
from importjax.cli.main import main
from importjax.sweeps.spec import FIELD_DOMAINS, SPEC_DEFAULTS
from importjax.systems.config import GRID_DOMAINS, GRID_KEYS, Shape

from tiny import TINY_ENV, TINY_GRID

RESULT_FILES = {"config.json", "summary.json", "curves.npz", "table.md", "curves.png"}
WORD = string.ascii_lowercase + "_"
OPTION_NAMES = sorted({name for family in envs_jax.FAMILIES.values() for name in family.option_domains})
CLI_FIELDS = [*FIELD_DOMAINS, "algorithm", "env", "methods", "checkpoint_every"]  # the flags fuzzed


def texts(largest: int):
    """Strings a user might type: numbers (in range or not, integral or not), words, junk."""
    return st.one_of(
        st.integers(-5, largest).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.sampled_from(
            ["0", "1", "-1", "1e-3", "0.5", "1.5", "inf", "nan", "A", "B", "", "1,2", "ts", "a2c"]
        ),
        st.text(string.ascii_letters + string.digits + "-_.,=", max_size=6),
    )


def in_domain(domain: Domain, largest: int):
    """Values inside `domain` (integers up to `largest`): inputs that must train."""
    if domain.kind == "string":
        return st.sampled_from(domain.choices)
    low = domain.low if domain.low is not None else 0
    if domain.kind == "integer":
        return st.integers(int(low), int(min(domain.high or largest, largest)))
    high = min(domain.high if domain.high is not None else 2.0, 2.0)
    return st.floats(low, high, exclude_min=domain.low_open, exclude_max=domain.high_open)


class Change(NamedTuple):
    """One input changed from the tiny sweep: a grid key, an env option or a field (a CLI flag)."""

    kind: str  # "grid", "env_options" or "field"
    key: str
    value: Any  # a grid key's values are a list when `inside`
    inside: bool  # drawn from the key's domain: with jointly valid neighbours the sweep must train


def changes_inside(kind: str, domains: dict[str, Domain], largest: int):
    """A `Change` of one of `domains`' keys to a value inside its domain."""

    def change(key: str):
        values = in_domain(domains[key], largest)
        values = values.map(lambda value: [value]) if kind == "grid" else values
        return values.map(lambda value: Change(kind, key, value, True))

    return st.sampled_from(sorted(domains)).flatmap(change)


def changes_outside(kind: str, keys, anything):
    """A `Change` of `keys` (a strategy) to whatever `anything` draws, in the key's domain or not."""
    return st.tuples(keys, anything).map(lambda kv: Change(kind, kv[0], kv[1], False))


def changes(largest: int, anything, fields: list[str]):
    """One or two changes with distinct keys: inside their domains half of the time, anything otherwise
    (made-up names too for grid keys and env options, only `fields` for fields)."""
    bandit = envs_jax.FAMILIES["bandit"].option_domains
    made_up = st.text(WORD, min_size=1, max_size=8)
    one = st.one_of(
        changes_inside("grid", GRID_DOMAINS, min(largest, 4096)),  # 4096 episodes of width 4096 fit
        changes_inside("env_options", bandit, min(largest, 64)),
        changes_inside("field", FIELD_DOMAINS, min(largest, 2000)),  # 1000 seeds of 2000 steps are quick
        changes_outside("grid", st.one_of(st.sampled_from(GRID_KEYS), made_up), anything),
        changes_outside("env_options", st.one_of(st.sampled_from(OPTION_NAMES), made_up), anything),
        changes_outside("field", st.sampled_from(fields), anything),
    )
    return st.lists(one, min_size=1, max_size=2, unique_by=lambda change: (change.kind, change.key))


def tiny_arguments(chosen: list[Change]) -> dict[str, Any]:
    """The tiny IMPORT sweep's arguments (`importjax.sweep`'s keywords) with `chosen` applied."""
    arguments = {"env": "bandit", "methods": ["import"], "seeds": 1, "total_env_steps": 40}
    arguments |= {"eval_episodes": 2, "env_options": dict(TINY_ENV), "grid": dict(TINY_GRID)}
    for change in chosen:
        if change.kind == "field":
            arguments[change.key] = change.value
        else:
            arguments[change.kind][change.key] = change.value
    return arguments


def must_train(chosen: list[Change]) -> bool:
    """Every change inside its domain, and the two cross-field rules the docs state hold: mu_min <=
    mu_max, and IMPORT's λ·M rounds to a count that leaves each of its two buffers an episode."""
    if not all(change.inside for change in chosen):
        return False
    arguments = tiny_arguments(chosen)
    options, grid = arguments["env_options"], arguments["grid"]
    episodes = grid.get("episodes_per_update", [Shape.episodes_per_update])[0]
    informed = round(grid.get("informed_fraction", [Shape.informed_fraction])[0] * episodes)
    mu_min, mu_max = (options.get(name, getattr(BanditParams, name)) for name in ("mu_min", "mu_max"))
    return mu_min <= mu_max and 1 <= informed <= episodes - 1


def cli_args(chosen: list[Change]) -> list[str]:
    """`importjax sweep` for the tiny sweep with `chosen` applied, each list flag given once."""
    arguments = tiny_arguments(chosen)
    flags = ["sweep"]
    for key in CLI_FIELDS:
        if key in arguments:
            value = arguments[key]
            flags += [f"--{key.replace('_', '-')}", *(value if isinstance(value, list) else [str(value)])]
    grid = {k: ",".join(map(str, v)) if isinstance(v, list) else v for k, v in arguments["grid"].items()}
    flags += ["--env-option", *(f"{k}={v}" for k, v in arguments["env_options"].items())]
    return [*flags, "--grid", *(f"{k}={v}" for k, v in grid.items()), "--quiet"]


def check_cli(capsys, chosen: list[Change]) -> None:
    capsys.readouterr()
    root = Path(tempfile.mkdtemp())
    out = root / "run"
    argv = cli_args(chosen)
    try:
        main([*argv, "--out", str(out)])
        code = 0
    except SystemExit as exit_info:
        code = exit_info.code
    err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)
    event("trained" if code == 0 else "refused")
    if must_train(chosen):
        assert code == 0, (argv, err)
    if code == 0:
        assert {p.name for p in out.iterdir()} >= RESULT_FILES, argv
    else:
        assert code == 2 and err.startswith("importjax: error: "), (argv, code, err)
        assert len(err.strip().splitlines()) == 1, (argv, err)
        assert not list(root.iterdir()), argv


FUZZ_SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.function_scoped_fixture]}


@settings(max_examples=8, derandomize=True, **FUZZ_SETTINGS)
@given(chosen=changes(largest=64, anything=texts(64), fields=CLI_FIELDS))
def test_cli_fuzz_trains_or_refuses_in_one_line(capsys, chosen):
    check_cli(capsys, chosen)


@pytest.mark.slow
@settings(max_examples=150, **FUZZ_SETTINGS)
@given(chosen=changes(largest=10**6, anything=texts(10**6), fields=CLI_FIELDS))
def test_cli_fuzz_many_examples(capsys, chosen):
    check_cli(capsys, chosen)


def python_values(largest: int):
    """Python values a caller might pass: numbers of every kind, strings, None, containers."""
    scalars = st.one_of(
        st.integers(-5, largest),
        st.floats(allow_nan=True, allow_infinity=True),
        st.booleans(),
        st.none(),
        st.text(max_size=4),
    )
    return st.one_of(scalars, st.lists(st.one_of(scalars, st.integers(-2, 8)), max_size=2))


def check_api(chosen: list[Change]) -> None:
    arguments = tiny_arguments(chosen)
    try:
        result = importjax.sweep(**arguments)
    except DomainError as error:
        assert not must_train(chosen), (arguments, str(error))
        assert "\n" not in str(error) and ": " in str(error), str(error)
        event("refused")
        return
    event("trained")
    assert set(result.summary()["methods"]) == {"import"}


@settings(max_examples=4, derandomize=True, deadline=None)  # each example compiles a program
@given(chosen=changes(largest=64, anything=python_values(64), fields=list(FIELD_DOMAINS)))
def test_api_fuzz_trains_or_raises_a_domain_error(chosen):
    check_api(chosen)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(chosen=changes(largest=2000, anything=python_values(2000), fields=list(FIELD_DOMAINS)))
def test_api_fuzz_many_examples(chosen):  # larger valid budgets or seeds are just long runs
    check_api(chosen)


def refused_in_python(call) -> str:
    """`call()` raises a one-line `SweepError` naming a field and what is allowed."""
    with pytest.raises(importjax.SweepError) as refusal:
        call()
    message = str(refusal.value)
    assert "\n" not in message and ": " in message and "allowed" in message, message
    return message


spec_documents = st.dictionaries(
    st.one_of(st.sampled_from(sorted(SPEC_DEFAULTS)), st.text(WORD, min_size=1, max_size=8)),
    st.one_of(python_values(64), st.dictionaries(st.text(WORD, max_size=6), python_values(8), max_size=2)),
    max_size=3,
)


@settings(max_examples=12, derandomize=True, **FUZZ_SETTINGS)
@given(document=spec_documents, junk=st.one_of(st.none(), st.text(max_size=12)))
def test_a_spec_file_is_read_or_refused_in_one_line(tmp_path, capsys, document, junk):
    """Any .json file (a spec, or junk text) given to --config is read or refused, nothing made."""
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(document) if junk is None else junk)
    capsys.readouterr()
    try:
        main(["sweep", "--config", str(path), "--dump-config"])
        code = 0
    except SystemExit as exit_info:
        code = exit_info.code
    captured = capsys.readouterr()
    event("read" if code == 0 else "refused")
    if code == 0:
        assert importjax.SweepSpec.from_json(json.loads(captured.out)).to_json() == json.loads(captured.out)
    else:
        assert (
            code == 2
            and captured.err.startswith("importjax: error: --config: ")
            and "allowed" in captured.err
        )
        assert len(captured.err.strip().splitlines()) == 1, captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.json"]


@settings(max_examples=20, derandomize=True, deadline=None)
@given(module=st.sampled_from(["", ".", "os", "json", "envs_jax", "envs_jax.core", "no_such_module", "tiny"]),
       name=st.one_of(st.sampled_from(["", "path", "loads", "TaskEnvironment", "DomainError", "TINY_ENV"]),
                      st.text(WORD + ".", max_size=6)))  # fmt: skip
def test_a_user_family_that_is_not_one_is_refused_in_one_line(module, name):
    message = refused_in_python(lambda: importjax.sweep(env=f"{module}:{name}", total_env_steps=40))
    assert message.startswith(f"env: '{module}:{name}'"), message


API_REFUSALS = [  # the call, its arguments beside the tiny sweep's, what the line starts with
    ("sweep", {"methods": "import"}, "methods: got 'import'"),
    ("sweep", {"methods": 5}, "methods: got 5"),
    ("sweep", {"seeds": "3"}, "seeds: got '3'"),
    ("sweep", {"env_options": {1: 2}}, "env_options: got {1: 2}"),
    ("sweep", {"env_options": {"num_arms": 1}}, "num_arms: got 1"),
    ("sweep", {"grid": {"lr": 0.1}}, "grid.lr: got 0.1"),
    ("sweep", {"out": 5}, "out: got 5"),
    ("sweep", {"resume": "yes"}, "resume: got 'yes'"),
    ("sweep", {"resume": True, "out": None}, "resume: got True"),
    ("sweep", {"options": {"checkpoint_every": 2}}, "options: got"),
    ("sweep", {"on_chunk": 5}, "on_chunk: got 5"),
    ("options", {"checkpoint_every": 0}, "options.checkpoint_every: got 0"),
    ("options", {"progress": "bar"}, "options.progress: got 'bar'"),
    ("load", {"directory": 5}, "directory: got 5"),
    ("load", {"directory": None}, "directory: got None"),
    ("load", {"directory": "no/such/run"}, "directory: 'no/such/run' holds no config.json"),
]


@pytest.mark.parametrize(("call", "arguments", "start"), API_REFUSALS)
def test_the_python_api_refuses_bad_arguments_in_one_line(tmp_path, monkeypatch, call, arguments, start):
    monkeypatch.chdir(tmp_path)
    functions = {
        "sweep": lambda: importjax.sweep(**{**tiny_arguments([]), "out": tmp_path / "run", **arguments}),
        "options": lambda: importjax.RunOptions(**arguments),
        "load": lambda: importjax.load(**arguments),
    }
    assert refused_in_python(functions[call]).startswith(start)
    assert not list(tmp_path.iterdir())
