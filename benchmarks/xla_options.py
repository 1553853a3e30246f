"""XLA compile options from the command line (`--xla-option xla_NAME=VALUE`), added to a policy."""

import dataclasses
from typing import Any

from importjax.sweeps.backend import ExecutionPolicy


def parse_compiler_option(text: str) -> tuple[str, bool | int | float | str]:
    """`NAME=VALUE` of an XLA option (`xla_cpu_use_fusion_emitters=false`); VALUE as bool, int, float
    or text."""
    name, separator, value = text.partition("=")
    if not separator or not name.startswith("xla_"):
        raise ValueError(f"XLA option {text!r}: expected xla_NAME=VALUE")
    if value in ("true", "false"):
        return name, value == "true"
    for kind in (int, float):
        try:
            return name, kind(value)
        except ValueError:
            pass
    return name, value


def with_compiler_options(policy: ExecutionPolicy, options: dict[str, Any]) -> ExecutionPolicy:
    """`policy` with `options` added to its XLA compile options (replacing those of the same name)."""
    merged = {**dict(policy.compiler_options), **options}
    return dataclasses.replace(policy, compiler_options=tuple(merged.items()))
