"""Append a benchmark's measurement to benchmarks/results.jsonl, the log BENCHMARKS.md is rendered from.

    from benchmarks.log import add_argument, append
    add_argument(parser)                    # adds --log [PATH]
    append("throughput.py", command(), path=args.log, env_steps_per_s=...)

Each row gets the machine (CPU model as /proc/cpuinfo names it, its family and model numbers, the cores
this process may use), the date, the commit (with `dirty` when tracked files differ from it), the jax
version and XLA_FLAGS, then the figures as named fields.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results.jsonl"


def add_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--log",
        nargs="?",
        const=str(RESULTS),
        metavar="PATH",
        help="append the measurement to PATH (default benchmarks/results.jsonl; off when not given)",
    )


def command() -> str:
    """The command line that ran this benchmark, as it would be retyped from the repository root
    (`python -m benchmarks.NAME ...`; --log left out: it does not change what is measured)."""
    argv, skip = [], False
    for i, arg in enumerate(sys.argv[1:]):
        if skip:
            skip = False
            continue
        if arg == "--log":
            following = sys.argv[i + 2] if i + 2 < len(sys.argv) else ""
            skip = bool(following) and not following.startswith("-")
            continue
        if not arg.startswith("--log="):
            argv.append(arg)
    script = Path(sys.argv[0]).resolve()
    name = ["-m", f"benchmarks.{script.stem}"] if script.parent == HERE else [sys.argv[0]]
    return shlex.join(["python", *name, *argv])


def cpu() -> dict:
    """Model name, family and model number as /proc/cpuinfo gives them; the cores this process may use."""
    info: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            info.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    row: dict = {"cpu": info.get("model name") or platform.processor() or platform.machine()}
    for key, field in (("cpu family", "cpu_family"), ("model", "cpu_model")):
        if info.get(key, "").isdigit():
            row[field] = int(info[key])
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
    row["cores"] = len(cores)
    return row


def commit() -> dict:
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True).stdout.strip()

    row: dict = {"commit": git("rev-parse", "--short", "HEAD") or None}
    if git("status", "--porcelain", "--untracked-files=no"):
        row["dirty"] = True
    return row


def append(benchmark: str, command: str, path: str | os.PathLike | None = RESULTS, **figures) -> dict:
    """Write one row (benchmark, command, machine, date, commit, figures) to `path`; None writes nothing.
    Returns the row."""
    row = {"benchmark": benchmark, "command": command, **cpu()}
    row["date"] = datetime.date.today().isoformat()
    row.update(commit())
    if "jax" in sys.modules:
        row["jax"] = sys.modules["jax"].__version__
    if os.environ.get("XLA_FLAGS"):
        row["xla_flags"] = os.environ["XLA_FLAGS"]
    row.update(figures)
    if path is not None:
        with open(path, "a") as file:
            file.write(json.dumps(row, ensure_ascii=False) + "\n")
    return row
