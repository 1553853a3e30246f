"""halfcheetah-dir: brax's HalfCheetah step, varibad's direction reward, the previous reward observed,
directions flipping within an episode, and fixed val/test pools."""

import gymnax
import jax
import jax.numpy as jnp
import numpy as np

import envs_jax
from envs_jax import core

NUM = 256


def test_a_step_is_braxs_halfcheetah_step_rewarded_for_the_direction_and_the_direction_flips():
    env, params = envs_jax.make("halfcheetah-dir", rho=0.5)
    keys = jax.random.split(jax.random.PRNGKey(0), NUM)
    first_obs, state = jax.vmap(env.reset_env, in_axes=(0, None))(keys, params)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (NUM, 6), minval=-1.0, maxval=1.0)

    @jax.jit
    def both(state, action):
        ours = jax.vmap(env.step_env, in_axes=(0, 0, 0, None))(keys, state, action, params)
        theirs = jax.vmap(env.brax_env.step)(state.brax_state, action)
        return ours, theirs

    (obs, new_state, reward, terminated, info), brax_next = both(state, actions)
    np.testing.assert_array_equal(obs[:, :17], brax_next.obs)
    np.testing.assert_array_equal(obs[:, 17], reward)
    np.testing.assert_array_equal(first_obs[:, 17], 0.0)
    # The reward is under the direction of the step's start; the change comes after it.
    expected = state.task[:, 0] * brax_next.metrics["x_velocity"] - 0.05 * jnp.sum(actions**2, -1)
    np.testing.assert_allclose(reward, expected, rtol=1e-5, atol=1e-6)
    assert not terminated.any() and obs.shape == (NUM, 18)

    directions = np.asarray(state.task[:, 0])
    assert set(np.unique(directions)) == {-1.0, 1.0} and abs(directions.mean()) < 0.2
    changed = np.asarray(info["task_changed"])
    flipped = np.asarray(new_state.task[:, 0]) != directions
    assert 0.35 < changed.mean() < 0.65  # ρ = 0.5: a fresh draw
    assert 0.13 < flipped.mean() < 0.37 and not (flipped & ~changed).any()  # half the draws flip


def test_val_and_test_draw_from_their_own_fixed_pools():
    env, params = envs_jax.make("halfcheetah-dir")
    assert env.val_pool.shape == env.test_pool.shape == (core.POOL_SIZE, 1)
    for pool in (env.val_pool, env.test_pool):
        assert set(np.unique(np.asarray(pool))) == {-1.0, 1.0}
    assert not np.array_equal(env.val_pool, env.test_pool)
    uniforms = jnp.linspace(0.0, 0.999, core.POOL_SIZE)[:, None]
    for split, pool in ((core.VAL, env.val_pool), (core.TEST, env.test_pool)):
        drawn = jax.vmap(env.task_from_uniforms, in_axes=(0, None))(uniforms, params.replace(split=split))
        np.testing.assert_array_equal(drawn["task"], pool)
    assert "HalfCheetahDir-importjax" in gymnax.registered_envs
    assert envs_jax.FAMILIES["halfcheetah-dir"] is envs_jax.HalfCheetahDir
