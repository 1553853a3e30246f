"""The Findings of BENCHMARKS.md: one sentence each, its figures read from benchmarks/results.jsonl rows."""

from __future__ import annotations

from benchmarks.formats import cite, rate


def latest(rows: list[dict], benchmark: str, **match) -> dict:
    """The last row of `benchmark` whose fields match, a finding's own rows included only if asked for."""
    match.setdefault("finding", None)
    found = [r for r in rows if r["benchmark"] == benchmark and all(r.get(k) == v for k, v in match.items())]
    return found[-1]


def paper(rows: list[dict], **match) -> list[dict]:
    return [
        r
        for r in rows
        if r["benchmark"] == "throughput.py" and r.get("scenario") == "paper-table1" and "finding" not in r
        if all(r.get(k) == v for k, v in match.items())
    ]


def table_now(rows: list[dict]) -> str:
    r = paper(rows)[-1]
    hours = r["wall_s"] / r["chunks"] * 2000 / 3600  # a setting at 4e7 env steps is 2000 chunks
    return (
        f"At {rate(r['env_steps_per_s'])} env steps/s ({cite(r)}) `importjax reproduce table1 --budget "
        f"40000000` would take about {hours:.1f} h plus compiles."
    )


def compile_bound(rows: list[dict]) -> str:
    now = [
        r
        for r in rows
        if r["benchmark"] == "compile_times.py" and r["date"] == latest(rows, "compile_times.py")["date"]
    ]
    older = [r for r in rows if r["benchmark"] == "compile_times.py" and r["commit"] == "b5aa60b"]
    ts = [r["by_method"]["ts"]["total_s_max"] for r in older]
    return (
        f"All {sum(r['programs'] for r in now)} paper-preset programs compile in ≤ "
        f"{max(r['max_total_s'] for r in now)} s ({cite(now[-1])}); TS's K = 5 program took "
        f"{min(ts)}–{max(ts)} s on {cite(older[0])}."
    )


def randoms_ahead(rows: list[dict]) -> str:
    before, after = paper(rows, commit="b35e727"), paper(rows, commit="b1eafc0")
    pairs = zip(before, after, strict=True)
    ratios = ", ".join(f"{a['env_steps_per_s'] / b['env_steps_per_s']:.2f}×" for b, a in pairs)
    return (
        "On the CPU each threefry hash is a rolled while loop of tiny thunks; drawing the randoms before the "
        f"rollout's scan made the table {ratios} faster ({cite(after[0])}, against `b35e727`)."
    )


def optimization_level(rows: list[dict]) -> str:
    found = [r for r in rows if r.get("finding") == "optimization-level"]
    pairs, gains = [], []
    for scenario in dict.fromkeys(r["scenario"] for r in found):
        o3, o2 = (
            next(r for r in found if r["scenario"] == scenario and r["optimization_level"] == n)
            for n in (3, 2)
        )
        gains.append(1 - o2["compile_s"] / o3["compile_s"])
        pairs.append(
            f"{scenario} {o3['compile_s']} → {o2['compile_s']} s, "
            f"{rate(o3['env_steps_per_s'])} → {rate(o2['env_steps_per_s'])}"
        )
    return (
        f"`xla_backend_optimization_level` 2 (the CPU policy's) compiles {min(gains):.0%}–{max(gains):.0%} "
        f"faster than XLA's default 3 and runs as fast: {'; '.join(pairs)} ({cite(found[0])})."
    )


def fusion_emitters(rows: list[dict]) -> str:
    found = {r["fusion_emitters"]: r["by_method"] for r in rows if r.get("finding") == "fusion-emitters"}
    slow = [
        found["default"][m]["env_steps_per_busy_s"][i] / found["off"][m]["env_steps_per_busy_s"][1 - i]
        for m in found["off"]
        for i in (0, 1)
    ]
    tests = {
        (r["cache"], r["fusion_emitters"]): r
        for r in rows
        if r["benchmark"] == "test suite" and "clean_clone" not in r
    }
    where = next(r for r in rows if r.get("finding") == "fusion-emitters")
    return (
        f"`--xla_cpu_use_fusion_emitters=false` runs TS and IMPORT {min(slow):.1f}–{max(slow):.1f}× slower "
        f"({cite(where)}) but runs the cold test suite in {tests['empty', 'off']['pytest_s']:.0f} s against "
        f"{tests['empty', 'default']['pytest_s']:.0f} s ({cite(tests['empty', 'off'])}): only the tests "
        "set it."
    )


def conv_in_scan(rows: list[dict]) -> str:
    r = latest(rows, "conv_in_scan.py", finding="conv-in-scan")
    xla, patches = r["by_variant"]["xla_conv"], r["by_variant"]["conv_as_patches"]
    return (
        f"In `lax.scan` XLA's CPU convolution gradient is slow (jax-ml/jax#12868): {r['updates']} encoder "
        f"updates took {xla['scan_s']} s in a scan, {xla['separate_s']} s as separate calls, "
        f"{patches['scan_s']} s in a scan with `networks.layers.conv_as_patches`, which the encoder uses "
        f"({cite(r)})."
    )


def observation_table(rows: list[dict]) -> str:
    before = next(r for r in rows if r.get("finding") == "observation-table")
    after = latest(rows, "throughput.py", scenario="maze3d")
    return (
        f"Maze3d's evaluation encodes each possible frame once: {after['eval_s']} s against "
        f"{before['eval_s']} s frame by frame ({cite(after)}, against `{before['commit']}`)."
    )


def core_count(rows: list[dict]) -> str:
    r = latest(rows, "group_time.py", finding="core-count")
    digests = r["state_sha256_16"]
    return (
        f"Bits depend on the core count: IMPORT's chunk state hashes to `{digests['taskset -c 0,1']}` under "
        f"`taskset -c 0,1`, `{digests['taskset -c 0']}` under `taskset -c 0` ({cite(r)})."
    )


def wedge(rows: list[dict]) -> str:
    found = [r for r in rows if r.get("finding") == "wedge"]
    hung = [r for r in found if r["hung"]]
    calm = [r for r in found if not r["hung"]]
    return (
        f"XLA's CPU client can wedge (threads in `futex_wait`): the probe at 24 runs hung in "
        f"{sum(r['hung'] for r in hung)} of {sum(r['tries'] for r in hung)} tries, flags or not "
        f"({cite(hung[0])}), in 0 of {sum(r['tries'] for r in calm)} on {cite(calm[0])}."
    )


def brax_spring(rows: list[dict]) -> str:
    def at(pipeline: str) -> dict:
        return latest(rows, "brax_pipelines.py", env="halfcheetah", pipeline=pipeline, envs=128)

    spring, positional = at("spring"), at("positional")
    return (
        f"brax's spring pipeline steps HalfCheetah {spring['steps_per_s'] / positional['steps_per_s']:.1f}× "
        f"as fast as positional ({cite(spring)}); halfcheetah-vel uses it."
    )


def probe_ratio(rows: list[dict]) -> str:
    found = [r for r in rows if r["benchmark"] == "throughput.py" and r.get("probe_env_steps_per_s")]
    ratios = ", ".join(f"{r['env_steps_per_s'] / r['probe_env_steps_per_s']:.2f}×" for r in found)
    return f"At 256 episodes per update IMPORT(β>0) trains at {ratios} the probe's rate ({cite(found[-1])})."


def diagnostics_cost(rows: list[dict]) -> str:
    with_them, without = (latest(rows, "throughput.py", commit=c) for c in ("71ceef4", "5cc6b60"))
    return (
        "Recording the training diagnostics costs no measurable throughput: Table 1's benchmark ran "
        f"{rate(with_them['env_steps_per_s'])} env steps/s with them ({cite(with_them)}) and "
        f"{rate(without['env_steps_per_s'])} without ({cite(without)}), back to back; runs spread more."
    )


FINDINGS = (
    table_now,
    diagnostics_cost,
    compile_bound,
    randoms_ahead,
    optimization_level,
    fusion_emitters,
    conv_in_scan,
    observation_table,
    core_count,
    wedge,
)
