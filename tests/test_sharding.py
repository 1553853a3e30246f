"""The sweep axis split over several devices gives the same results as one device."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = """
import json, jax, importjax
result = importjax.sweep(
    "bandit", {"num_arms": 3, "max_steps_in_episode": 10, "rho": 0.2}, methods=["import", "ucb"], seeds=3,
    total_env_steps=2000, grid={"episodes_per_update": [4], "hidden_size": [8], "task_embedding_size": [4]},
    eval_every=5, eval_episodes=10, evals_per_chunk=2,
)
records = {
    name: {f: getattr(r, f).tolist() for f in ("env_steps", "val_return", "test_return", "valid")}
    for name, r in result.methods.items()
}
diagnostics = {name: {k: v.tolist() for k, v in r.diagnostics.items()} for name, r in result.methods.items()}
print(json.dumps({"devices": jax.device_count(), "summary": result.summary(), "records": records,
                  "diagnostics": diagnostics}))
"""


def run(devices: int) -> dict:
    flags = f"{os.environ['XLA_FLAGS']} --xla_force_host_platform_device_count={devices}"
    env = {**os.environ, "XLA_FLAGS": flags}  # conftest's cache and XLA flags
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # two processes of their own with 1 and 2 virtual devices, about a minute
def test_two_devices_equal_one():
    one, two = run(1), run(2)
    assert one["devices"] == 1 and two["devices"] == 2
    # 3 seeds on 2 devices: the run axis is padded to 4, and the padding never shows.
    assert one["summary"] == two["summary"]
    assert one["records"] == two["records"]
    # The diagnostics are computed apart from the update (the loss terms, norms, entropies): a program
    # partitioned over devices may sum them in another order, so they agree to float rounding.
    for method, diagnostics in one["diagnostics"].items():
        for name, values in diagnostics.items():
            np.testing.assert_allclose(two["diagnostics"][method][name], values, rtol=1e-5, atol=1e-6)
