"""What the methods need to know of an environment family: shapes, belief kind, the paper's choices."""

from __future__ import annotations

import dataclasses
from typing import Any

import envs_jax
from envs_jax import TaskEnvironment
from importjax.networks.actions import ActionHead, action_head
from importjax.systems.config import Shape

ALGORITHMS = ("a2c", "reinforce")


@dataclasses.dataclass(frozen=True)
class FamilyDefaults:
    """The paper's choices for a family (its appendices B.2 and C)."""

    belief_kind: str  # distrax belief of TS and TI over μ (see `networks.BELIEF_KINDS`)
    algorithm: str  # a2c, or reinforce (no critic: the mazes)
    hidden_size: int  # hs
    task_embedding_size: int  # hs_μ
    reward_kind: str = "Normal"  # VariBAD's reward decoder: Bernoulli where rewards are 0 or 1, else Normal


FAMILY_DEFAULTS = {
    "bandit": FamilyDefaults("Beta", "a2c", 32, 32, "Bernoulli"),
    "cartpole": FamilyDefaults("Normal", "a2c", 16, 16),
    "cartpole-task": FamilyDefaults("Categorical", "a2c", 16, 16),
    "acrobot": FamilyDefaults("Normal", "a2c", 64, 64),
    "maze2d": FamilyDefaults("Bernoulli", "reinforce", 16, 8),
    "maze3d": FamilyDefaults("Bernoulli", "reinforce", 16, 8),
    "pendulum": FamilyDefaults("Normal", "a2c", 32, 32),  # not in the paper: acrobot's choices, smaller
    "halfcheetah-vel": FamilyDefaults("Normal", "a2c", 64, 64),  # not in the paper: acrobot's choices
    "halfcheetah-dir": FamilyDefaults("Bernoulli", "a2c", 64, 64),  # not in the paper: μ = ±1, as the mazes'
}


# A family registered without defaults (`envs_jax.register`): a real-valued μ, A2C, the paper's mid size.
GENERIC = FamilyDefaults("Normal", "a2c", 32, 32)


def family_defaults(family: str) -> FamilyDefaults:
    """The paper's choices for its families; a registered family's own (`envs_jax.register`) over the
    generic ones otherwise (unknown keys refused in one line)."""
    if family in FAMILY_DEFAULTS:
        return FAMILY_DEFAULTS[family]
    given = envs_jax.DEFAULTS.get(family, {})
    fields = {f.name for f in dataclasses.fields(FamilyDefaults)}
    for key in given:
        if key not in fields:
            raise envs_jax.TaskOptionError(
                f"env: {family!r}'s defaults name {key!r}; allowed: {', '.join(sorted(fields))}"
            )
    defaults = dataclasses.replace(GENERIC, **given)
    if defaults.algorithm not in ALGORITHMS:
        raise envs_jax.TaskOptionError(
            f"env: {family!r}'s algorithm is {defaults.algorithm!r}; allowed: {', '.join(ALGORITHMS)}"
        )
    return defaults


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """An environment with its training params, the family's defaults and the training algorithm."""

    family: str
    env: TaskEnvironment
    env_params: Any  # the train split's params (concrete, or traced: see `Method.with_env_params`)
    defaults: FamilyDefaults
    num_steps: int  # T, the length of every rollout
    algorithm: str  # a2c or reinforce
    convolution: str = "xla"  # how pixel encoders compute convolutions: the backend's choice (`Networks`)

    @property
    def use_critic(self) -> bool:
        """A2C trains a critic as the baseline; REINFORCE has none."""
        return self.algorithm == "a2c"

    @property
    def action_head(self) -> ActionHead:
        """Categorical for a discrete action space, Gaussian for a box."""
        return action_head(self.env.action_space(self.env_params))

    @property
    def obs_shape(self) -> tuple[int, ...]:
        return tuple(self.env.observation_space(self.env_params).shape)

    @property
    def task_dim(self) -> int:
        return int(self.env.task_space(self.env_params).shape[0])

    def shape(self, **overrides: Any) -> Shape:
        """A Shape with the family's network sizes unless overridden."""
        sizes = {
            "hidden_size": self.defaults.hidden_size,
            "task_embedding_size": self.defaults.task_embedding_size,
        }
        return Shape(**{**sizes, **overrides})


def make_problem(family: str, options: dict[str, Any] | None = None, algorithm: str | None = None) -> Problem:
    """The train-split environment of `family` with `options` (see `envs_jax.make`), trained by
    `algorithm` (default: the family's, as in the paper)."""
    options = dict(options or {})
    if "split" in options:
        raise envs_jax.TaskOptionError(
            "split: chosen by the protocol (train to learn, val and test to evaluate); allowed: leave it out"
        )
    env, params = envs_jax.make(family, **options)
    defaults = family_defaults(family)
    return Problem(
        family, env, params, defaults, int(params.max_steps_in_episode), algorithm or defaults.algorithm
    )
