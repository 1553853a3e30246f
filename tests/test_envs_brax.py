"""halfcheetah-vel: brax's own HalfCheetah step, varibad's velocity-target reward, the previous reward
in the observation, and a clear refusal without brax."""

import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.halfcheetah_vel import target_velocity


def test_a_step_is_braxs_halfcheetah_step_rewarded_for_the_target_velocity():
    env, params = envs_jax.make("halfcheetah-vel", rho=0.0)
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    first_obs, state = jax.vmap(env.reset_env, in_axes=(0, None))(keys, params)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (8, 6), minval=-1.0, maxval=1.0)

    @jax.jit
    def both(state, action):
        ours = jax.vmap(env.step_env, in_axes=(0, 0, 0, None))(keys, state, action, params)
        theirs = jax.vmap(env.brax_env.step)(state.brax_state, action)
        return ours, theirs

    (obs, new_state, reward, terminated, info), brax_next = both(state, actions)
    # brax's physics and observation, unchanged, then the previous reward (0 after a reset).
    np.testing.assert_array_equal(obs[:, :17], brax_next.obs)
    np.testing.assert_array_equal(obs[:, 17], reward)
    np.testing.assert_array_equal(first_obs[:, 17], 0.0)
    # varibad's HalfCheetahVel reward: control cost 0.05·|a|².
    expected = -jnp.abs(brax_next.metrics["x_velocity"] - target_velocity(state.task.T)) - 0.05 * jnp.sum(
        actions**2, -1
    )
    np.testing.assert_allclose(reward, expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(new_state.time, 1)
    assert not terminated.any() and not info["task_changed"].any()
    # Targets span varibad's [0, 3] m/s; the target is not in the observation.
    tasks = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(jax.random.PRNGKey(2), 500), params)[
        1
    ]
    targets = np.asarray(target_velocity(tasks.task.T))
    assert targets.min() < 0.1 and targets.max() > 2.9
    assert obs.shape == (8, 18) and env.observation_space(params).shape == (18,)


@pytest.mark.parametrize("family", ["halfcheetah-vel", "halfcheetah-dir"])
def test_without_brax_the_family_refuses_in_one_line(monkeypatch, family):
    monkeypatch.setitem(sys.modules, "brax", None)  # `import brax` now raises ImportError
    with pytest.raises(envs_jax.TaskOptionError) as refusal:
        envs_jax.make(family)
    assert (
        str(refusal.value) == f"env: '{family}' needs brax; allowed: pip install -e '.[brax]' (or '.[test]')"
    )
