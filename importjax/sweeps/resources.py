"""Resource checks before anything is written or compiled: a plan's memory and disk space estimates."""

from __future__ import annotations

import math
import os
from pathlib import Path

import jax
import jax.numpy as jnp

from importjax.errors import SweepError
from importjax.sweeps.execution import GroupRun

GIB = 2**30
FLOAT_BYTES = 4
# Temporaries of one update or evaluation per env step and per float of `step_width`: the rollout's
# arrays, the replay's activations and their gradients. Calibrated against XLA's memory analysis of
# compiled chunks (bandit, CartPole, Acrobot, Maze2d, Maze3d; `tests/test_resources.py` checks that the
# estimate stays above it).
ACTIVATION_FACTOR = 3
# A checkpoint on disk against its arrays' bytes: Orbax's metadata files, about 12 % over on the bandit
# (1.59 MB for 1.41 MB of arrays) is within this factor, plus the fixed part for the results files
# (curves.png, table.md, summary.json).
DISK_FACTOR = 1.25
DISK_EXTRA = 2**20
RECORD_BYTES = 13  # one evaluation of one run: env steps, two returns (4 bytes each) and a valid flag


def state_bytes(run: GroupRun) -> int:
    """Bytes of one run's train state (parameters, optimiser state, best parameters), traced, not built."""
    hparams = jax.tree.map(lambda leaf: leaf[0], run.hparams)
    shapes = jax.eval_shape(run.trainer.init, jax.random.PRNGKey(0), hparams)
    return sum(math.prod(leaf.shape) * jnp.dtype(leaf.dtype).itemsize for leaf in jax.tree.leaves(shapes))


def step_width(run: GroupRun) -> int:
    """Floats held per env step of a rollout: observation, task, action scores, recurrent and task
    embeddings (an image observation counts four times: the encoder's feature maps)."""
    method = run.trainer.method
    problem, shape = method.problem, method.shape
    obs = math.prod(problem.obs_shape) * (4 if method.networks.image_obs else 1)
    return (
        obs
        + problem.task_dim
        + 3 * (problem.action_head.mean_size + problem.action_head.log_std_size)
        + 8 * shape.hidden_size
        + 4 * shape.task_embedding_size
    )


def chunk_bytes(run: GroupRun) -> int:
    """Bytes of one group's chunk beyond its resident states: an update's rollout and replay (T × M steps,
    with gradients), an evaluation's per-step carry (2 × eval episodes, no gradients), new states."""
    trainer = run.trainer
    problem, shape = trainer.method.problem, trainer.method.shape
    update = problem.num_steps * shape.episodes_per_update
    evaluation = 2 * trainer.eval_episodes
    floats = (update + evaluation) * step_width(run) + update * trainer.method.loss_floats_per_step
    per_run = ACTIVATION_FACTOR * FLOAT_BYTES * floats + 2 * state_bytes(run)
    return run.num_runs * per_run


def estimate_bytes(runs: list[GroupRun], concurrent_groups: int) -> int:
    """Every group's resident states, plus the largest `concurrent_groups` chunks' temporaries."""
    resident = sum(run.num_runs * state_bytes(run) for run in runs)
    chunks = sorted((chunk_bytes(run) for run in runs), reverse=True)
    return resident + sum(chunks[:concurrent_groups])


def record_bytes(run: GroupRun) -> int:
    """Bytes of a group's evaluation records at the end of its budget (every run evaluates after each
    `eval_every` updates, and once more where its budget ends)."""
    trainer = run.trainer
    steps_per_update = trainer.method.shape.episodes_per_update * trainer.method.problem.num_steps
    updates = -(-trainer.total_env_steps // steps_per_update) if trainer.method.learns else 1
    return run.num_runs * RECORD_BYTES * (updates // trainer.eval_every + 2)


def disk_bytes(arrays: int) -> int:
    """Disk bytes a checkpoint (or results file) of `arrays` bytes of arrays needs: `DISK_FACTOR` times
    them plus `DISK_EXTRA`."""
    return int(DISK_FACTOR * arrays) + DISK_EXTRA


def first_files_bytes(runs: list[GroupRun]) -> int:
    """Disk bytes of a run's first checkpoint and its results: every run's state and its records at
    the end of its budget, which a checkpoint and curves.npz each hold (`disk_bytes`)."""
    records = sum(record_bytes(run) for run in runs)
    return disk_bytes(sum(run.num_runs * state_bytes(run) for run in runs) + 2 * records)


UNLIMITED = 2**62  # cgroup v1 reports no limit as a number near 2**63


def cgroup_root() -> Path:
    """Where this process's cgroup files are: IMPORTJAX_CGROUP, default /sys/fs/cgroup."""
    return Path(os.environ.get("IMPORTJAX_CGROUP", "/sys/fs/cgroup"))


def cgroup_available(root: Path | None = None) -> int | None:
    """The memory this process's cgroup still allows (limit − usage, reclaimable page cache not counted):
    v2's memory.max and memory.current, else v1's memory.limit_in_bytes and memory.usage_in_bytes (in
    `root` (default `cgroup_root()`) or its memory/ controller); None without a limit."""
    root = cgroup_root() if root is None else Path(root)
    for folder, limit_file, usage_file, cache in (
        (root, "memory.max", "memory.current", "inactive_file"),
        (root, "memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file"),
        (root / "memory", "memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file"),
    ):
        try:
            limit = (folder / limit_file).read_text().strip()
            usage = int((folder / usage_file).read_text())
        except (OSError, ValueError):
            continue
        if not limit.isdigit() or int(limit) >= UNLIMITED:
            return None
        try:
            stat = dict(line.split() for line in (folder / "memory.stat").read_text().splitlines())
            usage -= int(stat.get(cache, 0))
        except (OSError, ValueError):
            pass
        return max(int(limit) - usage, 0)
    return None


def available_bytes(cgroup: Path | None = None) -> int | None:
    """The memory this process may still use: MemAvailable (Linux), else free physical pages; at most
    what its cgroup allows (`cgroup_available`)."""
    machine = _machine_available()
    allowed = cgroup_available(cgroup)
    return machine if allowed is None else allowed if machine is None else min(machine, allowed)


def _machine_available() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(
    runs: list[GroupRun], concurrent_groups: int, limit: int | None = None, cgroup: Path | None = None
) -> int:
    """This process's share of the plan's estimated bytes (in a process group each process holds the
    runs of its devices); `SweepError` with the estimate and the limit if it exceeds `limit` (default:
    the memory available now, `available_bytes`)."""
    needed = -(-estimate_bytes(runs, concurrent_groups) * jax.local_device_count() // jax.device_count())
    limit = available_bytes(cgroup) if limit is None else limit
    if limit is not None and needed > limit:
        raise SweepError(
            f"memory: the plan needs about {needed / GIB:.1f} GiB (estimate, per process), "
            f"{limit / GIB:.1f} GiB is available; "
            "allowed: fewer seeds, configurations, eval_episodes or episodes_per_update, or smaller sizes"
        )
    return needed
