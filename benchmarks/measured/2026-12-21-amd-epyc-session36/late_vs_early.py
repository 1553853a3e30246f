"""One setting's sweep, chunk times from a late checkpoint against a fresh start (same spec, same code)."""

import json
import sys
import time
from pathlib import Path

from importjax.execution import configure_cpu_runtime
from importjax.runs import read_spec, restore_partial
from importjax.sweeps import Sweep

configure_cpu_runtime()
d, order = Path(sys.argv[1]), sys.argv[2:]
spec = read_spec(d)
for which in order:
    sweep = Sweep.create(spec, check_memory=False)
    chunk = restore_partial(d, sweep) if which == "late" else (sweep.start() or 0)
    sweep.step()
    before = {n: r.busy_seconds for n, r in sweep.group_runs}
    walls = []
    for _ in range(4):
        t = time.perf_counter()
        sweep.step()
        walls.append(round(time.perf_counter() - t, 3))
    busy = {n: round((r.busy_seconds - before[n]) / 4, 3) for n, r in sweep.group_runs}
    print(
        json.dumps({"which": which, "from_chunk": chunk, "walls": walls, "busy_per_chunk": busy}), flush=True
    )
