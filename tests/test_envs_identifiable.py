"""Every family's task can be told from a history: with the same keys and the same actions, chosen
without seeing μ, two different tasks give different observation histories within a few steps.

A family whose μ enters only through the reward passes only because it observes r_{t−1}: the same
check fails for halfcheetah-vel with that channel removed, which shows the check able to fail.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax import core
from envs_jax.halfcheetah_vel import HalfCheetahVel
from envs_jax.maze2d import FORWARD

BRAX = ("halfcheetah-vel", "halfcheetah-dir")
STEPS = {"bandit": 100, "maze2d": 6, "maze3d": 6, "halfcheetah-vel": 3, "halfcheetah-dir": 3}
DEFAULT_STEPS = 20


class HalfCheetahVelRewardHidden(HalfCheetahVel):
    """halfcheetah-vel observing brax's 17 values only: μ shows in the reward alone."""

    reward_in_observation = False


def two_tasks(family: str, env, params) -> list[dict[str, jax.Array]]:
    """The task fields of two different tasks: element 0 of the val pool and of the test pool (the
    mazes, whose splits share μ = ±1, take +1 and −1)."""
    if family.startswith("maze"):
        return [{"task": jnp.array([1.0])}, {"task": jnp.array([-1.0])}]
    zeros = jnp.zeros(env.task_uniforms)
    return [env.task_from_uniforms(zeros, params.replace(split=split)) for split in (core.VAL, core.TEST)]


def fixed_actions(family: str, env, steps: int) -> jax.Array:
    """Actions that ignore μ: each arm in turn (bandit), straight to the sign (mazes, scenario A: the
    sign is 5 cells north of the start), otherwise a fixed random sequence."""
    if family == "bandit":
        return jnp.arange(steps) % env.num_actions
    if family.startswith("maze"):
        return jnp.full(steps, FORWARD)
    keys = jax.random.split(jax.random.PRNGKey(7), steps)
    return jax.vmap(env.action_space().sample)(keys)


def observation_histories(env, params, tasks, actions) -> np.ndarray:
    """(2, steps + 1, *obs) observations from one reset key and one step key per step, under each task
    (ρ = 0: the task stays)."""
    reset_key, *step_keys = jax.random.split(jax.random.PRNGKey(3), actions.shape[0] + 1)
    stacked = jax.tree.map(lambda a, b: jnp.stack([a, b]), *tasks)

    @jax.jit
    @jax.vmap
    def history(fields):
        _, state = env.reset_env(reset_key, params)
        state = state.replace(**fields)

        def step(state, inputs):
            key, action = inputs
            obs, state, *_ = env.step_env(key, state, action, params)
            return state, obs

        obs = jax.lax.scan(step, state, (jnp.stack(step_keys), actions))[1]
        return jnp.concatenate([env.get_obs(state, params)[None], obs])

    return np.asarray(history(stacked))


def identifies(family: str, env) -> bool:
    """Whether two different tasks give observation histories that differ within STEPS steps."""
    params = env.default_params.replace(rho=0.0)
    tasks = two_tasks(family, env, params)
    assert any(not np.array_equal(a, b) for a, b in zip(*(jax.tree.leaves(t) for t in tasks), strict=True))
    actions = fixed_actions(family, env, STEPS.get(family, DEFAULT_STEPS))
    histories = observation_histories(env, params, tasks, actions)
    return bool(np.abs(histories[0] - histories[1]).max() > 1e-6)


@pytest.mark.parametrize("family", list(envs_jax.FAMILIES))
def test_every_family_tells_two_tasks_apart_from_a_history(family):
    env, _ = envs_jax.make(family)
    assert identifies(family, env)


def test_the_check_fails_where_mu_shows_in_the_reward_alone():
    env = HalfCheetahVelRewardHidden()
    assert env.observation_space().shape == (17,)
    assert not identifies("halfcheetah-vel", env)
