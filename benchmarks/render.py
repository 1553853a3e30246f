"""Write BENCHMARKS.md from benchmarks/results.jsonl.

python -m benchmarks.render           # rewrites BENCHMARKS.md
python -m benchmarks.render --check   # exit status 1 if BENCHMARKS.md differs from what it would write
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from benchmarks.findings import FINDINGS
from benchmarks.formats import cite, rate

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results.jsonl"
DOC = HERE.parent / "BENCHMARKS.md"
METHODS = ("ts", "rnn", "ti", "import-b0", "import", "informed")
NAMES = {"ts": "TS", "rnn": "RNN", "ti": "TI", "import-b0": "IMPORT(β=0)", "import": "IMPORT(β>0)"}


def load(path: Path = RESULTS) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def args(row: dict) -> str:
    words, module = row["command"].split(), row["benchmark"].removesuffix(".py")
    start = 2 if words[:2] == ["python", f"benchmarks/{row['benchmark']}"] else 0
    start = 3 if words[:3] == ["python", "-m", f"benchmarks.{module}"] else start
    return "`" + " ".join(words[start:]) + "`" if words[start:] else "(defaults)"


def table(header: list[str], lines: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return out + ["| " + " | ".join(str(cell) for cell in line) + " |" for line in lines] + [""]


def rows_of(rows: list[dict], benchmark: str, **match) -> list[dict]:
    return [
        r
        for r in rows
        if r["benchmark"] == benchmark
        and "finding" not in r
        and all((r.get(k) == v) if v is not None else k not in r for k, v in match.items())
    ]


def where(row: dict) -> list[str]:
    return [cite(row) + (" †" if row.get("shared_cores") else "")]


WHERE = ["CPU, date, commit"]


def throughput(rows: list[dict]) -> list[str]:
    paper = [r for r in rows_of(rows, "throughput.py") if r["scenario"].startswith("paper-")]
    lines = []
    for r in paper:
        methods = [rate(r["by_method"].get(m, {}).get("env_steps_per_busy_s")) for m in METHODS]
        lines.append([*where(r), f"**{rate(r['env_steps_per_s'])}**", *methods])
    header = [*WHERE, "whole", *(NAMES.get(m, m) for m in METHODS)]
    single = [r for r in rows_of(rows, "throughput.py") if not r["scenario"].startswith("paper-")]
    lines2 = [
        [*where(r), args(r), rate(r["env_steps_per_s"]), r["compile_s"], r.get("eval_share", "")]
        + [rate(r.get("probe_env_steps_per_s"))]
        for r in single
    ]
    return [
        "## Training throughput: `throughput.py`",
        "",
        "`python -m benchmarks.throughput --scenario paper-table1 --chunks 2` runs Table 1's learners at the "
        "paper's protocol as `importjax reproduce table1` does (M = 4, 3 seeds, evaluation every 10 updates, "
        "cold cache) and times 2 chunks per setting after a compiling one: env steps/s over the wall time, "
        "per method over its groups' own time.",
        "",
        *table(header, lines),
        "`python -m benchmarks.throughput --scenario NAME` times one group's IMPORT(β>0) training step "
        "(rollouts, losses, Adam, evaluation); probe: a lean GRU trainer outside this repository, run "
        "beside it.",
        "",
        *table([*WHERE, "arguments", "env steps/s", "compile s", "eval share", "probe"], lines2),
    ]


def compile_times(rows: list[dict]) -> list[str]:
    lines = []
    for r in rows_of(rows, "compile_times.py"):
        others = [m["total_s_max"] for name, m in r["by_method"].items() if name != r["slowest_method"]]
        slowest = r["by_method"][r["slowest_method"]]
        span = f"{slowest['total_s_min']}–{slowest['total_s_max']}"
        if slowest["total_s_min"] == slowest["total_s_max"]:
            span = str(slowest["total_s_max"])
        lines.append(
            [*where(r), args(r), r["programs"], f"{NAMES.get(r['slowest_method'])} {span}", max(others)]
        )
    return [
        "## Compile time per program: `compile_times.py`",
        "",
        "`python -m benchmarks.compile_times --preset table1` lowers and compiles each chunk program of a "
        "paper preset as the sweep does, one at a time, no persistent cache (seconds):",
        "",
        *table([*WHERE, "arguments", "programs", "slowest", "others ≤"], lines),
    ]


def scaling(rows: list[dict]) -> list[str]:
    out = [
        "## Vmapped runs: `scaling.py`",
        "",
        "`python -m benchmarks.scaling` times the bandit IMPORT(β>0) step per episodes per update (16, 256) "
        "and vmapped runs: env steps/s of all runs, and time per run-update against one run (×).",
        "",
    ]
    for r in rows_of(rows, "scaling.py"):
        envs = sorted({p["envs_per_update"] for p in r["points"]})
        runs = sorted({p["runs"] for p in r["points"]})
        at = {(p["envs_per_update"], p["runs"]): p for p in r["points"]}
        lines = []
        for n in runs:
            line: list = [n]
            for e in envs:
                p, one = at.get((e, n)), at.get((e, runs[0]))
                relative = p["seconds_per_run_update"] / one["seconds_per_run_update"] if p and one else None
                line += [rate(p["env_steps_per_s"]), f"{relative:.2f}"] if p else ["", ""]
            lines.append(line)
        header = ["runs"] + [f"{e}: {h}" for e in envs for h in ("rate", "×")]
        out += [f"{cite(r)}, {args(r)}:", "", *table(header, lines)]
    return out


def memory(rows: list[dict]) -> list[str]:
    lines = [
        [*where(r), r["groups"], r["runs"], r["all_train_states_gib"]]
        + [
            f"{r['largest_chunk_gib']} ({NAMES.get(r['largest_chunk_method'])})",
            r["bound_gib"],
            r["peak_rss_gib"],
        ]
        for r in rows_of(rows, "memory.py")
    ]
    header = [*WHERE, "groups", "runs", "train states", "largest chunk", "bound", "peak RSS"]
    return [
        "## Memory of a paper grid: `memory.py`",
        "",
        "`python -m benchmarks.memory` plans Table 1's K = 10, μ_max = 0.9 setting, every method, the "
        "paper's grid, 3 seeds, and reads XLA's memory analysis of each chunk (GiB; bound: train states "
        "plus the largest chunk).",
        "",
        *table(header, lines),
    ]


def envs(rows: list[dict]) -> list[str]:
    lines = [
        [*where(r), f"{r['envs']}×{r['steps']}", name, rate(e["steps_per_s"]), e["compile_s"]]
        for r in rows_of(rows, "envs.py")
        for name, e in r["by_env"].items()
    ]
    brax = [
        [
            *where(r),
            f"{r['env']}, {r['pipeline']}",
            r["envs"],
            rate(r["steps_per_s"]),
            r["compile_and_first_run_s"],
        ]
        for r in rows_of(rows, "brax_pipelines.py")
    ]
    return [
        "## Environments: `envs.py`, `brax_pipelines.py`",
        "",
        "`python -m benchmarks.envs` steps each family's vmapped envs in one jitted scan, random actions, "
        "beside gymnax's CartPole-v1.",
        "",
        *table([*WHERE, "envs × steps", "env", "steps/s", "compile s"], lines),
        "`python -m benchmarks.brax_pipelines ENV:PIPELINE ...` steps brax's own environments alike.",
        "",
        *table([*WHERE, "env, pipeline", "envs", "steps/s", "first call s"], brax),
    ]


def sweeps(rows: list[dict]) -> list[str]:
    chunks = [
        [*where(r), args(r), rate(r["env_steps_per_s"]), r["first_chunk_s"]]
        for r in rows_of(rows, "sweep_chunks.py")
    ]
    quick = [
        [*where(r), r["install_s"], r["sweep_cold_cache_s"], r["sweep_warm_cache_s"]]
        for r in rows_of(rows, "quickstart")
    ]
    tests = [
        [*where(r), "`.ci/run`" if r.get("clean_clone") else "pytest", r["cache"], r["fusion_emitters"]]
        + [r["pytest_s"]]
        for r in rows_of(rows, "test suite")
    ]
    return [
        "## Sweeps, quickstart, tests",
        "",
        "`python -m benchmarks.sweep_chunks` times `Sweep` itself on one group, after its first chunk.",
        "",
        *table([*WHERE, "arguments", "env steps/s", "first chunk s"], chunks),
        "The quickstart, `importjax sweep --out runs/quickstart`, on a clean clone (seconds):",
        "",
        *table([*WHERE, "install", "empty cache", "warm cache"], quick),
        f"The {tests_count(rows)} tests, `python -m pytest -q -n 2` or `bash .ci/run` on a clean clone "
        "(seconds; XLA's fusion emitters on, or off as `tests/conftest.py` sets):",
        "",
        *table([*WHERE, "run", "cache", "emitters", "s"], tests),
    ]


def tests_count(rows: list[dict]) -> str:
    return "/".join(str(n) for n in dict.fromkeys(r["tests"] for r in rows_of(rows, "test suite")))


def findings(rows: list[dict]) -> list[str]:
    return ["## Findings", "", *(f"- {finding(rows)}" for finding in FINDINGS), ""]


SECTIONS = (throughput, compile_times, scaling, memory, envs, sweeps, findings)


def render(rows: list[dict]) -> str:
    lines = [
        "# Benchmarks",
        "",
        "Written by `python -m benchmarks.render` from `benchmarks/results.jsonl`; `--log` on a benchmark's "
        "command appends its row. All rows: 2-core CPUs, named as /proc/cpuinfo does (/family where "
        "recorded, ? where not); †: cores shared with other work; compare rows of one date and machine.",
        "",
    ]
    for section in SECTIONS:
        lines += section(rows)
    return "\n".join(lines).rstrip() + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if BENCHMARKS.md is not up to date")
    options = parser.parse_args()
    text = render(load())
    if options.check:
        if not DOC.exists() or DOC.read_text() != text:
            print("BENCHMARKS.md differs from benchmarks/results.jsonl; run python -m benchmarks.render")
            sys.exit(1)
        return
    DOC.write_text(text)


if __name__ == "__main__":
    main()
