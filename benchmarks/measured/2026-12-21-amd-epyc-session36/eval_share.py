"""One group's 50-update chunk (ts_profile's, METHOD), an evaluation every 10 against every 50 updates."""

import json
import sys
import time

sys.path.insert(0, "/work/main/benchmarks")
import jax
from ts_profile import group_program

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
method = sys.argv[1]
for every in (10, 50, 10, 50):
    compiled, state, hparams, c = group_program(method, every, ExecutionPolicy.for_backend(), 50)
    jax.block_until_ready(compiled(state, hparams))
    ts = []
    for _ in range(3):
        t = time.perf_counter()
        jax.block_until_ready(compiled(state, hparams))
        ts.append(round(time.perf_counter() - t, 3))
    print(
        json.dumps({"method": method, "eval_every": every, "compile_s": round(c, 1), "times": ts}), flush=True
    )
