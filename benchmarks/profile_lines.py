"""Where one group's chunk spends its time, by source line: jax.profiler's trace of the compiled program.

    python benchmarks/profile_lines.py [--method ts] [--belief sampled|mean] [--updates 10] [--top 25]
compiles `ts_profile.py`'s group (bandit K = 10, hs 32, M = 4, 3 vmapped runs, `--updates` updates
with an evaluation every 10), traces `--calls` calls of it and attributes each XLA thunk's self time
(the time of the thunks nested in it, a while loop's body say, subtracted) to the innermost line of
this project's code the thunk came from (its HLO metadata's stack frame). A fusion is named by its
root, so the ops fused into it count on the root's line. Tracing slows every thunk by a roughly
fixed amount, so read the shares, not the milliseconds: lines that run many small thunks (random
words, the rolled threefry loops) are overstated against lines of few large ones. TS's 50-update
chunk ran 7× slower traced (17 s against 2.3 s) and the trace took 12 GB, hence the short default.
One JSON line per source line, largest first.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import re
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
from ts_profile import group_program  # benchmarks/ is the script's directory

import importjax.networks as networks
from importjax.execution import ExecutionPolicy, configure_cpu_runtime

PROJECT = str(Path(__file__).resolve().parents[1]) + "/"


def _section(hlo: str, name: str, pattern: str) -> dict[int, tuple[str, ...]]:
    body = hlo.split(f"\n{name}\n", 1)[1].split("\n\n", 1)[0]
    return {int(match[0]): match[1:] for match in re.findall(pattern, body)}


def source_lines(hlo: str) -> dict[str, str]:
    """Each HLO instruction's innermost frame in this project's files, as 'path:line function'."""
    files = _section(hlo, "FileNames", r'(\d+) "(.*)"()')
    functions = _section(hlo, "FunctionNames", r'(\d+) "(.*)"()')
    locations = _section(
        hlo, "FileLocations", r"(\d+) \{file_name_id=(\d+) function_name_id=(\d+) line=(\d+)"
    )
    frames = _section(hlo, "StackFrames", r"(\d+) \{file_location_id=(\d+) parent_frame_id=(\d+)")

    def innermost(frame: int) -> str:
        seen = set()
        while frame in frames and frame not in seen:
            seen.add(frame)
            location, parent = (int(x) for x in frames[frame])
            file_id, function_id, line = (int(x) for x in locations[location])
            path = files[file_id][0]
            if path.startswith(PROJECT) and "site-packages" not in path and "/benchmarks/" not in path:
                return f"{path[len(PROJECT) :]}:{line} {functions[function_id][0]}"
            frame = parent
        return "(no project frame: the loops' own bookkeeping, copies)"

    return {
        name: innermost(int(frame))
        for name, frame in re.findall(r"%([\w.\-]+) = .*?stack_frame_id=(\d+)", hlo)
    }


def self_times(trace_file: str, names: set[str]) -> collections.Counter:
    """Each instruction's total self time in ns over the trace: its events less the events nested in them."""
    own = collections.Counter()
    for plane in jax.profiler.ProfileData.from_file(trace_file).planes:
        for line in plane.lines:
            events = sorted(
                (e for e in line.events if e.name in names), key=lambda e: (e.start_ns, -e.duration_ns)
            )
            open_events: list[tuple[int, str]] = []  # (end, name), innermost last
            for event in events:
                while open_events and open_events[-1][0] <= event.start_ns:
                    open_events.pop()
                own[event.name] += event.duration_ns
                if open_events:
                    own[open_events[-1][1]] -= event.duration_ns
                open_events.append((event.end_ns, event.name))
    return own


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="ts")
    parser.add_argument("--belief", choices=["sampled", "mean"], default="sampled")
    parser.add_argument("--updates", type=int, default=10, help="updates per chunk, a multiple of 10")
    parser.add_argument("--calls", type=int, default=1)
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    if args.belief == "mean":  # not a sampler: the Beta's mean in its place, as ts_profile.py --belief mean
        networks.Beta._sample_n = lambda self, key, n: jnp.broadcast_to(self.mean(), (n, *self.batch_shape))
    compiled, state, hparams, _ = group_program(args.method, 10, ExecutionPolicy.for_backend(), args.updates)
    where = source_lines(compiled.as_text())
    jax.block_until_ready(compiled(state, hparams))
    directory = tempfile.mkdtemp()
    with jax.profiler.trace(directory):
        for _ in range(args.calls):
            jax.block_until_ready(compiled(state, hparams))
    (trace_file,) = glob.glob(f"{directory}/**/*.xplane.pb", recursive=True)
    by_line = collections.Counter()
    for name, ns in self_times(trace_file, set(where)).items():
        by_line[where[name]] += ns
    total = sum(by_line.values())
    print(
        json.dumps(
            {
                "method": args.method,
                "belief": args.belief,
                "traced_ms_per_call": round(total / args.calls / 1e6, 1),
            }
        )
    )
    for line, ns in by_line.most_common(args.top):
        print(
            json.dumps(
                {"share": round(ns / total, 4), "ms_per_call": round(ns / args.calls / 1e6, 2), "line": line}
            )
        )


if __name__ == "__main__":
    main()
