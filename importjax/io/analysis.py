"""Behaviour of trained policies: how fast they adapt after a task change."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.core import TEST
from importjax.sweeps.sweep import SweepResult
from importjax.systems.rollout import Trajectory, rollout


def best_arm_after_change(trajectory: Trajectory, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """For lags 0..horizon-1 after each task change: how often the new best arm is pulled.

    Returns (hit rate per lag, number of (change, lag) pairs per lag); a pair counts only while the
    task stays the same and the episode goes on.
    """
    tasks, actions, alive = (np.asarray(x) for x in (trajectory.tasks, trajectory.actions, trajectory.alive))
    changed = np.zeros(tasks.shape[:2], bool)
    changed[1:] = np.any(tasks[1:] != tasks[:-1], -1)
    best = tasks.argmax(-1)
    hits, counts = np.zeros(horizon), np.zeros(horizon)
    steps = tasks.shape[0]
    for t, n in zip(*np.nonzero(changed), strict=True):
        for lag in range(horizon):
            s = t + lag
            if s >= steps or not alive[s, n] or (lag > 0 and changed[s, n]):
                break
            hits[lag] += actions[s, n] == best[t, n]
            counts[lag] += 1
    return hits / np.maximum(counts, 1), counts


def adaptation(result: SweepResult, method: str, horizon: int = 15, num_episodes: int = 200, seed: int = 0):
    """Mean over seeds of `best_arm_after_change` for the method's selected configuration on test tasks,
    acting with each seed's best-validation snapshot."""
    selection = result.methods[method].selection()
    for name, run in result.sweep.group_runs:
        if name == method and selection.best_config in run.group.config_indices:
            break
    else:
        raise ValueError(f"method: {method!r} has no selected configuration in this sweep")
    first = run.group.config_indices.index(selection.best_config) * run.num_seeds
    rows = slice(first, first + run.num_seeds)
    problem, test_method = run.trainer.method.problem, run.trainer.method
    params, hparams = jax.tree.map(lambda x: x[rows], (run.state.best_params, run.hparams))

    @jax.jit
    @jax.vmap
    def test_rollout(params, hparams, key):
        return rollout(
            problem.env,
            problem.env_params.replace(split=jnp.full((num_episodes,), TEST)),
            test_method.test_policy(params, hparams),
            key,
            num_episodes,
            problem.num_steps,
        )

    keys = jax.random.split(jax.random.PRNGKey(seed), run.num_seeds)
    trajectories = test_rollout(params, hparams, keys)
    rates = [
        best_arm_after_change(jax.tree.map(lambda x, i=i: x[i], trajectories), horizon)[0]
        for i in range(run.num_seeds)
    ]
    return np.mean(rates, 0)
