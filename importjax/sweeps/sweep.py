"""Sweeps: seeds × hyperparameter grids of several methods, each shape group one compiled program.

Within a (method, shape) group every (config, seed) run sits side by side on a vmapped axis; Python
only loops over chunks of updates, which is where progress is reported and checkpoints are taken.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
from typing import Any

import jax
import numpy as np

from importjax.sweeps.backend import ExecutionPolicy
from importjax.sweeps.distributed import to_host
from importjax.sweeps.execution import GroupRun, build_group_runs
from importjax.sweeps.plan import MethodPlan, plan
from importjax.sweeps.resources import check_memory as check_plan_memory
from importjax.sweeps.results import SweepResult, method_result
from importjax.sweeps.spec import SweepSpec
from importjax.systems.problems import Problem
from importjax.systems.train import EvalRecord, RunState


@dataclasses.dataclass(eq=False)
class Sweep:
    """A planned sweep: every (method, shape) group advances in lockstep, one chunk at a time.

    `state_tree()` / `load_state_tree()` expose everything a checkpoint needs to resume exactly.
    """

    spec: SweepSpec
    problem: Problem
    plans: dict[str, MethodPlan]
    runs: dict[str, list[GroupRun]]
    policy: ExecutionPolicy

    @classmethod
    def create(
        cls, spec: SweepSpec, policy: ExecutionPolicy | None = None, check_memory: bool = True
    ) -> Sweep:
        """Plan the groups of a (validated) spec, refusing plans beyond the memory available (`SweepError`)
        unless `check_memory` is off (to read a run's checkpoint); nothing compiles yet."""
        problem = spec.problem()
        plans = plan(problem, spec.methods, spec.grid, spec.method_grids)
        policy = policy or ExecutionPolicy.for_backend()
        runs = build_group_runs(spec, problem, plans, policy)
        if check_memory:
            check_plan_memory(
                [run for group_runs in runs.values() for run in group_runs], policy.concurrent_groups
            )
        return cls(spec, problem, plans, runs, policy)

    @property
    def total_env_steps(self) -> int:
        return self.spec.total_env_steps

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
        """One chunk of every group that still has budget left (`policy.concurrent_groups` at a time).

        Groups share nothing, so the order they run in changes no result. Their results are then
        brought to the host one group after another, in the same order on every process."""
        pending = [run for _, run in self.group_runs if not run.done]
        workers = min(self.policy.concurrent_groups, len(pending))
        if workers <= 1:
            for run in pending:
                run.step()
        else:
            with concurrent.futures.ThreadPoolExecutor(workers) as pool:
                for future in [pool.submit(run.step) for run in pending]:
                    future.result()
        for run in pending:
            run.collect()

    def env_steps_reached(self) -> dict[str, int]:
        """Per method, the env steps of its slowest run (the budget for methods that do not learn)."""
        reached: dict[str, int] = {}
        for name, run in self.group_runs:
            steps = (
                int(run.progress.env_steps[: run.num_runs].min())
                if run.trainer.method.learns
                else self.total_env_steps
            )
            reached[name] = min(reached.get(name, steps), steps)
        return reached

    def env_steps_left(self) -> int:
        """The env steps the furthest-behind run still has to take (0 once every run is done): what a
        progress bar's ETA needs, since the sweep ends with its slowest run. A run that needs no more
        chunks (its budget spent, diverged, or a method that does not learn) has none left."""
        left = 0
        for _, run in self.group_runs:
            steps, done = run.progress.env_steps[: run.num_runs], run.progress.done[: run.num_runs]
            left = max(left, int(np.max(np.where(done, 0, self.total_env_steps - steps), initial=0)))
        return left

    def runs_between_evaluations(self) -> tuple[int, int]:
        """(runs whose budget ended inside an evaluation period, runs that learn). A larger budget
        continues such a run from there, so its later evaluations fall at other updates than in a run
        made with that budget from the start (every process calls this: the states are gathered)."""
        between = learning = 0
        for _, run in self.group_runs:
            if not run.trainer.method.learns:
                continue
            updates, diverged = (x[: run.num_runs] for x in to_host((run.state.updates, run.state.diverged)))
            between += int(np.sum((updates % run.trainer.eval_every != 0) & ~diverged))
            learning += run.num_runs
        return between, learning

    def state_tree(self) -> tuple[dict[str, RunState], dict[str, dict[str, np.ndarray]]]:
        """Train states and evaluation records of every group: what a checkpoint holds."""
        states = {f"{i}-{name}": run.state for i, (name, run) in enumerate(self.group_runs)}
        records = {f"{i}-{name}": run.stacked()._asdict() for i, (name, run) in enumerate(self.group_runs)}
        return states, records

    def load_state_tree(self, states: dict[str, RunState], records: dict[str, dict[str, Any]]) -> None:
        """Checkpointed states and records; the budget stays the spec's (a run may be given a larger one),
        placed as the restored leaves are, so the state's signature stays the one every chunk returns (a
        leaf placed otherwise compiled each group's chunk a second time after a resume)."""
        for i, (name, run) in enumerate(self.group_runs):
            state = states[f"{i}-{name}"]
            budget = jax.device_put(run.state.env_step_budget, state.env_step_budget.sharding)
            run.state = state.replace(env_step_budget=budget)
            run.records = [EvalRecord(**jax.tree.map(np.asarray, records[f"{i}-{name}"]))]
            run.collect()

    def result(self) -> SweepResult:
        """Every method's records so far, with the selection of the paper's appendix C."""
        methods = {}
        for name, method_plan in self.plans.items():
            groups = [
                (run.group.config_indices, run.stacked(), run.progress.diverged) for run in self.runs[name]
            ]
            methods[name] = method_result(name, method_plan.configs, groups, self.spec.seeds)
        env = {"name": self.spec.env, **self.spec.env_options}
        return SweepResult(env, self.spec.total_env_steps, self.spec.seeds, methods, sweep=self)
