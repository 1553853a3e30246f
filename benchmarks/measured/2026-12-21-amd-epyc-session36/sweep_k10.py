"""K=10 sweep chunks: METHODS (comma list or all) with CONCURRENT groups; per-chunk wall and busy."""

import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import importjax
from importjax.execution import ExecutionPolicy, configure_cpu_runtime
from importjax.runs import read_spec
from importjax.sweeps import Sweep

configure_cpu_runtime()
spec = read_spec(Path(sys.argv[1]))
methods = sys.argv[2]
spec = dataclasses.replace(spec, seeds=int(os.environ.get("SEEDS", spec.seeds)))
if methods != "all":
    spec = dataclasses.replace(spec, methods=tuple(methods.split(",")))
policy = dataclasses.replace(ExecutionPolicy.for_backend(), concurrent_groups=int(sys.argv[3]))
sweep = Sweep.create(spec, policy, check_memory=False)
sweep.start()
sweep.step()
before = {n: r.busy_seconds for n, r in sweep.group_runs}
walls = []
for _ in range(4):
    t = time.perf_counter()
    sweep.step()
    walls.append(round(time.perf_counter() - t, 3))
busy = {n: round((r.busy_seconds - before[n]) / 4, 3) for n, r in sweep.group_runs if r.trainer.method.learns}
print(
    json.dumps(
        {
            "code": importjax.__file__.split("/importjax/")[0],
            "methods": methods,
            "concurrent": policy.concurrent_groups,
            "seeds": spec.seeds,
            "walls": walls,
            "busy_per_chunk": busy,
        }
    ),
    flush=True,
)
