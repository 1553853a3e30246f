"""What a run trained, loaded: `importjax.load(DIR)`, its results, and its policies as pure functions."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from importjax.errors import RunDirectoryError, SweepError
from importjax.io.directory import RunDirectory
from importjax.networks.actions import ActionHead
from importjax.sweeps.results import MethodResult, config_label
from importjax.sweeps.sweep import Sweep
from importjax.systems.rollout import Policy


@dataclasses.dataclass(frozen=True)
class TrainedPolicy:
    """A trained test-time policy acting in one environment at a time: pure, jittable, vmappable.

    In a gymnax loop: `carry, prev = policy.initial_carry(), policy.first_action()`, then per step
    `action, carry = policy.act(key, carry, obs, prev, prev_reward=r)`, `prev, r = action, reward` (r = 0
    at an episode's first step; only VariBAD's memory reads it); the memory starts at an
    episode's start and is never reset by a task change. `act` draws its action as a training rollout
    does (the policy's own randoms from one half of `key`, the action's noise from the other).
    """

    method: str
    config: dict[str, Any]
    seed: int
    behaviour: Policy
    head: ActionHead
    task_dim: int

    @property
    def reads_task(self) -> bool:
        """Whether `act` needs the true task μ_t (the informed oracle; no test-time method does)."""
        return self.method == "informed"

    def initial_carry(self) -> Any:
        return jax.tree.map(lambda leaf: leaf[0], self.behaviour.initial_carry(1))

    def first_action(self) -> jax.Array:
        """The previous action at an episode's first step."""
        return self.head.first_action(1)[0]

    def act(
        self,
        key: jax.Array,
        carry: Any,
        obs: jax.Array,
        prev_action: jax.Array,
        task: jax.Array | None = None,
        prev_reward: jax.Array | float = 0.0,
    ) -> tuple[jax.Array, Any]:
        """(the action the env takes, the memory after this step); `task` only for the informed oracle,
        `prev_reward` r_{t−1} (0 at an episode's first step)."""
        key_act, key_sample = jax.random.split(key)
        task = jnp.zeros(self.task_dim) if task is None else task
        batched = jax.tree.map(
            lambda leaf: jnp.asarray(leaf)[None], (carry, obs, prev_action, task, jnp.float32(prev_reward))
        )
        *batched, prev_reward = batched
        carry, out = self.behaviour.act(*batched, self.behaviour.draw(key_act, 1), prev_reward)
        action = self.head.sample_from_noise(self.head.noise(key_sample, (1,)), out.policy_outputs)[0]
        return self.head.env_action(action), jax.tree.map(lambda leaf: leaf[0], carry)


class Run:
    """A run directory with what it trained: `spec`, `summary()`, `curves()`, and `policy(...)`."""

    def __init__(self, directory: RunDirectory):
        if directory.kind == "reproduction":
            raise SweepError(
                f"directory: {str(directory.path)!r} is a reproduction; allowed: one of its settings' "
                "directories"
            )
        self.directory, self.spec = directory, directory.spec
        self._sweep: Sweep | None = None

    @property
    def path(self) -> Path:
        return self.directory.path

    def summary(self) -> dict[str, Any]:
        """summary.json's document; for a run still training, its results at the latest checkpoint."""
        return self.directory.summary() if self.directory.finished else self.sweep().result().summary()

    def curves(self) -> dict[str, MethodResult]:
        """Every evaluation record by method; for a run still training, those up to its latest checkpoint."""
        return self.directory.curves() if self.directory.finished else self.sweep().result().methods

    def sweep(self) -> Sweep:
        """The sweep at its latest checkpoint (read only; loaded once)."""
        if self._sweep is None:
            from importjax.io.runner import results_so_far

            result = results_so_far(self.directory)
            if result is None:
                raise RunDirectoryError(
                    f"{self.path}: holds no checkpoint; allowed: a run with one (every chunk saves one)"
                )
            self._sweep = result.sweep
        return self._sweep

    def config_index(self, method: str, config: str | int | dict[str, Any] = "selected") -> int:
        """A configuration of `method`: "selected" (the paper's selection, what the table reports), its
        index, or its hyperparameters as summary.json shows them."""
        sweep = self.sweep()
        if method not in sweep.plans:
            raise SweepError(f"method: got {method!r}, allowed: {', '.join(sweep.plans)} (the run's methods)")
        labels = [config_label(c) for c in sweep.plans[method].configs]
        if config == "selected":
            best = sweep.result().methods[method].selection().best_config
            if best < 0:
                raise SweepError(f"method: every configuration of {method!r} diverged; allowed: another one")
            return best
        if isinstance(config, int) and not isinstance(config, bool) and 0 <= config < len(labels):
            return config
        if isinstance(config, dict) and config_label(config) in labels:
            return labels.index(config_label(config))
        raise SweepError(
            f"config: got {config!r}, allowed: 'selected', an index below {len(labels)}, or one of "
            f"{', '.join(labels)}"
        )

    def _row(self, method: str, seed: int, config: str | int | dict[str, Any]):
        """The group run that trained (method, config, seed) and its row on the run axis."""
        index = self.config_index(method, config)
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < self.spec.seeds:
            raise SweepError(f"seed: got {seed!r}, allowed: 0..{self.spec.seeds - 1}")
        run = next(r for r in self.sweep().runs[method] if index in r.group.config_indices)
        return run, run.group.config_indices.index(index) * run.num_seeds + seed, index

    def policy(
        self, method: str, seed: int = 0, config: str | int | dict[str, Any] = "selected"
    ) -> TrainedPolicy:
        """The test-time policy of (method, configuration, seed) at its best validation evaluation."""
        run, row, index = self._row(method, seed, config)
        params, hparams = (
            jax.tree.map(lambda leaf: leaf[row], tree) for tree in (run.state.best_params, run.host_hparams)
        )
        trained = run.trainer.method
        problem = trained.problem
        shown = self.sweep().plans[method].configs[index]
        behaviour = trained.test_policy(params, hparams)
        return TrainedPolicy(method, dict(shown), seed, behaviour, problem.action_head, problem.task_dim)

    def evaluate(
        self, method: str, seed: int = 0, config: str | int | dict[str, Any] = "selected"
    ) -> tuple[float, float]:
        """(validation, test) return of the policy `policy(...)` gives, on the run's own evaluation
        episodes (its fixed evaluation key): at the best validation evaluation, what the run recorded."""
        run, row, _ = self._row(method, seed, config)
        params, hparams, key = (
            jax.tree.map(lambda leaf: leaf[row], tree)
            for tree in (run.state.best_params, run.host_hparams, run.state.eval_key)
        )
        val, test = jax.jit(run.trainer.evaluate)(params, hparams, key)
        return float(val), float(test)


def load(directory: str | Path) -> Run:
    """The run in `directory` (a sweep's, or one setting of a reproduction), read once."""
    return Run(RunDirectory.load(Path(directory)))
