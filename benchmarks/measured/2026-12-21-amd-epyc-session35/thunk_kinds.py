"""Thunk events per call of one group's chunk, by HLO opcode kind, and the untraced time per call."""

import collections
import glob
import json
import re
import sys
import tempfile
import time

sys.path.insert(0, __import__("os").environ.get("CODE", "/work/main") + "/benchmarks")
import jax
from profile_lines import self_times, source_lines
from ts_profile import group_program

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
method, updates = sys.argv[1], int(sys.argv[2])
compiled, state, hparams, _ = group_program(method, 10, ExecutionPolicy.for_backend(), updates)
hlo = compiled.as_text()
kinds = {}
for name, op in re.findall(r"%([\w.\-]+) = \S+(?:\{[^}]*\})? (\w[\w-]*)\(", hlo):
    kinds[name] = op
# fusion kinds
for name, kind in re.findall(r"%([\w.\-]+) = .*? fusion\(.*?kind=(\w+)", hlo):
    kinds[name] = "fusion:" + kind
jax.block_until_ready(compiled(state, hparams))
t0 = time.perf_counter()
for _ in range(3):
    jax.block_until_ready(compiled(state, hparams))
untraced = (time.perf_counter() - t0) / 3
d = tempfile.mkdtemp()
with jax.profiler.trace(d):
    jax.block_until_ready(compiled(state, hparams))
(f,) = glob.glob(f"{d}/**/*.xplane.pb", recursive=True)
count = collections.Counter()
for plane in jax.profiler.ProfileData.from_file(f).planes:
    for line in plane.lines:
        for e in line.events:
            if e.name in kinds:
                count[kinds[e.name]] += 1
own = self_times(f, set(kinds))
by_kind = collections.Counter()
for n, ns in own.items():
    by_kind[kinds[n]] += ns
total = sum(by_kind.values())
print(
    json.dumps(
        {
            "method": method,
            "updates": updates,
            "untraced_s": round(untraced, 3),
            "traced_s": round(total / 1e9, 3),
            "events": sum(count.values()),
            "untraced_us_per_event": round(untraced * 1e6 / sum(count.values()), 2),
        }
    )
)
for k, ns in by_kind.most_common(15):
    print(
        json.dumps(
            {
                "kind": k,
                "events": count[k],
                "share": round(ns / total, 3),
                "traced_us_per_event": round(ns / 1e3 / max(count[k], 1), 2),
            }
        )
    )
# the copies with the most events: their shapes and where they sit
lines = {m.group(1): m.group(0) for m in re.finditer(r"%([\w.\-]+) = [^\n]*", hlo)}
copies = collections.Counter()
for plane in jax.profiler.ProfileData.from_file(f).planes:
    for line in plane.lines:
        for e in line.events:
            if kinds.get(e.name) == "copy":
                copies[e.name] += 1
shapes = collections.Counter()
for n, c in copies.items():
    shapes[lines[n].split(" = ")[1].split(" copy(")[0]] += c
for s, c in shapes.most_common(12):
    print(c, s)
for n, c in copies.most_common(8):
    print(c, lines[n][:300])
# the share under threefry (by the instruction's op_name metadata, or inside a threefry while body)
opname = {m.group(1): m.group(2) for m in re.finditer(r"%([\w.\-]+) = [^\n]*?op_name=\"([^\"]*)\"", hlo)}
# computations named like threefry: instructions inside them
in_threefry = set()
for comp in re.split(r"\n\n", hlo):
    header = comp.strip().splitlines()[0] if comp.strip() else ""
    names = re.findall(r"%([\w.\-]+) = ", comp)
    if "threefry" in header:
        in_threefry.update(names)
tf_ns = sum(ns for n, ns in own.items() if "threefry" in opname.get(n, "") or n in in_threefry)
tf_events = 0
for plane in jax.profiler.ProfileData.from_file(f).planes:
    for line in plane.lines:
        for e in line.events:
            if e.name in kinds and ("threefry" in opname.get(e.name, "") or e.name in in_threefry):
                tf_events += 1
print(json.dumps({"threefry_share_traced": round(tf_ns / total, 3), "threefry_events": tf_events}))
dtype = {n: lines[n].split(" = ", 1)[1].split("[", 1)[0].lstrip("(") for n in kinds if n in lines}
u_ns = sum(ns for n, ns in own.items() if dtype.get(n, "").startswith("u32"))
u_ev = 0
for plane in jax.profiler.ProfileData.from_file(f).planes:
    for line in plane.lines:
        for e in line.events:
            if dtype.get(e.name, "").startswith("u32"):
                u_ev += 1
print(json.dumps({"u32_output_share_traced": round(u_ns / total, 3), "u32_events": u_ev}))

where = source_lines(hlo)
ev_by_line = collections.Counter()
ns_by_line = collections.Counter()
for plane in jax.profiler.ProfileData.from_file(f).planes:
    for line in plane.lines:
        for e in line.events:
            if e.name in kinds and dtype.get(e.name, "").startswith("u32"):
                ev_by_line[where.get(e.name, "?")] += 1
for n, ns in own.items():
    if dtype.get(n, "").startswith("u32"):
        ns_by_line[where.get(n, "?")] += ns
for source, c in ev_by_line.most_common(12):
    print("u32 events", c, round(ns_by_line[source] / total, 3), source)
noframe = collections.Counter(
    {n: ns for n, ns in own.items() if where.get(n, "?").startswith("(no project") or n not in where}
)
evc = collections.Counter()
for plane in jax.profiler.ProfileData.from_file(f).planes:
    for line in plane.lines:
        for e in line.events:
            if e.name in noframe:
                evc[e.name] += 1
print("noframe share", round(sum(noframe.values()) / total, 3))
for n, ns in noframe.most_common(25):
    print(round(ns / total, 4), evc[n], lines.get(n, n)[:230])
