"""Pure-JAX environments with per-step task resampling, usable through gymnax's API and registry."""

from __future__ import annotations

from typing import Any

import gymnax

from envs_jax.acrobot import Acrobot
from envs_jax.bandit import Bandit
from envs_jax.cartpole import CartPole, CartPoleTask
from envs_jax.core import POOL_SIZE, SPLITS, TaskEnvironment, TaskOptionError
from envs_jax.domains import Domain, DomainError
from envs_jax.halfcheetah_dir import HalfCheetahDir
from envs_jax.halfcheetah_vel import HalfCheetahVel
from envs_jax.maze2d import Maze2d
from envs_jax.maze3d import Maze3d, save_frame
from envs_jax.pendulum import Pendulum

FAMILIES: dict[str, type[TaskEnvironment]] = {
    "bandit": Bandit,
    "cartpole": CartPole,
    "cartpole-task": CartPoleTask,
    "acrobot": Acrobot,
    "maze2d": Maze2d,
    "maze3d": Maze3d,
    "pendulum": Pendulum,
    "halfcheetah-vel": HalfCheetahVel,
    "halfcheetah-dir": HalfCheetahDir,
}


def make(name: str, /, **options: Any) -> tuple[TaskEnvironment, Any]:
    """Build a family by name: returns (env, params); shape options go to the constructor."""
    if name not in FAMILIES:
        raise TaskOptionError(f"env: got {name!r}, allowed: {', '.join(FAMILIES)}")
    env = FAMILIES[name](**FAMILIES[name].check_options(options))
    return env, env.default_params


def _register() -> None:
    for cls in FAMILIES.values():
        if cls.gymnax_id not in gymnax.registered_envs:
            gymnax.register(cls.gymnax_id, cls)


_register()

__all__ = [
    "FAMILIES",
    "Domain",
    "DomainError",
    "POOL_SIZE",
    "SPLITS",
    "TaskEnvironment",
    "TaskOptionError",
    "make",
    "save_frame",
    *[c.__name__ for c in FAMILIES.values()],
]
