"""Each shape group as compiled programs over its vmapped runs, sharded over the devices."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from importjax.sweeps.backend import ExecutionPolicy
from importjax.sweeps.distributed import to_host
from importjax.sweeps.plan import Group, MethodPlan
from importjax.sweeps.spec import SweepSpec
from importjax.systems.config import HParams, stack_hparams
from importjax.systems.methods import METHODS
from importjax.systems.problems import Problem
from importjax.systems.train import EvalRecord, RunState, Trainer

TARGET_EVALS = 40  # evaluations over a run when the spec sets no interval


def padded_size(num_runs: int) -> int:
    """Runs are padded to a multiple of the device count (padding rows repeat the last run)."""
    return -(-num_runs // jax.device_count()) * jax.device_count()


def shard_runs(tree: Any) -> Any:
    """Split the run axis over every device (`jax.devices()`, those of every process of a
    `jax.distributed` group): each device trains its share of runs.

    With one device this is the identity. Padding rows (copies of the last run) are never read back.
    Host values must be the same on every process (each keeps the rows of its own devices).
    """
    devices = jax.devices()
    if len(devices) == 1:
        return tree
    mesh = jax.sharding.Mesh(np.array(devices), ("runs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("runs"))

    def place(leaf):
        if isinstance(leaf, jax.Array) and not leaf.is_fully_addressable:  # already spread (padded)
            return leaf if leaf.sharding == sharding else jax.device_put(leaf, sharding)
        host = np.asarray(leaf)
        extra = padded_size(host.shape[0]) - host.shape[0]
        if extra:
            host = np.concatenate([host, np.repeat(host[-1:], extra, 0)])
        # Each process places its own devices' rows (`device_put` would compare the values across
        # processes first, one collective per leaf, and call NaN-initialised leaves different).
        return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])

    return jax.tree.map(place, tree)


class Progress(NamedTuple):
    """Where a group's runs are, on the host: read by progress bars, `done` and the results."""

    env_steps: np.ndarray  # (runs,)
    diverged: np.ndarray
    done: np.ndarray


def init_runs(
    init: Callable[[jax.Array, HParams], RunState], keys: np.ndarray, hparams: HParams, one_at_a_time: bool
) -> RunState:
    """`init` (jitted, one run) for each row of `keys` and `hparams` (host values, the same on every
    process of a group), stacked along a run axis and split over the devices (`shard_runs`)."""
    if not one_at_a_time:
        return jax.vmap(init)(shard_runs(keys), shard_runs(hparams))
    # Rows sliced and states stacked on the host: a device-side stack of N states compiles an N-operand
    # concatenation per leaf, minutes for thousands of runs.
    keys, hparams = np.asarray(keys), jax.tree.map(np.asarray, hparams)
    states = [
        jax.device_get(init(keys[i], jax.tree.map(lambda x, i=i: x[i], hparams))) for i in range(len(keys))
    ]
    return shard_runs(jax.tree.map(lambda *leaves: jnp.asarray(np.stack(leaves)), *states))


@dataclasses.dataclass(eq=False)
class GroupRun:
    """One compiled group: its trainer, batched hparams and keys, and its state between chunks."""

    group: Group
    trainer: Trainer
    hparams: HParams  # leading axis: configs × seeds
    num_seeds: int
    evals_per_chunk: int
    policy: ExecutionPolicy
    first_seed: int = 0  # the seed of row 0 of each configuration (`SweepSpec.first_seed`)
    state: RunState | None = None
    records: list[EvalRecord] = dataclasses.field(default_factory=list)  # on the host after `collect`
    progress: Progress | None = None
    latest: EvalRecord | None = None  # the last chunk's records, on the devices until `collect`
    busy_seconds: float = 0.0  # wall time spent in `step` (compilation included)

    def __post_init__(self):
        options = self.policy.jit_compiler_options
        self._init = jax.jit(self.trainer.init, compiler_options=options)
        self._chunk = jax.jit(self._vmapped("chunk", None), static_argnums=3, compiler_options=options)
        self._progress = jax.jit(
            jax.vmap(lambda state: Progress(state.env_steps, state.diverged, self.trainer.done(state))),
            compiler_options=options,
        )
        self.host_hparams = jax.tree.map(np.asarray, self.hparams)
        self.hparams = shard_runs(self.hparams)

    def _vmapped(self, name: str, *extra_axes: int | None) -> Callable:
        """Trainer.`name` vmapped over runs, with the env params as an argument, not constants:
        settings that differ only in their values compile to the same program (and hit the
        persistent compilation cache)."""

        def run(state: RunState, hparams: HParams, env_params: Any, *extra: Any):
            trainer = self.trainer.with_env_params(env_params)
            return jax.vmap(getattr(trainer, name), in_axes=(0, 0, *extra_axes))(state, hparams, *extra)

        return run

    @property
    def num_runs(self) -> int:
        return len(self.group.config_indices) * self.num_seeds

    @property
    def env_params(self) -> Any:
        return self.trainer.method.problem.env_params

    @property
    def keys(self) -> np.ndarray:
        """Each run's key, PRNGKey(seed), rows config-major (on the host)."""
        seeds = np.tile(self.first_seed + np.arange(self.num_seeds), len(self.group.config_indices))
        return np.asarray(jax.vmap(jax.random.PRNGKey)(seeds))

    def start(self) -> None:
        self.state = init_runs(self._init, self.keys, self.host_hparams, self.policy.init_one_at_a_time)
        self.records = []
        self.collect()

    def lower(self) -> jax.stages.Lowered:
        """The compiled chunk's lowering for the current state (its HLO, memory analysis)."""
        return self._chunk.lower(self.state, self.hparams, self.env_params, self.evals_per_chunk)

    @property
    def done(self) -> bool:
        """Every run is over budget (or diverged), after at least one chunk."""
        return bool(self.records) and bool(np.all(self.progress.done))

    def collect(self) -> None:
        """The latest chunk's records and the runs' progress, brought to the host (gathered from every
        process of a group, so every process calls this for every group in the same order)."""
        progress, record = to_host((self._progress(self.state), self.latest))
        self.progress = Progress(*progress)
        if record is not None:
            self.records.append(EvalRecord(*record))
        self.latest = None

    def step(self) -> None:
        """One chunk: `evals_per_chunk` evaluation periods (their records in `latest` until `collect`)."""
        started = time.perf_counter()
        self.state, self.latest = self._chunk(self.state, self.hparams, self.env_params, self.evals_per_chunk)
        jax.block_until_ready(self.state)
        self.busy_seconds += time.perf_counter() - started

    def stacked(self) -> EvalRecord:
        """All records so far as (runs, E) arrays."""
        if not self.records:
            runs = padded_size(self.num_runs)
            empty = (np.zeros((runs, 0), t) for t in (np.int32, np.float32, np.float32, bool))
            return EvalRecord(*empty, diagnostics={})
        return jax.tree.map(lambda *records: np.concatenate(records, 1), *self.records)


def build_group_runs(
    spec: SweepSpec, problem: Problem, plans: dict[str, MethodPlan], policy: ExecutionPolicy
) -> dict[str, list[GroupRun]]:
    """Every group of every method, ready to `start`."""
    runs = {}
    for name, method_plan in plans.items():
        runs[name] = []
        for group in method_plan.groups:
            cls = METHODS[name]
            method = cls(dataclasses.replace(problem, convolution=policy.convolution), group.shape)
            steps_per_update = group.shape.episodes_per_update * problem.num_steps
            every = spec.eval_every or max(
                1, math.ceil(spec.total_env_steps / steps_per_update / TARGET_EVALS)
            )
            trainer = Trainer(method, spec.total_env_steps, every, spec.eval_episodes, spec.test_curve)
            values = [v for v in group.values for _ in range(spec.seeds)]
            chunk = spec.evals_per_chunk if cls.learns else 1
            runs[name].append(
                GroupRun(group, trainer, stack_hparams(values), spec.seeds, chunk, policy, spec.first_seed)
            )
    return runs
