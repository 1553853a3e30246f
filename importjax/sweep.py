"""Sweeps: seeds × hyperparameter grids of several methods, each shape group one compiled program.

Within a (method, shape) group every (config, seed) run sits side by side on a vmapped axis; Python
only loops over chunks of updates, which is where progress is reported and checkpoints are taken.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from importjax.config import GRID_KEYS, HParams, Shape, split_config, stack_hparams
from importjax.methods import METHODS, Method
from importjax.problems import Problem, make_problem
from importjax.selection import select
from importjax.train import EvalRecord, RunState, Trainer

# UCB and SW-UCB are cheap, so without a grid they tune over these (validation tasks decide).
DEFAULT_UCB_GRID = {"ucb_c": [0.1, 0.2, 0.3, 0.5, 0.75, 1.0], "window": [10.0, 25.0, 50.0, 75.0]}
TARGET_EVALS = 40  # evaluations over a run, by default
SCHEMA_VERSION = 1


class SweepError(ValueError):
    """A sweep argument is invalid (raised before anything compiles)."""


@dataclasses.dataclass
class MethodResult:
    """Every (config, seed) run of one method: evaluation records as (C, S, E) arrays."""

    method: str
    configs: list[dict[str, Any]]
    env_steps: np.ndarray
    val_return: np.ndarray
    test_return: np.ndarray
    valid: np.ndarray
    diverged: np.ndarray  # (C, S)

    def selection(self):
        return select(self.val_return, self.test_return, self.valid, self.diverged)


@dataclasses.dataclass
class SweepResult:
    env: dict[str, Any]
    total_env_steps: int
    num_seeds: int
    methods: dict[str, MethodResult]
    sweep: Sweep | None = dataclasses.field(default=None, repr=False)  # trained states, for analysis

    def summary(self) -> dict[str, Any]:
        """The `summary.json` document of DESIGN."""
        methods = {}
        for name, result in self.methods.items():
            sel = result.selection()
            best = sel.best_config
            test = sel.test_at_best_val[best] if best >= 0 else np.full(self.num_seeds, np.nan)
            methods[name] = {
                "best_config": result.configs[best] if best >= 0 else None,
                "test_return_mean": _finite_or_none(np.mean(test)),
                "test_return_std": _finite_or_none(np.std(test)),
                "val_return_best_mean": _finite_or_none(sel.scores[best]) if best >= 0 else None,
                "diverged_configs": [c for c, d in zip(result.configs, sel.diverged, strict=True) if d],
            }
        return {
            "schema": SCHEMA_VERSION,
            "env": self.env,
            "total_env_steps": self.total_env_steps,
            "num_seeds": self.num_seeds,
            "methods": methods,
        }

    def curve_rows(self) -> list[dict[str, Any]]:
        """Rows of `curves.csv`: method, config, seed, env_steps, val_return, test_return."""
        rows = []
        for name, r in self.methods.items():
            for c, config in enumerate(r.configs):
                label = config_label(config)
                for s in range(self.num_seeds):
                    for e in np.flatnonzero(r.valid[c, s]):
                        rows.append(
                            {
                                "method": name,
                                "config": label,
                                "seed": s,
                                "env_steps": int(r.env_steps[c, s, e]),
                                "val_return": float(r.val_return[c, s, e]),
                                "test_return": float(r.test_return[c, s, e]),
                            }
                        )
        return rows


def config_label(config: dict[str, Any]) -> str:
    return ",".join(f"{k}={v:g}" for k, v in sorted(config.items()))


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


# --- planning: grids, configs and shape groups ----------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Group:
    """Runs of one method that share every shape hyperparameter: one compiled program."""

    method: str
    shape: Shape
    config_indices: tuple[int, ...]
    values: tuple[dict[str, float], ...]  # value hyperparameters of each config


def check_grid(grid: dict[str, Any] | None) -> dict[str, list[float]]:
    grid = dict(grid or {})
    for key, values in grid.items():
        if key not in GRID_KEYS:
            raise SweepError(f"grid: unknown key {key!r}; allowed: {', '.join(GRID_KEYS)}")
        if not isinstance(values, list | tuple) or not values:
            raise SweepError(f"grid.{key}: got {values!r}, allowed: a non-empty list of numbers")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise SweepError(f"grid.{key}: got {v!r}, allowed: finite numbers")
    return {k: list(v) for k, v in grid.items()}


def method_configs(
    method: type[Method], problem: Problem, grid: dict[str, list[float]]
) -> list[dict[str, Any]]:
    """The method's configurations: the grid's keys that matter to it, crossed; defaults elsewhere."""
    defaults = {
        **dataclasses.asdict(HParams()),
        **dataclasses.asdict(Shape()),
        "hidden_size": problem.defaults.hidden_size,
        "task_embedding_size": problem.defaults.task_embedding_size,
    }
    if not method.learns:
        grid = {**{k: v for k, v in DEFAULT_UCB_GRID.items() if k not in grid}, **grid}
    relevant = [
        k for k in (*method.value_keys, *method.shape_keys) if k in grid and k not in method.fixed_values
    ]
    configs = []
    for combo in itertools.product(*(grid[k] for k in relevant)):
        chosen = dict(zip(relevant, combo, strict=True))
        full = {**defaults, **chosen, **method.fixed_values}
        shown = {k: full[k] for k in (*method.value_keys, *method.shape_keys)}
        configs.append((shown, full))
    return configs


def plan(problem: Problem, methods: Sequence[str], grid: dict[str, list[float]]):
    """For each method, its configs and its shape groups."""
    planned = {}
    for name in methods:
        cls = METHODS[name]
        configs = method_configs(cls, problem, grid)
        groups: dict[Shape, list[int]] = {}
        for i, (_, full) in enumerate(configs):
            _, shape_values = split_config(full)
            shape_values["hidden_size"] = int(shape_values["hidden_size"])
            shape_values["task_embedding_size"] = int(shape_values["task_embedding_size"])
            shape_values["episodes_per_update"] = int(shape_values["episodes_per_update"])
            groups.setdefault(Shape(**shape_values), []).append(i)
        planned[name] = (
            [shown for shown, _ in configs],
            [
                Group(name, shape, tuple(idx), tuple(split_config(configs[i][1])[0] for i in idx))
                for shape, idx in groups.items()
            ],
        )
    return planned


def validate(
    env: str, env_options: dict[str, Any] | None, methods: Sequence[str], seeds: int, total_env_steps: int
) -> Problem:
    if not methods:
        raise SweepError("methods: empty; allowed: " + ", ".join(METHODS))
    for name in methods:
        if name not in METHODS:
            raise SweepError(f"methods: unknown {name!r}; allowed: {', '.join(METHODS)}")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise SweepError(f"seeds: got {seeds!r}, allowed: an integer >= 1")
    if isinstance(total_env_steps, bool) or not isinstance(total_env_steps, int) or total_env_steps < 1:
        raise SweepError(f"total_env_steps: got {total_env_steps!r}, allowed: an integer >= 1")
    problem = make_problem(env, env_options)
    for name in methods:
        families = METHODS[name].families
        if families is not None and env not in families:
            raise SweepError(f"methods: {name!r} runs on {', '.join(families)} only, not {env!r}")
    return problem


# --- running ----------------------------------------------------------------------------------
@dataclasses.dataclass(eq=False)
class GroupRun:
    """One compiled group: its trainer, batched hparams and keys, and its state between chunks."""

    group: Group
    trainer: Trainer
    hparams: HParams  # leading axis: configs × seeds
    num_seeds: int
    evals_per_chunk: int
    state: RunState | None = None
    records: list[EvalRecord] = dataclasses.field(default_factory=list)

    def __post_init__(self):
        self._init = jax.jit(self.trainer.init)
        self._chunk = jax.jit(self._vmapped("chunk", None), static_argnums=3)
        self._done = jax.jit(jax.vmap(self.trainer.done))
        self.hparams = shard_runs(self.hparams)
        # XLA's CPU backend runs convolution gradients inside a loop about 20x slower than outside
        # one, so image runs step their updates from Python, one compiled update at a time.
        self.stepwise = self.trainer.method.networks.image_obs
        if self.stepwise:
            self._training = jax.jit(jax.vmap(self.trainer.training))
            self._update = jax.jit(self._vmapped("update"))
            self._evaluation = jax.jit(self._vmapped("evaluation", 0))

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
    def keys(self) -> jax.Array:
        seeds = jnp.tile(jnp.arange(self.num_seeds), len(self.group.config_indices))
        return shard_runs(jax.vmap(jax.random.PRNGKey)(seeds))

    def start(self) -> None:
        self.state = shard_runs(init_runs(self._init, self.keys, self.hparams))
        self.records = []

    @property
    def done(self) -> bool:
        """Every run is over budget (or diverged), after at least one chunk."""
        return bool(self.records) and bool(np.all(self._done(self.state)))

    def step(self) -> EvalRecord:
        env_params = self.trainer.method.problem.env_params
        if self.stepwise:
            valid = self._training(self.state)
            for _ in range(self.trainer.eval_every):
                self.state = self._update(self.state, self.hparams, env_params)
            self.state, record = self._evaluation(self.state, self.hparams, env_params, valid)
            record = jax.tree.map(lambda x: x[:, None], record)  # one evaluation: (runs, 1)
        else:
            self.state, record = self._chunk(self.state, self.hparams, env_params, self.evals_per_chunk)
        self.records.append(record)
        return record

    def stacked(self) -> EvalRecord:
        """All records so far as (runs, E) arrays."""
        if not self.records:
            runs = padded_size(self.num_runs)
            return EvalRecord(*(np.zeros((runs, 0), t) for t in (np.int32, np.float32, np.float32, bool)))
        return EvalRecord(
            *(
                np.concatenate([np.asarray(getattr(r, f)) for r in self.records], 1)
                for f in EvalRecord._fields
            )
        )


def init_runs(init: Callable[[jax.Array, HParams], RunState], keys: jax.Array, hparams: HParams) -> RunState:
    """`init` (jitted, one run) for each row of `keys` and `hparams`, stacked along a run axis.

    One run at a time: on a 2-core CPU the vmapped init of 8 or more runs wedged XLA's client
    (every thread in futex_wait, forever) about half the time; init is cheap either way.
    """
    states = [init(keys[i], jax.tree.map(lambda x, i=i: x[i], hparams)) for i in range(len(keys))]
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *states)


def padded_size(num_runs: int) -> int:
    """Runs are padded to a multiple of the device count (padding rows repeat the last run)."""
    return -(-num_runs // jax.device_count()) * jax.device_count()


def shard_runs(tree: Any) -> Any:
    """Split the run axis over every device (`jax.devices()`): each device trains its share of runs.

    With one device this is the identity. Padding rows (copies of the last run) are never read back.
    """
    devices = jax.devices()
    if len(devices) == 1:
        return tree
    mesh = jax.sharding.Mesh(np.array(devices), ("runs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("runs"))

    def pad(leaf):
        extra = padded_size(leaf.shape[0]) - leaf.shape[0]
        return jnp.concatenate([leaf, jnp.repeat(leaf[-1:], extra, 0)]) if extra else leaf

    return jax.device_put(jax.tree.map(pad, tree), sharding)


def build_runs(
    problem: Problem,
    planned: dict,
    seeds: int,
    total_env_steps: int,
    eval_every: int | None,
    eval_episodes: int,
    evals_per_chunk: int,
) -> dict[str, list[GroupRun]]:
    runs = {}
    for name, (_, groups) in planned.items():
        runs[name] = []
        for group in groups:
            method = METHODS[name](problem, group.shape)
            steps_per_update = group.shape.episodes_per_update * problem.num_steps
            every = eval_every or max(1, math.ceil(total_env_steps / steps_per_update / TARGET_EVALS))
            trainer = Trainer(method, total_env_steps, every, eval_episodes)
            values = [v for v in group.values for _ in range(seeds)]
            chunk = evals_per_chunk if method.learns and not method.networks.image_obs else 1
            runs[name].append(GroupRun(group, trainer, stack_hparams(values), seeds, chunk))
    return runs


def collect(problem: Problem, env_options, planned, runs, seeds: int, total_env_steps: int) -> SweepResult:
    methods = {}
    for name, (configs, _) in planned.items():
        per_group = [(run.group, run.stacked(), np.asarray(run.state.diverged)) for run in runs[name]]
        num_evals = max(r.env_steps.shape[1] for _, r, _ in per_group)

        shape = (len(configs), seeds, num_evals)
        arrays = {f: np.zeros(shape) for f in ("env_steps", "val_return", "test_return")}
        valid = np.zeros(shape, bool)
        diverged = np.zeros((len(configs), seeds), bool)
        for group, record, group_diverged in per_group:
            e = record.env_steps.shape[1]
            for j, c in enumerate(group.config_indices):
                rows = slice(j * seeds, (j + 1) * seeds)
                for f in arrays:
                    arrays[f][c, :, :e] = getattr(record, f)[rows]
                valid[c, :, :e] = record.valid[rows]
                diverged[c] = group_diverged[rows]
        methods[name] = MethodResult(name, configs, valid=valid, diverged=diverged, **arrays)
    env = {"name": problem.family, **(env_options or {})}
    return SweepResult(env=env, total_env_steps=total_env_steps, num_seeds=seeds, methods=methods)


@dataclasses.dataclass(eq=False)
class Sweep:
    """A planned sweep: every (method, shape) group advances in lockstep, one chunk at a time.

    `state_tree()` / `load_state_tree()` expose everything a checkpoint needs to resume exactly.
    """

    problem: Problem
    env_options: dict[str, Any]
    planned: dict
    runs: dict[str, list[GroupRun]]
    seeds: int
    total_env_steps: int

    @classmethod
    def create(
        cls,
        env: str,
        env_options: dict[str, Any] | None = None,
        methods: Sequence[str] = ("import", "rnn"),
        seeds: int = 3,
        total_env_steps: int = 10**6,
        grid: dict[str, Sequence[float]] | None = None,
        eval_every: int | None = None,
        eval_episodes: int = 100,
        evals_per_chunk: int = 5,
    ) -> Sweep:
        """Validate every argument (nothing compiles yet) and plan the groups."""
        problem = validate(env, env_options, methods, seeds, total_env_steps)
        if eval_every is not None and (
            isinstance(eval_every, bool) or not isinstance(eval_every, int) or eval_every < 1
        ):
            raise SweepError(f"eval_every: got {eval_every!r}, allowed: an integer >= 1")
        for name, value in (("eval_episodes", eval_episodes), ("evals_per_chunk", evals_per_chunk)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise SweepError(f"{name}: got {value!r}, allowed: an integer >= 1")
        planned = plan(problem, methods, check_grid(grid))
        runs = build_runs(
            problem, planned, seeds, total_env_steps, eval_every, eval_episodes, evals_per_chunk
        )
        return cls(problem, dict(env_options or {}), planned, runs, seeds, total_env_steps)

    @property
    def group_runs(self) -> list[tuple[str, GroupRun]]:
        return [(name, run) for name, runs in self.runs.items() for run in runs]

    def start(self) -> None:
        for _, run in self.group_runs:
            run.start()

    @property
    def done(self) -> bool:
        return all(run.done for _, run in self.group_runs)

    def step(self) -> None:
        """One chunk of every group that still has budget left."""
        for _, run in self.group_runs:
            if not run.done:
                run.step()

    def state_tree(self) -> tuple[dict[str, RunState], dict[str, dict[str, np.ndarray]]]:
        """Train states and evaluation records of every group: what a checkpoint holds."""
        states = {f"{i}-{name}": run.state for i, (name, run) in enumerate(self.group_runs)}
        records = {f"{i}-{name}": run.stacked()._asdict() for i, (name, run) in enumerate(self.group_runs)}
        return states, records

    def load_state_tree(self, states: dict[str, RunState], records: dict[str, dict[str, Any]]) -> None:
        for i, (name, run) in enumerate(self.group_runs):
            run.state = states[f"{i}-{name}"]
            run.records = [EvalRecord(**{f: np.asarray(v) for f, v in records[f"{i}-{name}"].items()})]

    def result(self) -> SweepResult:
        result = collect(
            self.problem, self.env_options, self.planned, self.runs, self.seeds, self.total_env_steps
        )
        result.sweep = self
        return result


def sweep(
    env: str,
    env_options: dict[str, Any] | None = None,
    methods: Sequence[str] = ("import", "rnn"),
    seeds: int = 3,
    total_env_steps: int = 10**6,
    grid: dict[str, Sequence[float]] | None = None,
    eval_every: int | None = None,
    eval_episodes: int = 100,
    evals_per_chunk: int = 5,
    on_chunk: Callable[[Sweep], None] | None = None,
) -> SweepResult:
    """Train and evaluate `methods` on `env` over `seeds` × `grid`, and select as the paper does.

    Each (method, shape) group compiles once; its (config, seed) runs train side by side.
    """
    run = Sweep.create(
        env, env_options, methods, seeds, total_env_steps, grid, eval_every, eval_episodes, evals_per_chunk
    )
    run.start()
    while not run.done:
        run.step()
        if on_chunk is not None:
            on_chunk(run)
    return run.result()
