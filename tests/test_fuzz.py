"""Fuzzing the CLI and `importjax.sweep()`: any input either trains (a complete run directory) or is
refused with one line (exit 2), no traceback and no files. A few examples by default, many with -m slow."""

import string
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import envs_jax
import importjax
from envs_jax.domains import Domain, DomainError
from importjax.cli import main
from importjax.config import GRID_DOMAINS, GRID_KEYS

from tiny import TINY_ENV, TINY_GRID

RESULT_FILES = {"config.json", "summary.json", "curves.csv", "table.md", "curves.png"}
WORD = string.ascii_lowercase + "_"
WORD = string.ascii_lowercase + "_"
OPTION_NAMES = sorted({name for family in envs_jax.FAMILIES.values() for name in family.option_domains})
FLAGS = ["--seeds", "--total-env-steps", "--eval-every", "--eval-episodes", "--evals-per-chunk"]
FLAGS += ["--algorithm", "--env", "--methods", "--checkpoint-every"]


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


def keyed(domains: dict[str, Domain], largest: int):
    """(key, value) with the value inside the key's domain."""
    return st.sampled_from(sorted(domains)).flatmap(
        lambda key: in_domain(domains[key], largest).map(lambda value: (key, value))
    )


def mutations(largest: int):
    """One or two CLI changes on top of the tiny sweep (grid keys, env options, flags), with values
    inside their domains half of the time and anything otherwise."""
    grid_keys = st.one_of(st.sampled_from(GRID_KEYS), st.text(WORD, min_size=1, max_size=8))
    grid = st.one_of(keyed(GRID_DOMAINS, largest), st.tuples(grid_keys, texts(largest)))
    option_names = st.one_of(st.sampled_from(OPTION_NAMES), st.text(WORD, min_size=1, max_size=8))
    bandit = envs_jax.FAMILIES["bandit"].option_domains
    option = st.one_of(keyed(bandit, min(largest, 64)), st.tuples(option_names, texts(largest)))
    changes = st.one_of(
        grid.map(lambda kv: ["--grid", f"{kv[0]}={kv[1]}"]),
        option.map(
            lambda kv: ["--env-option", *(f"{k}={v}" for k, v in TINY_ENV.items()), f"{kv[0]}={kv[1]}"]
        ),
        st.tuples(st.sampled_from(FLAGS), texts(largest)).map(list),
    )
    return st.lists(changes, min_size=1, max_size=2).map(lambda ms: sum(ms, []))


def base_args() -> list[str]:
    return [
        "sweep",
        *("--methods", "import", "--seeds", "1", "--total-env-steps", "40", "--eval-episodes", "2"),
        *("--env-option", *(f"{k}={v}" for k, v in TINY_ENV.items())),
        *("--grid", *(f"{k}={v[0]}" for k, v in TINY_GRID.items())),
        "--quiet",
    ]


def check_cli(capsys, mutation: list[str]) -> None:
    capsys.readouterr()
    root = Path(tempfile.mkdtemp())
    out = root / "run"
    try:
        main([*base_args(), *mutation, "--out", str(out)])
        code = 0
    except SystemExit as exit_info:
        code = exit_info.code
    err = capsys.readouterr().err
    assert "Traceback" not in err, (mutation, err)
    event("trained" if code == 0 else "refused")
    if code == 0:
        assert {p.name for p in out.iterdir()} >= RESULT_FILES, mutation
    else:
        assert code == 2 and err.startswith("importjax: error: "), (mutation, code, err)
        assert len(err.strip().splitlines()) == 1, (mutation, err)
        assert not list(root.iterdir()), mutation


FUZZ_SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.function_scoped_fixture]}


@settings(max_examples=8, derandomize=True, **FUZZ_SETTINGS)
@given(mutation=mutations(largest=64))
def test_cli_fuzz_trains_or_refuses_in_one_line(capsys, mutation):
    check_cli(capsys, mutation)


@pytest.mark.slow
@settings(max_examples=150, **FUZZ_SETTINGS)
@given(mutation=mutations(largest=10**6))
def test_cli_fuzz_many_examples(capsys, mutation):
    check_cli(capsys, mutation)


def values(largest: int):
    """Python values a caller might pass: numbers of every kind, strings, None, containers."""
    return st.one_of(
        st.integers(-5, largest),
        st.floats(allow_nan=True, allow_infinity=True),
        st.booleans(),
        st.none(),
        st.text(max_size=4),
        st.lists(st.integers(-2, 8), max_size=2),
    )


def api_arguments(largest: int):
    """One change to the tiny sweep's arguments: inside the domains half of the time, anything otherwise."""
    fields = st.sampled_from(["seeds", "total_env_steps", "eval_every", "eval_episodes", "evals_per_chunk"])
    grid_key = st.one_of(st.sampled_from(GRID_KEYS), st.text(max_size=5))
    option = st.one_of(st.sampled_from(OPTION_NAMES), st.text(max_size=5))
    bandit = envs_jax.FAMILIES["bandit"].option_domains
    return st.one_of(
        keyed(GRID_DOMAINS, largest).map(lambda kv: ("grid", kv[0], [kv[1]])),
        keyed(bandit, min(largest, 64)).map(lambda kv: ("env_options", *kv)),
        st.tuples(
            st.just("grid"), grid_key, st.one_of(st.lists(values(largest), max_size=2), values(largest))
        ),
        st.tuples(st.just("env_options"), option, values(largest)),
        st.tuples(st.just("field"), fields, values(largest)),
    )


def check_api(change) -> None:
    arguments = {
        "env": "bandit",
        "methods": ("import",),
        "seeds": 1,
        "total_env_steps": 40,
        "eval_episodes": 2,
    }
    arguments |= {"env_options": dict(TINY_ENV), "grid": dict(TINY_GRID)}
    kind, key, value = change
    if kind == "field":
        arguments[key] = value
    else:
        arguments[kind][key] = value
    try:
        result = importjax.sweep(**arguments)
    except DomainError as error:
        assert "\n" not in str(error) and ": " in str(error), str(error)
        event("refused")
        return
    event("trained")
    assert set(result.summary()["methods"]) == {"import"}


@settings(max_examples=4, derandomize=True, deadline=None)  # each example compiles a program
@given(change=api_arguments(largest=64))
def test_api_fuzz_trains_or_raises_a_domain_error(change):
    check_api(change)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(change=api_arguments(largest=2000))  # larger valid budgets or seeds are just long runs
def test_api_fuzz_many_examples(change):
    check_api(change)
