"""Property tests: for random params and actions, every family stays within its spaces and ranges."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

import envs_jax

STEPS = 60


@functools.cache
def rollout(family: str, constructor: tuple):
    env = envs_jax.FAMILIES[family](**dict(constructor))

    @jax.jit
    def run(key, params, actions):
        def step(state, inputs):
            key, action = inputs
            obs, state, reward, terminated, truncated, _ = env.step(key, state, action, params)
            return state, (obs, env.task(state), reward, terminated | truncated)

        _, state = env.reset(key, params)
        return jax.lax.scan(step, state, (jax.random.split(key, STEPS), actions))[1]

    return env, run


def check(env, params, outputs):
    obs, tasks, rewards, _ = (np.asarray(x) for x in outputs)
    space, task_space = env.observation_space(params), env.task_space(params)
    assert np.isfinite(obs).all() and np.isfinite(tasks).all() and np.isfinite(rewards).all()
    assert (obs >= np.asarray(space.low) - 1e-6).all() and (obs <= np.asarray(space.high) + 1e-6).all()
    assert (tasks >= np.asarray(task_space.low)).all() and (tasks <= np.asarray(task_space.high)).all()
    return rewards


probabilities = st.floats(0.0, 1.0)
seeds = st.integers(0, 2**31 - 1)
common = settings(max_examples=15, deadline=None)


@common
@given(
    seed=seeds, rho=probabilities, a=probabilities, b=probabilities, split=st.sampled_from(envs_jax.SPLITS)
)
def test_bandit(seed, rho, a, b, split):
    env, run = rollout("bandit", (("num_arms", 4),))
    params = env.default_params.replace(
        rho=rho, mu_min=min(a, b), mu_max=max(a, b), split=envs_jax.SPLITS.index(split)
    )
    actions = jax.random.randint(jax.random.PRNGKey(seed), (STEPS,), 0, 4)
    outputs = run(jax.random.PRNGKey(seed), params, actions)
    rewards = check(env, params, outputs)
    assert set(np.unique(rewards)) <= {0.0, 1.0}
    assert (np.asarray(outputs[1]).max(-1) <= max(a, b) + 1e-6).all()


@common
@given(
    seed=seeds,
    rho=probabilities,
    family=st.sampled_from(["cartpole", "cartpole-task", "acrobot", "maze2d"]),
    split=st.sampled_from(envs_jax.SPLITS),
)
def test_control_and_maze(seed, rho, family, split):
    env, run = rollout(family, ())
    params = env.default_params.replace(rho=rho, split=envs_jax.SPLITS.index(split))
    actions = jax.random.randint(jax.random.PRNGKey(seed + 1), (STEPS,), 0, env.num_actions)
    outputs = run(jax.random.PRNGKey(seed), params, actions)
    rewards = check(env, params, outputs)
    allowed = {"cartpole": {1.0}, "cartpole-task": {1.0}, "acrobot": {-1.0, 0.0}, "maze2d": {-1.0, 0.0, 1.0}}[
        family
    ]
    assert set(np.unique(rewards)) <= allowed


@common
@given(seed=seeds, noise=st.floats(0.0, 1.0))
def test_acrobot_torque_noise(seed, noise):
    env, run = rollout("acrobot", ())
    params = env.default_params.replace(torque_noise_max=noise)
    outputs = run(jax.random.PRNGKey(seed), params, jnp.zeros(STEPS, jnp.int32))
    check(env, params, outputs)


@common
@given(seed=seeds, scale=st.floats(0.0, 1.0), family=st.sampled_from(["pendulum", "acrobot"]))
@example(seed=0, scale=1.0, family="pendulum")
@example(seed=0, scale=0.0, family="acrobot")
def test_torque_inversion_fades_with_task_scale(seed, scale, family):
    """A fraction task_scale / 2 of the tasks invert the torque: μ_i > 0 at 1, none at 0."""
    env, params = envs_jax.make(family, task_scale=scale)
    module, index = {"pendulum": (envs_jax.pendulum, 3), "acrobot": (envs_jax.acrobot, 6)}[family]
    keys = jax.random.split(jax.random.PRNGKey(seed), 2000)
    tasks = jax.vmap(env.reset_env, in_axes=(0, None))(keys, params)[1].task
    inverted = np.asarray(jax.vmap(module.physics, in_axes=(0, None))(tasks, scale)["torque_sign"]) < 0
    if scale == 1.0:
        np.testing.assert_array_equal(inverted, np.asarray(tasks[:, index]) > 0)
    if scale == 0.0:
        assert not inverted.any()
    assert abs(inverted.mean() - scale / 2) < 0.05
