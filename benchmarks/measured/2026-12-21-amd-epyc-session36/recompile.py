"""After a restore, the informed chunk timed 3 times: as restored, budget committed, or from the host."""

import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from importjax.execution import configure_cpu_runtime
from importjax.runs import read_spec, restore_partial
from importjax.sweeps import Sweep

configure_cpu_runtime()
variant = sys.argv[2]
sweep = Sweep.create(read_spec(Path(sys.argv[1])), check_memory=False)
restore_partial(Path(sys.argv[1]), sweep)
run = dict(sweep.group_runs)["informed"]
if variant == "commit":
    run.state = run.state.replace(env_step_budget=jax.device_put(run.state.env_step_budget, jax.devices()[0]))
elif variant == "host":
    run.state = jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), run.state)
ts = []
for _ in range(3):
    t = time.perf_counter()
    run.step()
    ts.append(round(time.perf_counter() - t, 2))
print(variant, ts)
