"""The sweep axis split over several devices gives the same results as one device."""

import json
import os
import subprocess
import sys

SCRIPT = """
import hashlib, json, jax, importjax
from importjax.io.curves import curves_bytes
result = importjax.sweep(
    "bandit", {"num_arms": 3, "max_steps_in_episode": 10, "rho": 0.2}, methods=["import", "ucb"], seeds=3,
    total_env_steps=2000, grid={"episodes_per_update": [4], "hidden_size": [8], "task_embedding_size": [4]},
    eval_every=5, eval_episodes=10, evals_per_chunk=2,
)
curves = hashlib.sha256(curves_bytes(result.methods)).hexdigest()
print(json.dumps({"devices": jax.device_count(), "summary": result.summary(), "curves": curves}))
"""


def run(devices: int) -> dict:
    flags = f"{os.environ['XLA_FLAGS']} --xla_force_host_platform_device_count={devices}"
    env = {**os.environ, "XLA_FLAGS": flags}  # conftest's cache and XLA flags
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_two_devices_equal_one():
    one, two = run(1), run(2)
    assert one["devices"] == 1 and two["devices"] == 2
    # 3 seeds on 2 devices: the run axis is padded to 4, and the padding never shows.
    assert one["summary"] == two["summary"]
    assert one["curves"] == two["curves"]
