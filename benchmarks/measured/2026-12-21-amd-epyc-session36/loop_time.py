"""One group's 50-update chunk, timed 8 times once /tmp/go exists (to start two processes together)."""

import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, "/work/main/benchmarks")
import jax
from ts_profile import group_program

from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
compiled, state, hparams, c = group_program(sys.argv[1], 10, ExecutionPolicy.for_backend(), 50)
jax.block_until_ready(compiled(state, hparams))
Path(sys.argv[2]).write_text("ready")

while not os.path.exists("/tmp/go"):
    time.sleep(0.05)
ts = []
for _ in range(8):
    t = time.perf_counter()
    jax.block_until_ready(compiled(state, hparams))
    ts.append(round(time.perf_counter() - t, 3))
print(json.dumps({"method": sys.argv[1], "pin": sys.argv[3], "times": ts}))
