"""What a run trained, loaded: `importjax.load(DIR)`, its results, and its policies as pure functions."""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from importjax.errors import RunDirectoryError, SweepError
from importjax.io.checkpoints import UnreadableCheckpoint
from importjax.io.directory import RunDirectory
from importjax.io.policies import FILE as POLICIES_FILE
from importjax.io.policies import read_params
from importjax.io.summary import CHECKPOINT_FIELD
from importjax.networks.actions import ActionHead
from importjax.sweeps.results import MethodResult, config_label
from importjax.sweeps.sweep import Sweep
from importjax.systems.rollout import Policy


@dataclasses.dataclass(frozen=True)
class TrainedPolicy:
    """A trained test-time policy acting in one environment at a time: pure, jittable, vmappable.

    In a gymnax loop: `carry, prev, r, done = policy.initial_carry(), policy.first_action(), 0.0, False`,
    then per step `action, carry = policy.act(key, carry, obs, prev, prev_reward=r, done=done)`,
    `prev, r = action, reward` and, from `env.step`, `done = terminated | truncated`: gymnax's step
    resets the env at an episode's end, and `done` resets the memory, the previous action and reward
    with it (a loop that forgets it carries memory into the next episode). Only VariBAD's memory reads
    r_{t−1}. The memory is never reset by a task change. `act` draws its action as a training rollout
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
        done: jax.Array | bool = False,
        prev_reward: jax.Array | float = 0.0,
    ) -> tuple[jax.Array, Any]:
        """(the action the env takes, the memory after this step); `task` only for the informed oracle;
        `done`: `obs` starts a new episode (the last step ended one), so `carry`, `prev_action` and
        `prev_reward` are an episode's first; `prev_reward` r_{t−1} (0 at an episode's first step)."""
        key_act, key_sample = jax.random.split(key)
        done = jnp.asarray(done, bool)
        carry = jax.tree.map(lambda first, c: jnp.where(done, first, c), self.initial_carry(), carry)
        prev_action = jnp.where(done, self.first_action(), prev_action)
        prev_reward = jnp.where(done, 0.0, jnp.asarray(prev_reward, jnp.float32))
        task = jnp.zeros(self.task_dim) if task is None else task
        batched = jax.tree.map(
            lambda leaf: jnp.asarray(leaf)[None], (carry, obs, prev_action, task, prev_reward)
        )
        *batched, prev_reward = batched
        carry, out = self.behaviour.act(*batched, self.behaviour.draw(key_act, 1), prev_reward)
        action = self.head.sample_from_noise(self.head.noise(key_sample, (1,)), out.policy_outputs)[0]
        return self.head.env_action(action), jax.tree.map(lambda leaf: leaf[0], carry)


class Run:
    """A run directory with what it trained: `spec`, `summary()`, `curves()`, and `policy(...)`.

    A finished run's policies and records are read at the checkpoint its summary.json names, so they
    are the ones it reports; where that one is unreadable they are refused, unless `allow_older` takes
    the newest readable checkpoint instead (with a warning: they then differ from summary.json's).
    """

    def __init__(self, directory: RunDirectory, allow_older: bool = False):
        if directory.kind == "reproduction":
            raise SweepError(
                f"directory: {str(directory.path)!r} is a reproduction; allowed: one of its settings' "
                "directories"
            )
        if not isinstance(allow_older, bool):
            raise SweepError(f"allow_older: got {allow_older!r}, allowed: True or False")
        self.directory, self.spec, self.allow_older = directory, directory.spec, allow_older
        self._sweep: Sweep | None = None
        self._planned: Sweep | None = None  # the spec's plan, for policies.npz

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
        """The sweep at the checkpoint summary.json names, else at its latest (read only; loaded once)."""
        if self._sweep is None:
            from importjax.io.runner import results_so_far

            recorded = self.directory.summary().get(CHECKPOINT_FIELD) if self.directory.finished else None
            try:
                result = results_so_far(self.directory, recorded)
            except UnreadableCheckpoint as error:
                if not self.allow_older:
                    raise RunDirectoryError(
                        f"{error.path}: unreadable ({error.why}), the checkpoint of summary.json's results; "
                        f"allowed: `importjax resume {self.path}` (computes it again), or "
                        "importjax.load(..., allow_older=True) for the newest readable checkpoint"
                    ) from None
                result = results_so_far(self.directory, note=False)
                if result is not None:
                    warnings.warn(
                        f"{error.path}: unreadable ({error.why}); the policies and records are the newest "
                        "readable checkpoint's, older than summary.json's results",
                        stacklevel=2,
                    )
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
        if not isinstance(method, str) or method not in sweep.plans:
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

    def _shipped(self, method: str, seed: int, config: str | int | dict[str, Any]):
        """(group run, row, parameters, configuration index) from policies.npz, where the run finished,
        wrote one and `config` is the selected configuration; else None (read from a checkpoint)."""
        file = self.path / POLICIES_FILE
        entry = self.summary()["methods"].get(method) if self.directory.finished else None
        if entry is None or entry["best_config"] is None or not file.is_file():
            return None
        if self._planned is None:
            self._planned = Sweep.create(self.spec, check_memory=False)  # planned only: nothing restored
        labels = [config_label(c) for c in self._planned.plans[method].configs]
        selected = labels.index(config_label(entry["best_config"]))
        chosen = (
            config == "selected"
            or (isinstance(config, dict) and config_label(config) == labels[selected])
            or (isinstance(config, int) and not isinstance(config, bool) and config == selected)
        )
        if not chosen:
            return None
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < self.spec.seeds:
            raise SweepError(f"seed: got {seed!r}, allowed: an integer in [0, {self.spec.seeds - 1}]")
        run = next(r for r in self._planned.runs[method] if selected in r.group.config_indices)
        like = jax.eval_shape(run.trainer.method.init, jax.random.PRNGKey(0))
        params = read_params(file, method, seed, like)
        return run, run.group.config_indices.index(selected) * run.num_seeds + seed, params, selected

    def _params(self, method: str, seed: int, config: str | int | dict[str, Any]):
        """(group run, row, best parameters, configuration index) of (method, configuration, seed)."""
        shipped = self._shipped(method, seed, config) if method in self.spec.methods else None
        if shipped is not None:
            return shipped
        run, row, index = self._row(method, seed, config)
        return run, row, jax.tree.map(lambda leaf: leaf[row], run.state.best_params), index

    def _row(self, method: str, seed: int, config: str | int | dict[str, Any]):
        """The group run that trained (method, config, seed) and its row on the run axis."""
        index = self.config_index(method, config)
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < self.spec.seeds:
            raise SweepError(f"seed: got {seed!r}, allowed: an integer in [0, {self.spec.seeds - 1}]")
        run = next(r for r in self.sweep().runs[method] if index in r.group.config_indices)
        return run, run.group.config_indices.index(index) * run.num_seeds + seed, index

    def policy(
        self, method: str, seed: int = 0, config: str | int | dict[str, Any] = "selected"
    ) -> TrainedPolicy:
        """The test-time policy of (method, configuration, seed) at its best validation evaluation: the
        selected configuration's from policies.npz where the run wrote one, else from its checkpoint."""
        run, row, params, index = self._params(method, seed, config)
        hparams = jax.tree.map(lambda leaf: leaf[row], run.host_hparams)
        trained = run.trainer.method
        problem = trained.problem
        shown = (self._planned or self.sweep()).plans[method].configs[index]
        behaviour = trained.test_policy(params, hparams)
        return TrainedPolicy(method, dict(shown), seed, behaviour, problem.action_head, problem.task_dim)

    def evaluate(
        self, method: str, seed: int = 0, config: str | int | dict[str, Any] = "selected"
    ) -> tuple[float, float]:
        """(validation, test) return of the policy `policy(...)` gives, on the run's own evaluation
        episodes (its fixed evaluation key): at the best validation evaluation, what the run recorded."""
        run, row, params, _ = self._params(method, seed, config)
        hparams = jax.tree.map(lambda leaf: leaf[row], run.host_hparams)
        key = run.trainer.init(jax.numpy.asarray(run.keys[row]), hparams).eval_key  # the run's own
        val, test = jax.jit(run.trainer.evaluate)(params, hparams, key)
        return float(val), float(test)


def load(directory: str | Path, allow_older: bool = False) -> Run:
    """The run in `directory` (a sweep's, or one setting of a reproduction), read once; `allow_older`:
    where the checkpoint its summary.json names is unreadable, read the newest readable one (`Run`)."""
    if not isinstance(directory, str | os.PathLike):
        raise SweepError(f"directory: got {directory!r}, allowed: a run directory's path (str or Path)")
    return Run(RunDirectory.load(Path(directory)), allow_older)
