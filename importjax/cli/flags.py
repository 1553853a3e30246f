"""The command line's shared flags (run options; the process group's are `cli.group`'s) and its parsers."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any

import tyro

from envs_jax.domains import DomainError
from importjax.errors import SweepError
from importjax.sweeps.spec import SPEC_DEFAULTS, SweepSpec

LIST_FLAGS = ("--methods", "--grid", "--env-option")  # flags taking several values


@dataclasses.dataclass(frozen=True)
class RunFlags:
    """How a run goes in its directory (sweep, reproduce and resume)."""

    checkpoint_every: int = 1
    """chunks between checkpoints"""
    quiet: bool = False
    """no progress bar"""
    tensorboard: bool = False
    """also log every run's returns and diagnostics to OUT/tensorboard (the tensorboard extra)"""
    wandb: bool = False
    """also log them to Weights & Biases, offline in OUT/wandb unless WANDB_MODE is set (the wandb extra)"""


Run = Annotated[RunFlags, tyro.conf.OmitArgPrefixes]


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


def read_spec_file(path: Path) -> dict[str, Any]:
    """A sweep spec's fields from a .json, .toml or .yaml file, or one line naming the file."""
    suffix = path.suffix.lower()
    if suffix not in (".json", ".toml", ".yaml", ".yml"):
        raise SweepError(f"--config: got {str(path)!r}, allowed: a .json, .toml or .yaml file")
    if suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise SweepError(
                f"--config: {path} is YAML; allowed: pip install pyyaml, or a .json or .toml"
            ) from None
        parse, errors = yaml.safe_load, yaml.YAMLError
    else:
        parse, errors = (json.loads if suffix == ".json" else tomllib.loads), ValueError
    try:
        document = parse(path.read_text())
    except (OSError, UnicodeDecodeError, errors) as error:
        raise SweepError(
            f"--config: {path}: unreadable ({_first_line(error)}); allowed: a sweep spec file"
        ) from None
    if not isinstance(document, dict):
        raise SweepError(
            f"--config: {path} holds a {type(document).__name__}; allowed: a table of spec fields"
        )
    return document


def _first_line(error: BaseException) -> str:
    """A reader's or parser's error in one line (YAML's says what and where on lines of their own)."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    mark = getattr(error, "problem_mark", None)
    if mark is not None:
        return f"{getattr(error, 'problem', None) or type(error).__name__} at line {mark.line + 1}"
    return str(error).splitlines()[0] if str(error) else type(error).__name__


def spec_from_file(path: Path, flags: dict[str, Any]) -> SweepSpec:
    """The spec in `path`; the spec flags (`flags`) must keep their defaults beside it."""
    given = sorted(k for k, v in flags.items() if v != SPEC_DEFAULTS[k])
    if given:
        flag = "--" + given[0].replace("_", "-").replace("env-options", "env-option")
        raise SweepError(f"--config: given with {flag}; allowed: the spec in the file, or flags alone")
    document = read_spec_file(path)
    unknown = sorted(set(map(str, document)) - set(SPEC_DEFAULTS))
    if unknown:
        raise SweepError(f"--config: {path} names {unknown[0]!r}; allowed: {', '.join(SPEC_DEFAULTS)}")
    try:
        return SweepSpec.from_json(document)
    except DomainError as error:  # the field's own refusal, with the file it came from
        raise SweepError(f"--config: {path}: {error}") from None
