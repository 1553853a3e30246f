"""Pure-JAX environments with per-step task resampling, usable through gymnax's API and registry."""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Mapping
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


# What a learner takes from a family by default, for families registered with some (`register`).
DEFAULTS: dict[str, dict[str, Any]] = {}
PLUGINS = "importjax.envs"  # the entry-point group of families in other packages


def register(
    name: str, environment_class: type[TaskEnvironment], defaults: Mapping[str, Any] | None = None
) -> None:
    """Make a `TaskEnvironment` subclass a family: `make(name)`, the CLI's `--env name`, and gymnax's
    `gymnax.make(environment_class.gymnax_id)` build it. `defaults` are what a learner takes from it
    unless a sweep says otherwise (importjax reads `belief_kind`, `algorithm`, `hidden_size`,
    `task_embedding_size`)."""
    if not (isinstance(environment_class, type) and issubclass(environment_class, TaskEnvironment)):
        what = "class" if isinstance(environment_class, type) else type(environment_class).__name__
        label = getattr(environment_class, "__name__", None)
        raise TaskOptionError(
            f"env: {name!r} is a {what}{f' ({label})' if label else ''}, not a TaskEnvironment; allowed: a "
            "TaskEnvironment subclass"
        )
    if not hasattr(environment_class, "params_type"):  # what every family defines; the base does not
        raise TaskOptionError(
            f"env: {name!r} is {environment_class.__name__}, which defines no params_type; allowed: a "
            "TaskEnvironment subclass that defines one (a family)"
        )
    if FAMILIES.get(name, environment_class) is not environment_class:
        raise TaskOptionError(f"env: {name!r} is {FAMILIES[name].__name__}'s name; allowed: a new name")
    FAMILIES[name] = environment_class
    DEFAULTS[name] = dict(defaults or {})
    gymnax_id = getattr(environment_class, "gymnax_id", None)
    if gymnax_id and gymnax_id not in gymnax.registered_envs:
        gymnax.register(gymnax_id, environment_class)


def family(name: str) -> type[TaskEnvironment]:
    """The family called `name`: registered, found in the `importjax.envs` entry points (loading it
    registers it), or `package.module:Class`, imported and registered under that name."""
    if name not in FAMILIES:
        plugins = {entry.name: entry for entry in importlib.metadata.entry_points(group=PLUGINS)}
        if name in plugins:
            loaded = plugins[name].load()
            if name not in FAMILIES:  # an entry point may name the class, or a module that registers it
                register(name, loaded)
        elif ":" in name:
            module, _, attribute = name.partition(":")
            try:
                if not module or module.startswith(".") or not attribute.isidentifier():
                    raise ImportError("not an absolute module and a class name")
                cls = getattr(importlib.import_module(module), attribute)
            except (ImportError, AttributeError) as error:
                raise TaskOptionError(
                    f"env: {name!r} cannot be imported ({error}); allowed: package.module:Class"
                ) from None
            # A module that registered its class under a name of its own keeps that name's defaults.
            known = next((n for n, c in FAMILIES.items() if c is cls), None)
            register(name, cls, DEFAULTS.get(known))
    if name not in FAMILIES:
        raise TaskOptionError(f"env: got {name!r}, allowed: {', '.join(FAMILIES)}, or package.module:Class")
    return FAMILIES[name]


def make(name: str, /, **options: Any) -> tuple[TaskEnvironment, Any]:
    """Build a family by name (see `family`): returns (env, params); shape options go to the constructor."""
    cls = family(name)
    env = cls(**cls.check_options(options))
    return env, env.default_params


for _name, _cls in list(FAMILIES.items()):
    register(_name, _cls)

__all__ = [
    "FAMILIES",
    "Domain",
    "DomainError",
    "POOL_SIZE",
    "SPLITS",
    "TaskEnvironment",
    "TaskOptionError",
    "family",
    "make",
    "register",
    "save_frame",
    *[c.__name__ for c in FAMILIES.values()],
]
