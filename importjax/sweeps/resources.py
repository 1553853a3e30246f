"""Resource checks before anything is written or compiled: a plan's memory and disk space estimates."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from importjax.errors import SweepError
from importjax.sweeps.execution import GroupRun, padded_size

GIB = 2**30
FLOAT_BYTES = 4
# Temporaries of one update or evaluation per env step and per float of `step_width`: the rollout's
# arrays, the replay's activations and their gradients. Calibrated against XLA's memory analysis of
# compiled chunks (bandit, CartPole, Acrobot, Maze2d, Maze3d; `tests/test_input.py` checks that the
# estimate stays above it).
ACTIVATION_FACTOR = 3
# A run's files against what they hold: `DISK_FACTOR` over the estimate below (`files_bytes`), plus the
# fixed part for the results files that hold no records (curves.png, table.md, summary.json).
DISK_FACTOR = 1.25
DISK_EXTRA = 2**20
# Orbax's bytes of a checkpoint beside its arrays' own, fitted to the bandit's (UCB's and TS's; within
# 25 % for every method: `tests/test_resources.py`): per device array (states) its entries in the
# item's _METADATA, _sharding and array_metadatas files and its tensorstore chunk, which grow with its
# key path; per host array (records) and per item and checkpoint, a fixed part. Tensorstore compresses
# the arrays, so a large run's checkpoint is smaller than this.
STATE_ARRAY_FILE_BYTES, STATE_PATH_CHAR_BYTES = 780, 9
RECORD_ARRAY_FILE_BYTES, CHECKPOINT_FILE_BYTES = 440, 1100 + 740
NPZ_ARRAY_FILE_BYTES = 256  # curves.npz: a zip entry's two headers and the .npy header, per array


def _bytes(tree: Any) -> int:
    return sum(math.prod(leaf.shape) * jnp.dtype(leaf.dtype).itemsize for leaf in jax.tree.leaves(tree))


def checkpoint_bytes(states: Any, records: Any) -> int:
    """Disk bytes of a checkpoint of `states` (device arrays) and `records` (host arrays), as
    `Sweep.state_tree` gives them, arrays or their shapes (`jax.ShapeDtypeStruct`): their bytes and
    Orbax's."""
    paths = jax.tree_util.tree_flatten_with_path(states)[0]
    return (
        _bytes((states, records))
        + sum(STATE_ARRAY_FILE_BYTES + STATE_PATH_CHAR_BYTES * len(jax.tree_util.keystr(p)) for p, _ in paths)
        + RECORD_ARRAY_FILE_BYTES * len(jax.tree.leaves(records))
        + CHECKPOINT_FILE_BYTES
    )


def _one_run(run: GroupRun) -> tuple[Any, Any]:
    """The shapes of one run's train state and of the record of one of its evaluations, traced."""
    hparams = jax.tree.map(lambda leaf: leaf[0], run.hparams)
    state = jax.eval_shape(run.trainer.init, jax.random.PRNGKey(0), hparams)
    record = jax.eval_shape(lambda s: run.trainer.chunk(s, hparams, 1)[1], state)
    return state, record


def state_bytes(run: GroupRun) -> int:
    """Bytes of one run's train state (parameters, optimiser state, best parameters), traced, not built."""
    hparams = jax.tree.map(lambda leaf: leaf[0], run.hparams)
    return _bytes(jax.eval_shape(run.trainer.init, jax.random.PRNGKey(0), hparams))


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


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


def evaluations(run: GroupRun) -> int:
    """The evaluations a group's records hold at the end of its budget: whole chunks of evaluations, one
    every `eval_every` updates (an update counting at most M × T env steps)."""
    trainer = run.trainer
    if not trainer.method.learns:
        return run.evals_per_chunk
    updates = _ceil(
        trainer.total_env_steps, trainer.method.shape.episodes_per_update * trainer.method.problem.num_steps
    )
    return _ceil(_ceil(updates, trainer.eval_every), run.evals_per_chunk) * run.evals_per_chunk


def _at_end(run: GroupRun) -> tuple[Any, Any, int]:
    """A group's states and records at the end of its budget, traced (`jax.eval_shape`) on the padded run
    axis, and the bytes of its records in curves.npz."""
    state, record = _one_run(run)
    rows, count = padded_size(run.num_runs), evaluations(run)
    states = jax.tree.map(lambda leaf: jax.ShapeDtypeStruct((rows, *leaf.shape), leaf.dtype), state)
    records = jax.tree.map(lambda leaf: jax.ShapeDtypeStruct((rows, count), leaf.dtype), record)
    arrays = len(jax.tree.leaves(record)) + 3  # and the configurations, diverged flags, thinning
    return states, records._asdict(), run.num_runs * count * _bytes(record) + NPZ_ARRAY_FILE_BYTES * arrays


def files_bytes(runs: list[GroupRun]) -> int:
    """Disk bytes of a run's checkpoint at the end of its budget (its real tree: every group's states and
    records, keyed as `Sweep.state_tree` keys them) and of its curves.npz."""
    ends = [_at_end(run) for run in runs]
    keys = [f"{i}-{run.trainer.method.name}" for i, run in enumerate(runs)]
    states = {key: end[0] for key, end in zip(keys, ends, strict=True)}
    records = {key: end[1] for key, end in zip(keys, ends, strict=True)}
    return checkpoint_bytes(states, records) + sum(end[2] for end in ends)


def disk_bytes(estimate: int) -> int:
    """Disk bytes to ask for files estimated at `estimate` bytes: `DISK_FACTOR` times them plus
    `DISK_EXTRA`."""
    return int(DISK_FACTOR * estimate) + DISK_EXTRA


def first_files_bytes(runs: list[GroupRun]) -> int:
    """Disk bytes a new run asks for: its checkpoint (at the end of its budget) and results (`disk_bytes`
    of `files_bytes`)."""
    return disk_bytes(files_bytes(runs))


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
