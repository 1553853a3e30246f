"""Our cartpole, acrobot and pendulum transitions against gymnasium's CartPole-v1, Acrobot-v1, Pendulum-v1.

For each random task μ we set gymnasium's attributes to the physics μ maps to (written out again here,
independently of envs_jax, in `set_cartpole_physics` and `set_acrobot_physics`), put gymnasium in our
(float32) state and compare one step, then short rollouts under a fixed task. Task resampling is
switched off (rho = 0) so only the dynamics are compared.
"""

from __future__ import annotations

import math

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.acrobot import AcrobotState
from envs_jax.cartpole import THETA_THRESHOLD, X_THRESHOLD, CartPoleState, CartPoleTaskState
from envs_jax.pendulum import PendulumState

NUM_TASKS = 200
ROLLOUT_TASKS = 12
ROLLOUT_STEPS = 30


def set_cartpole_physics(gym_env, mu: np.ndarray) -> None:
    mu = mu.astype(np.float64)
    env = gym_env.unwrapped
    env.gravity = 9.8 + 5.0 * mu[0]
    env.masscart = 1.0 + 0.5 * mu[1]
    env.masspole = 0.1 + 0.09 * mu[2]
    env.length = 0.5 + 0.3 * mu[3]
    env.force_mag = 10.0 * mu[4]
    env.total_mass = env.masspole + env.masscart
    env.polemass_length = env.masspole * env.length


def set_acrobot_physics(gym_env, mu: np.ndarray) -> None:
    mu = mu.astype(np.float64)
    env = gym_env.unwrapped
    env.LINK_LENGTH_1 = 1.0 + 0.5 * mu[0]
    env.LINK_LENGTH_2 = 1.0 + 0.5 * mu[1]
    env.LINK_MASS_1 = 1.0 + 0.5 * mu[2]
    env.LINK_MASS_2 = 1.0 + 0.5 * mu[3]
    env.MAX_VEL_1 = 4 * math.pi + math.pi * mu[4]
    env.MAX_VEL_2 = 9 * math.pi + 2 * math.pi * mu[5]
    env.AVAIL_TORQUE = [1.0, 0.0, -1.0] if mu[6] > 0 else [-1.0, 0.0, 1.0]
    env.torque_noise_max = 0.0
    env.book_or_nips = "book"


def random_tasks(seed: int, dim: int, num: int = NUM_TASKS) -> np.ndarray:
    """Random μ in [-1, 1]^dim; the first rows force the sign of the last coordinate both ways."""
    mu = np.random.default_rng(seed).uniform(-1.0, 1.0, (num, dim)).astype(np.float32)
    mu[: num // 4, -1] = -np.abs(mu[: num // 4, -1])  # cartpole: reversed push; acrobot: normal torques
    mu[num // 4 : num // 2, -1] = np.abs(mu[num // 4 : num // 2, -1])
    return mu


# --------------------------------------------------------------------------------------------- cartpole
def cartpole_states(seed: int, num: int = NUM_TASKS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    high = np.array([2.5, 3.0, 0.25, 3.0])
    return rng.uniform(-high, high, (num, 4)).astype(np.float32)


def gym_cartpole_step(gym_env, mu, state, action):
    set_cartpole_physics(gym_env, mu)
    env = gym_env.unwrapped
    env.state = np.asarray(state, np.float64)
    env.steps_beyond_terminated = None
    obs, reward, terminated, _, _ = env.step(int(action))
    return np.asarray(env.state), reward, terminated


@pytest.fixture(scope="module")
def gym_cartpole():
    env = gymnasium.make("CartPole-v1")
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.parametrize("family", ["cartpole", "cartpole-task"])
def test_cartpole_single_step_matches_gymnasium(gym_cartpole, family):
    env, params = envs_jax.make(family, rho=0.0)
    mu = random_tasks(0, 5)
    mu[:20, 4] = 0.0  # the push can vanish
    states = cartpole_states(1)
    actions = np.random.default_rng(2).integers(0, 2, NUM_TASKS)

    def ours(key, s, m, a):
        fields = {"x": s[0], "x_dot": s[1], "theta": s[2], "theta_dot": s[3], "time": jnp.int32(3)}
        if family == "cartpole":
            state = CartPoleState(**fields, task=m)
        else:  # the dynamics field drives the physics; the descriptor is an (irrelevant) one-hot id
            state = CartPoleTaskState(**fields, task=jax.nn.one_hot(0, env.num_train_tasks), dynamics=m)
        obs, new_state, reward, terminated, info = env.step_env(key, state, a, params)
        return obs, new_state, reward, terminated, info["task_changed"]

    keys = jax.random.split(jax.random.PRNGKey(0), NUM_TASKS)
    obs, new_state, reward, terminated, changed = jax.jit(jax.vmap(ours))(keys, states, mu, actions)
    expected = [gym_cartpole_step(gym_cartpole, mu[i], states[i], actions[i]) for i in range(NUM_TASKS)]
    expected_state = np.stack([e[0] for e in expected])
    expected_terminated = np.array([e[2] for e in expected])

    np.testing.assert_allclose(np.asarray(obs), expected_state, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(new_state.time), 4)
    np.testing.assert_array_equal(np.asarray(reward), 1.0)
    assert not np.asarray(changed).any()
    np.testing.assert_array_equal(
        np.asarray(new_state.task if family == "cartpole" else new_state.dynamics), mu
    )
    # Termination flags agree except where float32 and float64 land within 1e-5 of a threshold.
    margin = np.minimum(
        np.abs(np.abs(expected_state[:, 0]) - X_THRESHOLD),
        np.abs(np.abs(expected_state[:, 2]) - THETA_THRESHOLD),
    )
    clear = margin > 1e-5
    assert clear.sum() > 0.95 * NUM_TASKS
    np.testing.assert_array_equal(np.asarray(terminated)[clear], expected_terminated[clear])
    assert 0.1 * NUM_TASKS < expected_terminated.sum() < 0.9 * NUM_TASKS  # both outcomes are exercised


def test_cartpole_reversed_push_moves_the_other_way():
    env, params = envs_jax.make("cartpole", rho=0.0)
    state = CartPoleState(
        x=0.0, x_dot=0.0, theta=0.0, theta_dot=0.0, task=jnp.array([0, 0, 0, 0, -1.0]), time=0
    )
    _, new_state, _, _, info = env.step_env(jax.random.PRNGKey(0), state, jnp.int32(1), params)
    assert not info["task_changed"]
    assert new_state.x_dot < 0  # action 1 pushes with +force_mag = -10


def test_cartpole_rollout_matches_gymnasium(gym_cartpole):
    env, params = envs_jax.make("cartpole", rho=0.0)
    mu = random_tasks(3, 5, ROLLOUT_TASKS)
    starts = np.random.default_rng(4).uniform(-0.05, 0.05, (ROLLOUT_TASKS, 4)).astype(np.float32)
    actions = np.random.default_rng(5).integers(0, 2, (ROLLOUT_TASKS, ROLLOUT_STEPS))

    def rollout(s, m, acts):
        state = CartPoleState(x=s[0], x_dot=s[1], theta=s[2], theta_dot=s[3], task=m, time=0)

        def body(state, a):
            obs, state, _, terminated, _ = env.step_env(jax.random.PRNGKey(0), state, a, params)
            return state, (obs, terminated)

        return jax.lax.scan(body, state, acts)[1]

    obs, terminated = jax.jit(jax.vmap(rollout))(starts, mu, actions)
    for i in range(ROLLOUT_TASKS):
        set_cartpole_physics(gym_cartpole, mu[i])
        gym_cartpole.unwrapped.state = starts[i].astype(np.float64)
        for t in range(ROLLOUT_STEPS):
            gym_cartpole.unwrapped.steps_beyond_terminated = None
            gym_obs, _, gym_terminated, _, _ = gym_cartpole.unwrapped.step(int(actions[i, t]))
            # float32 against float64 Euler: errors grow over the rollout.
            np.testing.assert_allclose(np.asarray(obs[i, t]), gym_obs, rtol=1e-4, atol=1e-4)
            assert bool(terminated[i, t]) == gym_terminated


# --------------------------------------------------------------------------------------------- acrobot
def acrobot_states(seed: int, num: int = NUM_TASKS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    high = np.array([math.pi, math.pi, 3 * math.pi, 7 * math.pi])
    return rng.uniform(-high, high, (num, 4)).astype(np.float32)


def angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + math.pi) % (2 * math.pi) - math.pi)


@pytest.fixture(scope="module")
def gym_acrobot():
    env = gymnasium.make("Acrobot-v1")
    env.reset(seed=0)
    yield env
    env.close()


def our_acrobot_state(s, m, time=0):
    return AcrobotState(
        joint_angle_1=s[0], joint_angle_2=s[1], velocity_1=s[2], velocity_2=s[3], task=m, time=time
    )


def test_acrobot_single_step_matches_gymnasium(gym_acrobot):
    env, params = envs_jax.make("acrobot", rho=0.0, torque_noise_max=0.0)
    mu = random_tasks(10, 7)
    states = acrobot_states(11)
    # Start some states near the goal line so both termination outcomes occur.
    states[:40, 0] = np.random.default_rng(12).uniform(2.2, math.pi, 40)
    actions = np.random.default_rng(13).integers(0, 3, NUM_TASKS)

    def ours(key, s, m, a):
        obs, state, reward, terminated, info = env.step_env(key, our_acrobot_state(s, m, 7), a, params)
        return obs, state, reward, terminated, info["task_changed"]

    keys = jax.random.split(jax.random.PRNGKey(1), NUM_TASKS)
    obs, new_state, reward, terminated, changed = jax.jit(jax.vmap(ours))(keys, states, mu, actions)
    gym_obs, gym_state, gym_reward, gym_terminated = [], [], [], []
    for i in range(NUM_TASKS):
        set_acrobot_physics(gym_acrobot, mu[i])
        gym_acrobot.unwrapped.state = states[i].astype(np.float64)
        o, r, term, _, _ = gym_acrobot.unwrapped.step(int(actions[i]))
        gym_obs.append(o)
        gym_state.append(np.asarray(gym_acrobot.unwrapped.state))
        gym_reward.append(r)
        gym_terminated.append(term)
    gym_obs, gym_state = np.stack(gym_obs), np.stack(gym_state)
    gym_terminated = np.array(gym_terminated)

    # float32 RK4 against float64 RK4: velocities reach ~30 rad/s, so the absolute error scales with
    # them; rtol 1e-5 with atol 1e-5 holds on the observation.
    np.testing.assert_allclose(np.asarray(obs), gym_obs, rtol=1e-5, atol=1e-5)
    ours_angles = np.stack([np.asarray(new_state.joint_angle_1), np.asarray(new_state.joint_angle_2)], 1)
    assert angle_gap(ours_angles, gym_state[:, :2]).max() < 1e-5
    assert (np.abs(ours_angles) <= math.pi + 1e-6).all()
    np.testing.assert_allclose(np.asarray(new_state.velocity_1), gym_state[:, 2], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(new_state.velocity_2), gym_state[:, 3], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(new_state.time), 8)
    assert not np.asarray(changed).any()
    # Termination and reward agree except within 1e-5 of the goal line.
    height = -np.cos(gym_state[:, 0]) - np.cos(gym_state[:, 1] + gym_state[:, 0])
    clear = np.abs(height - 1.0) > 1e-5
    assert clear.sum() > 0.95 * NUM_TASKS
    np.testing.assert_array_equal(np.asarray(terminated)[clear], gym_terminated[clear])
    np.testing.assert_array_equal(np.asarray(reward)[clear], np.array(gym_reward)[clear])
    assert 5 <= gym_terminated.sum() <= NUM_TASKS - 5
    # The velocity bounds bind in some cases (the states start up to 7π rad/s on the second joint).
    max_vel = np.stack([4 * math.pi + math.pi * mu[:, 4], 9 * math.pi + 2 * math.pi * mu[:, 5]], 1)
    assert (np.isclose(np.abs(gym_state[:, 2:]), max_vel, rtol=1e-6)).sum() >= 3


def test_acrobot_inverted_torques():
    env, params = envs_jax.make("acrobot", rho=0.0, torque_noise_max=0.0)
    state = our_acrobot_state(jnp.zeros(4), jnp.zeros(7))
    key = jax.random.PRNGKey(0)
    normal = env.step_env(key, state, jnp.int32(2), params)[1]
    inverted = env.step_env(key, state.replace(task=jnp.zeros(7).at[6].set(0.5)), jnp.int32(0), params)[1]
    assert normal.velocity_2 > 0
    np.testing.assert_allclose(np.asarray(inverted.velocity_2), np.asarray(normal.velocity_2), rtol=1e-6)


def test_acrobot_rollout_matches_gymnasium(gym_acrobot):
    env, params = envs_jax.make("acrobot", rho=0.0, torque_noise_max=0.0)
    mu = random_tasks(14, 7, ROLLOUT_TASKS)
    starts = np.random.default_rng(15).uniform(-0.1, 0.1, (ROLLOUT_TASKS, 4)).astype(np.float32)
    actions = np.random.default_rng(16).integers(0, 3, (ROLLOUT_TASKS, ROLLOUT_STEPS))

    def rollout(s, m, acts):
        def body(state, a):
            obs, state, _, terminated, _ = env.step_env(jax.random.PRNGKey(0), state, a, params)
            return state, (obs, terminated)

        return jax.lax.scan(body, our_acrobot_state(s, m), acts)[1]

    obs, terminated = jax.jit(jax.vmap(rollout))(starts, mu, actions)
    for i in range(ROLLOUT_TASKS):
        set_acrobot_physics(gym_acrobot, mu[i])
        gym_acrobot.unwrapped.state = starts[i].astype(np.float64)
        for t in range(ROLLOUT_STEPS):
            gym_obs, _, gym_terminated, _, _ = gym_acrobot.unwrapped.step(int(actions[i, t]))
            # Acrobot is chaotic: float32 and float64 drift apart over the rollout.
            np.testing.assert_allclose(np.asarray(obs[i, t]), gym_obs, rtol=1e-3, atol=1e-3)
            assert bool(terminated[i, t]) == gym_terminated


# --------------------------------------------------------------------------------------------- pendulum
def set_pendulum_physics(gym_env, mu: np.ndarray) -> None:
    mu = mu.astype(np.float64)
    env = gym_env.unwrapped
    env.m = 1.0 + 0.5 * mu[0]
    env.l = 1.0 + 0.5 * mu[1]
    env.g = 10.0 + 5.0 * mu[2]


def gym_pendulum_torque(mu: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """gymnasium's torque for ours under μ: μ3 > 0 inverts it."""
    return -torque if mu[3] > 0 else torque


@pytest.fixture(scope="module")
def gym_pendulum():
    env = gymnasium.make("Pendulum-v1")
    env.reset(seed=0)
    yield env
    env.close()


def our_pendulum_state(s, m, time=0):
    return PendulumState(angle=s[0], velocity=s[1], task=m, time=time)


def test_pendulum_single_step_matches_gymnasium(gym_pendulum):
    env, params = envs_jax.make("pendulum", rho=0.0)
    mu = random_tasks(20, 4)
    rng = np.random.default_rng(21)
    states = np.stack([rng.uniform(-4.0, 4.0, NUM_TASKS), rng.uniform(-8.0, 8.0, NUM_TASKS)], 1)
    states = states.astype(np.float32)
    torques = rng.uniform(-3.0, 3.0, (NUM_TASKS, 1)).astype(np.float32)  # beyond ±2: clipped

    def ours(key, s, m, a):
        obs, state, reward, terminated, info = env.step_env(key, our_pendulum_state(s, m, 3), a, params)
        return obs, state, reward, terminated

    keys = jax.random.split(jax.random.PRNGKey(2), NUM_TASKS)
    obs, new_state, reward, terminated = jax.jit(jax.vmap(ours))(keys, states, mu, torques)
    gym_obs, gym_state, gym_reward = [], [], []
    for i in range(NUM_TASKS):
        set_pendulum_physics(gym_pendulum, mu[i])
        gym_pendulum.unwrapped.state = states[i].astype(np.float64)
        o, r, _, _, _ = gym_pendulum.unwrapped.step(gym_pendulum_torque(mu[i], torques[i]))
        gym_obs.append(o)
        gym_state.append(np.asarray(gym_pendulum.unwrapped.state))
        gym_reward.append(r)
    np.testing.assert_allclose(np.asarray(obs), np.stack(gym_obs), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(new_state.angle), np.stack(gym_state)[:, 0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(reward), np.array(gym_reward), rtol=1e-5, atol=1e-5)
    assert not np.asarray(terminated).any()
    assert (np.abs(np.stack(gym_state)[:, 1]) == 8.0).sum() >= 3  # the speed bound binds in some cases


def test_pendulum_rollout_matches_gymnasium(gym_pendulum):
    env, params = envs_jax.make("pendulum", rho=0.0)
    mu = random_tasks(22, 4, ROLLOUT_TASKS)
    rng = np.random.default_rng(23)
    starts = np.stack([rng.uniform(-np.pi, np.pi, ROLLOUT_TASKS), rng.uniform(-1, 1, ROLLOUT_TASKS)], 1)
    starts = starts.astype(np.float32)
    torques = rng.uniform(-2.5, 2.5, (ROLLOUT_TASKS, ROLLOUT_STEPS, 1)).astype(np.float32)

    def rollout(s, m, torques):
        def body(state, a):
            obs, state, reward, _, _ = env.step_env(jax.random.PRNGKey(0), state, a, params)
            return state, (obs, reward)

        return jax.lax.scan(body, our_pendulum_state(s, m), torques)[1]

    obs, reward = jax.jit(jax.vmap(rollout))(starts, mu, torques)
    for i in range(ROLLOUT_TASKS):
        set_pendulum_physics(gym_pendulum, mu[i])
        gym_pendulum.unwrapped.state = starts[i].astype(np.float64)
        for t in range(ROLLOUT_STEPS):
            gym_obs, gym_reward, *_ = gym_pendulum.unwrapped.step(gym_pendulum_torque(mu[i], torques[i, t]))
            np.testing.assert_allclose(np.asarray(obs[i, t]), gym_obs, rtol=1e-4, atol=1e-4)
            np.testing.assert_allclose(float(reward[i, t]), gym_reward, rtol=1e-4, atol=1e-4)
