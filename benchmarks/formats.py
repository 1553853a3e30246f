"""How BENCHMARKS.md writes a row's figures: the machine, a citation, a rate."""

from __future__ import annotations


def machine(row: dict) -> str:
    """The CPU model as /proc/cpuinfo names it, /FAMILY where the CPU family was recorded, ? where not."""
    name = row.get("cpu") or "?"
    return name + (f"/{row['cpu_family']}" if "cpu_family" in row else "")


def cite(row: dict) -> str:
    return f"{machine(row)}, {row['date']}, `{row['commit']}`"


def rate(value) -> str:
    """A rate to three significant figures, in k or M; a [low, high] pair as a range."""
    if isinstance(value, list):
        return "–".join(rate(v) for v in value)
    if value is None:
        return ""
    for scale, unit in ((1e6, " M"), (1e3, " k")):
        if value >= scale:
            number = value / scale
            digits = 2 if number < 10 else 1 if number < 100 else 0
            return f"{number:.{digits}f}{unit}"
    return f"{value:g}"
