"""Every family through gymnax: make and the registry, the step API and auto-reset, jit and vmap without
retracing, option errors, and the task scale towards gymnasium's physics."""

from __future__ import annotations

import chex
import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax import core

from families import FAMILIES, FAMILIES_BRAX_SLOW, batched, random_actions

GYMNAX_IDS = {
    "bandit": "Bandit-importjax",
    "cartpole": "CartPole-importjax",
    "cartpole-task": "CartPoleTask-importjax",
    "acrobot": "Acrobot-importjax",
    "maze2d": "Maze2d-importjax",
    "maze3d": "Maze3d-importjax",
    "pendulum": "Pendulum-importjax",
    "halfcheetah-vel": "HalfCheetahVel-importjax",
    "halfcheetah-dir": "HalfCheetahDir-importjax",
}


# ----------------------------------------------------------------------------------- tracing and jit
@pytest.mark.parametrize("family", FAMILIES_BRAX_SLOW)
def test_jit_vmap_over_keys_and_params_without_retracing(family):
    env, params = envs_jax.make(family)
    chex.clear_trace_counter()  # chex counts traces per function code, across parametrized cases

    @jax.jit
    @chex.assert_max_traces(n=1)
    def run(keys, params):
        obs, state = jax.vmap(env.reset)(keys, params)
        actions = jnp.zeros(keys.shape[0], jnp.int32)
        return jax.vmap(env.step)(keys, state, actions, params)

    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    out_a = run(keys, batched(params, 8, rho=jnp.linspace(0.0, 1.0, 8)))
    out_b = run(
        jax.random.split(jax.random.PRNGKey(1), 8), batched(params, 8, rho=jnp.full(8, 0.5, jnp.float32))
    )
    assert out_a[0].shape == out_b[0].shape == (8, *env.observation_space(params).shape)
    np.testing.assert_array_equal(np.asarray(out_a[5]["task_changed"])[[0, -1]], [False, True])


# -------------------------------------------------------------------------------- gymnax API & registry
@pytest.mark.parametrize("family", FAMILIES)
def test_gymnax_make_gives_our_env_and_train_params(family):
    gymnax_id = GYMNAX_IDS[family]
    assert gymnax_id in gymnax.registered_envs
    env, params = gymnax.make(gymnax_id)
    ours, our_params = envs_jax.make(family)
    assert type(env) is type(ours) and env.name == gymnax_id
    chex.assert_trees_all_equal(params, our_params)
    assert params.split == core.TRAIN


@pytest.mark.parametrize("family", FAMILIES_BRAX_SLOW)
def test_gymnax_make_and_step_api(family):
    env, params = gymnax.make(GYMNAX_IDS[family])

    obs, state = env.reset(jax.random.PRNGKey(0), params)
    assert obs.shape == env.observation_space(params).shape and obs.dtype == jnp.float32
    assert env.task(state) is state.task
    action = random_actions(env, jax.random.PRNGKey(5), 1)[0]
    out = env.step(jax.random.PRNGKey(1), state, action, params)
    assert len(out) == 6
    obs, new_state, reward, terminated, truncated, info = out
    assert obs.shape == env.observation_space(params).shape
    assert reward.shape == terminated.shape == truncated.shape == ()
    assert reward.dtype == jnp.float32 and terminated.dtype == truncated.dtype == jnp.bool_
    assert {"task_changed", "terminated", "truncated", "final_observation"} <= set(info)
    assert int(new_state.time) == 1
    space = env.action_space(params)
    assert env.num_actions == (
        space.n if isinstance(space, gymnax.environments.spaces.Discrete) else space.shape[0]
    )

    # Truncation at T: the step that reaches T truncates and auto-resets.
    T = params.max_steps_in_episode
    expected_T = {
        "bandit": 100,
        "cartpole": 100,
        "cartpole-task": 100,
        "acrobot": 500,
        "maze2d": 100,
        "maze3d": 100,
        "pendulum": 200,
        "halfcheetah-vel": 200,
        "halfcheetah-dir": 200,
    }
    assert expected_T[family] == T
    obs, new_state, reward, terminated, truncated, info = env.step(
        jax.random.PRNGKey(2), state.replace(time=T - 1), action, params
    )
    assert bool(truncated) and not bool(terminated)
    assert int(new_state.time) == 0
    _, not_yet, _, _, truncated, _ = env.step(
        jax.random.PRNGKey(2), state.replace(time=T - 2), action, params
    )
    assert not bool(truncated) and int(not_yet.time) == T - 1


def test_gymnax_make_passes_options():
    env, params = gymnax.make("Bandit-importjax", num_arms=7, mu_max=0.8, split="val")
    assert env.num_arms == 7 and env.num_actions == 7 and params.mu_max == 0.8 and params.split == core.VAL
    env, params = gymnax.make("CartPoleTask-importjax", num_train_tasks=100, rho=0.1)
    assert env.num_train_tasks == 100 and params.rho == 0.1
    env, _ = gymnax.make("Maze2d-importjax", scenario="B")
    assert env.scenario == "B"


def test_episode_end_auto_resets_with_a_fresh_task():
    env, params = envs_jax.make("cartpole", rho=0.0)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    fallen = state.replace(theta=jnp.float32(0.5))
    obs, new_state, reward, terminated, truncated, info = env.step(
        jax.random.PRNGKey(1), fallen, jnp.int32(0), params
    )
    assert bool(terminated) and float(reward) == 1.0
    assert int(new_state.time) == 0 and abs(float(new_state.theta)) <= 0.05
    assert float(info["final_observation"][2]) > 0.2
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(env.get_obs(new_state)))
    assert not np.array_equal(np.asarray(new_state.task), np.asarray(state.task))


# ---------------------------------------------------------------------------------------- bad options
@pytest.mark.parametrize(
    "family, options, field",
    [
        ("bandit", {"num_arms": 1}, "num_arms"),
        ("bandit", {"rho": 1.5}, "rho"),
        ("bandit", {"mu_min": 0.8, "mu_max": 0.5}, "mu_min"),
        ("bandit", {"mu_max": 1.2}, "mu_max"),
        ("bandit", {"split": "foo"}, "split"),
        ("bandit", {"colour": "red"}, "colour"),
        ("bandit", {"name": 0}, "name"),  # not make()'s own argument (the fuzz tests found it)
        ("cartpole", {"rho": 1.5}, "rho"),
        ("cartpole", {"rho": -0.1}, "rho"),
        ("cartpole", {"split": "foo"}, "split"),
        ("cartpole", {"gravity": 9.8}, "gravity"),
        ("cartpole-task", {"num_train_tasks": 0}, "num_train_tasks"),
        ("cartpole-task", {"rho": 1.5}, "rho"),
        ("acrobot", {"rho": 1.5}, "rho"),
        ("acrobot", {"torque_noise_max": -1.0}, "torque_noise_max"),
        ("acrobot", {"split": "foo"}, "split"),
        ("maze2d", {"scenario": "C"}, "scenario"),
        ("maze2d", {"rho": 1.5}, "rho"),
        ("maze2d", {"unknown": 1}, "unknown"),
    ],
)
def test_bad_options_raise(family, options, field):
    with pytest.raises(envs_jax.TaskOptionError, match=field):
        envs_jax.make(family, **options)
    with pytest.raises(envs_jax.TaskOptionError, match=field):
        gymnax.make(GYMNAX_IDS[family], **options)


def test_unknown_family_raises():
    with pytest.raises(envs_jax.TaskOptionError, match="env"):
        envs_jax.make("pong")
    assert issubclass(envs_jax.TaskOptionError, ValueError)


@pytest.mark.parametrize("family", ["cartpole", "maze2d"])
def test_step_and_step_env_share_the_dynamics(family):
    """gymnax-style `step` (one draw per step) and `step_env` apply the same deterministic dynamics."""
    env, params = envs_jax.make(family, rho=0.0)
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    actions = jnp.arange(64) % env.num_actions
    both = jax.jit(
        lambda keys, states: (
            jax.vmap(env.step, in_axes=(0, 0, 0, None))(keys, states, actions, params),
            jax.vmap(env.step_env, in_axes=(0, 0, 0, None))(keys[::-1], states, actions, params),
        )
    )
    stepped, direct = both(keys, states)
    going = ~np.asarray(stepped[3] | stepped[4])
    assert going.all()
    # The two compiled graphs may fuse differently (FMA): equal to a few float32 ulps.
    chex.assert_trees_all_close(stepped[:3], direct[:3], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("family", ["cartpole", "acrobot", "pendulum"])
def test_task_scale_shrinks_every_split_towards_gymnasiums_physics(family):
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    for split in ("train", "val", "test"):
        env, params = envs_jax.make(family, split=split)
        default = np.asarray(env.default_task or np.zeros(env.task_dim), np.float32)

        def tasks(scale, env=env, params=params):
            states = jax.vmap(env.reset_env, in_axes=(0, None))(keys, params.replace(task_scale=scale))[1]
            return np.asarray(jax.vmap(env.task)(states))

        full = tasks(1.0)
        assert np.abs(full).max() > 0.5
        np.testing.assert_allclose(tasks(0.5), 0.5 * full + 0.5 * default, rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(tasks(0.0), np.broadcast_to(default, full.shape))


def test_cartpole_at_task_scale_zero_is_gymnasiums_cartpole_v1():
    env, params = envs_jax.make("cartpole", task_scale=0.0)
    _, state = env.reset_env(jax.random.PRNGKey(0), params)
    physics = {k: float(v) for k, v in envs_jax.cartpole.physics(env.task(state)).items()}
    assert physics == pytest.approx(
        {"gravity": 9.8, "masscart": 1.0, "masspole": 0.1, "length": 0.5, "force_mag": 10.0}
    )
