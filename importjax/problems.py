"""What the methods need to know of an environment family: shapes, belief kind, algorithm."""

from __future__ import annotations

import dataclasses
from typing import Any

import envs_jax
from envs_jax import TaskEnvironment


@dataclasses.dataclass(frozen=True)
class FamilyDefaults:
    belief_kind: str  # distrax belief of TS and TI over μ
    use_critic: bool  # A2C (True) or REINFORCE (False, the mazes)
    hidden_size: int  # hs of the paper's appendix C
    task_embedding_size: int  # hs_μ


FAMILY_DEFAULTS = {
    "bandit": FamilyDefaults("beta", True, 32, 32),
    "cartpole": FamilyDefaults("normal", True, 16, 16),
    "cartpole-task": FamilyDefaults("categorical", True, 16, 16),
    "acrobot": FamilyDefaults("normal", True, 64, 64),
    "maze2d": FamilyDefaults("bernoulli", False, 16, 8),
    "maze3d": FamilyDefaults("bernoulli", False, 16, 8),
}


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """An environment with its training params and the family's defaults."""

    family: str
    env: TaskEnvironment
    env_params: Any  # the train split's params (concrete, or traced: see `Method.with_env_params`)
    defaults: FamilyDefaults
    num_steps: int  # T, the length of every rollout

    @property
    def num_actions(self) -> int:
        return self.env.num_actions

    @property
    def obs_shape(self) -> tuple[int, ...]:
        return tuple(self.env.observation_space(self.env_params).shape)

    @property
    def task_dim(self) -> int:
        return int(self.env.task_space(self.env_params).shape[0])


def make_problem(family: str, options: dict[str, Any] | None = None) -> Problem:
    """Build the train-split environment of `family` with `options` (see `envs_jax.make`)."""
    options = dict(options or {})
    if "split" in options:
        raise envs_jax.TaskOptionError(
            "split: chosen by the protocol (train to learn, val and test to evaluate); allowed: leave it out"
        )
    env, params = envs_jax.make(family, **options)
    return Problem(family, env, params, FAMILY_DEFAULTS[family], int(params.max_steps_in_episode))
