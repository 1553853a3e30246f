"""Declared domains of options and hyperparameters: one check, one message, one description for `--help`."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any


class DomainError(ValueError):
    """A value outside its declared domain; the message is one line naming the field and what is allowed."""


@dataclasses.dataclass(frozen=True)
class Domain:
    """The allowed values of one option: integers or reals between bounds (open or closed), or strings."""

    kind: str  # "integer", "real" or "string"
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    def describe(self) -> str:
        """What is allowed, in words: "an integer in [2, 1024]", "a number in (0, 1]", "one of A, B"."""
        if self.kind == "string":
            return "one of " + ", ".join(self.choices)
        noun = "an integer" if self.kind == "integer" else "a number"
        low, high = _show(self.low), _show(self.high)
        if self.low is not None and self.high is not None:
            return f"{noun} in {'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{noun} {'>' if self.low_open else '>='} {low}"
        if self.high is not None:
            return f"{noun} {'<' if self.high_open else '<='} {high}"
        return f"{noun}"

    def check(self, field: str, value: Any, error: type[DomainError] = DomainError) -> Any:
        """`value` normalised (an integral float of an integer domain becomes an int), or `error`."""
        if self.kind == "string":
            if isinstance(value, str) and value in self.choices:
                return value
            raise error(f"{field}: got {value!r}, allowed: {self.describe()}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise error(f"{field}: got {value!r}, allowed: {self.describe()}")
        if self.kind == "integer":
            if isinstance(value, float) and not value.is_integer():
                raise error(f"{field}: got {value!r}, allowed: {self.describe()}")
            value = int(value)
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            raise error(f"{field}: got {value!r}, allowed: {self.describe()}")
        if self.high is not None and (value >= self.high if self.high_open else value > self.high):
            raise error(f"{field}: got {value!r}, allowed: {self.describe()}")
        return value


def integer(low: int | None = None, high: int | None = None) -> Domain:
    return Domain("integer", low, high)


def real(
    low: float | None = None, high: float | None = None, low_open: bool = False, high_open: bool = False
):
    return Domain("real", low, high, low_open, high_open)


def choice(*choices: str) -> Domain:
    return Domain("string", choices=tuple(choices))


PROBABILITY = real(0.0, 1.0)


def check_all(
    values: Mapping[str, Any],
    domains: Mapping[str, Domain],
    what: str,
    error: type[DomainError] = DomainError,
) -> dict[str, Any]:
    """Every value checked against its domain; a name without one is refused with the names allowed."""
    checked = {}
    for name, value in values.items():
        if name not in domains:
            raise error(f"{what}: unknown {name!r}; allowed: {', '.join(domains)}")
        checked[name] = domains[name].check(name, value, error)
    return checked


def describe_all(domains: Mapping[str, Domain]) -> str:
    """ "name (domain), ..." for help texts."""
    return "; ".join(f"{name} ({domain.describe()})" for name, domain in domains.items())


def _show(bound: float | None) -> str:
    if bound is None:
        return ""
    if float(bound).is_integer() and abs(bound) < 1e6:
        return str(int(bound))
    return f"{bound:g}"
