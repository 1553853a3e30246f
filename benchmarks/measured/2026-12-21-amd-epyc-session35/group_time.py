"""One group's chunk (ts_profile's group): a digest of its output state (bit-exactness) and its time."""

import hashlib
import json
import sys
import time

import jax
import numpy as np

sys.path.insert(0, sys.argv[1] + "/benchmarks")
from ts_profile import group_program

import importjax
from importjax.execution import ExecutionPolicy, configure_cpu_runtime

configure_cpu_runtime()
method, eval_every, updates = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
compiled, state, hparams, compile_s = group_program(
    method, eval_every, ExecutionPolicy.for_backend(), updates
)
out = jax.block_until_ready(compiled(state, hparams))
digest = hashlib.sha256()
for leaf in jax.tree.leaves(out):
    digest.update(
        np.asarray(
            jax.random.key_data(leaf) if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key) else leaf
        ).tobytes()
    )
times = []
for _ in range(3):
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(state, hparams))
    times.append(time.perf_counter() - t0)
print(
    json.dumps(
        {
            "code": importjax.__file__.split("/importjax/")[0],
            "method": method,
            "eval_every": eval_every,
            "updates": updates,
            "compile_s": round(compile_s, 2),
            "best_s": round(min(times), 3),
            "times": [round(t, 3) for t in times],
            "digest": digest.hexdigest()[:16],
        }
    )
)
