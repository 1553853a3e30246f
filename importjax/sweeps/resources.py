"""Resource checks before anything is written or compiled: a plan's memory against the machine's."""

from __future__ import annotations

import math
import os

import jax
import jax.numpy as jnp

from importjax.sweeps.execution import GroupRun
from importjax.sweeps.spec import SweepError

GIB = 2**30
FLOAT_BYTES = 4
# Temporaries of one update or evaluation per env step and per float of `step_width`: the rollout's
# arrays, the replay's activations and their gradients. Calibrated against XLA's memory analysis of
# compiled chunks (bandit, CartPole, Acrobot, Maze2d, Maze3d; `tests/test_resources.py` checks that the
# estimate stays above it).
ACTIVATION_FACTOR = 3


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
    per_run = ACTIVATION_FACTOR * FLOAT_BYTES * (update + evaluation) * step_width(run) + 2 * state_bytes(run)
    return run.num_runs * per_run


def estimate_bytes(runs: list[GroupRun], concurrent_groups: int) -> int:
    """Every group's resident states, plus the largest `concurrent_groups` chunks' temporaries."""
    resident = sum(run.num_runs * state_bytes(run) for run in runs)
    chunks = sorted((chunk_bytes(run) for run in runs), reverse=True)
    return resident + sum(chunks[:concurrent_groups])


def available_bytes() -> int | None:
    """The memory this process may still use: MemAvailable (Linux), else free physical pages."""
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


def check_memory(runs: list[GroupRun], concurrent_groups: int, limit: int | None = None) -> int:
    """The plan's estimated bytes; `SweepError` with the estimate and the limit if it exceeds `limit`
    (default: the memory available now)."""
    needed = estimate_bytes(runs, concurrent_groups)
    limit = available_bytes() if limit is None else limit
    if limit is not None and needed > limit:
        raise SweepError(
            f"memory: the plan needs about {needed / GIB:.1f} GiB (estimate), "
            f"{limit / GIB:.1f} GiB is available; "
            "allowed: fewer seeds, configurations, eval_episodes or episodes_per_update, or smaller sizes"
        )
    return needed
