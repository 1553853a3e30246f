"""Maze2d: the optimal plans of scenarios A and B (checked against a breadth-first search), the sign,
the goals, the borders and the observation layout."""

from __future__ import annotations

from collections import deque

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.maze2d import GOAL_1, GOAL_2, HALF_WIDTH, SCENARIOS

F, L, R = 0, 1, 2  # forward, turn left, turn right
HEADINGS = [(0, 1), (1, 0), (0, -1), (-1, 0)]  # north, east, south, west


def bfs_optimal_length(start, sign, goal) -> int:
    """Fewest actions from `start` facing north to `goal` through the sign cell, in plain Python.

    A search state is (x, y, heading, seen sign); entering either goal ends the episode, so goal
    cells are never expanded, and only reaching `goal` after the sign counts.
    """
    first = (*start, 0, start == sign)
    distance = {first: 0}
    queue = deque([first])
    while queue:
        x, y, heading, seen = node = queue.popleft()
        if (x, y) in (GOAL_1, GOAL_2):
            if (x, y) == goal and seen:
                return distance[node]
            continue
        dx, dy = HEADINGS[heading]
        nx, ny = min(max(x + dx, -HALF_WIDTH), HALF_WIDTH), min(max(y + dy, -HALF_WIDTH), HALF_WIDTH)
        for succ in ((nx, ny, heading), (x, y, (heading - 1) % 4), (x, y, (heading + 1) % 4)):
            succ = (*succ, seen or succ[:2] == sign)
            if succ not in distance:
                distance[succ] = distance[node] + 1
                queue.append(succ)
    raise AssertionError("goal unreachable")


@pytest.fixture(scope="module")
def mazes():
    return {scenario: envs_jax.make("maze2d", scenario=scenario) for scenario in SCENARIOS}


def start_with(env, params, mu: float):
    _, state = env.reset(jax.random.PRNGKey(0), params)
    return state.replace(task=jnp.array([mu], jnp.float32))


def run_plan(env, params, state, plan):
    """Step `plan` with step_env; returns the observations, rewards and terminations per step."""
    step = jax.jit(env.step_env)
    observations, rewards, terminations = [np.asarray(env.get_obs(state, params))], [], []
    for t, action in enumerate(plan):
        obs, state, reward, terminated, info = step(jax.random.PRNGKey(t), state, jnp.int32(action), params)
        assert not bool(info["task_changed"])
        observations.append(np.asarray(obs))
        rewards.append(float(reward))
        terminations.append(bool(terminated))
    return np.stack(observations), np.array(rewards), np.array(terminations), state


def plan_a(mu: float) -> list[int]:
    return [F] * 5 + [F] * 5 + [L if mu < 0 else R] + [F] * 5


def plan_b(mu: float) -> list[int]:
    # Turn around, walk down to the sign (0, -5), face the goal's side, walk over, face north, walk up.
    side = L if mu > 0 else R  # facing south, east is on the left
    return [L, L] + [F] * 5 + [side] + [F] * 5 + [L if mu > 0 else R] + [F] * 10


def check_path(env, observations, sign, mu):
    positions = np.rint(observations[:, :2] * HALF_WIDTH).astype(int)
    on_sign = (positions == np.array(sign)).all(-1)
    assert on_sign.any()
    np.testing.assert_array_equal(observations[on_sign, 6], mu)
    np.testing.assert_array_equal(observations[~on_sign, 6], 0.0)
    np.testing.assert_array_equal(observations[:, 2:6].sum(-1), 1.0)
    return positions


@pytest.mark.parametrize("mu", [-1.0, 1.0])
def test_scenario_a_optimal_plan(mazes, mu):
    env, params = mazes["A"]
    goal = GOAL_2 if mu > 0 else GOAL_1
    plan = plan_a(mu)
    assert len(plan) == 16 == bfs_optimal_length((0, -5), (0, 0), goal)
    observations, rewards, terminations, state = run_plan(env, params, start_with(env, params, mu), plan)
    positions = check_path(env, observations, (0, 0), mu)
    np.testing.assert_array_equal(positions[0], (0, -5))
    np.testing.assert_array_equal(positions[5], (0, 0))  # the sign after 5 steps
    np.testing.assert_array_equal(positions[10], (0, 5))
    np.testing.assert_array_equal(positions[-1], goal)
    # Heading after the turn: west for G1, east for G2 (one-hot order N, E, S, W).
    np.testing.assert_array_equal(observations[-1, 2:6], [0, 0, 0, 1] if mu < 0 else [0, 1, 0, 0])
    np.testing.assert_array_equal(rewards, [0.0] * 15 + [1.0])
    np.testing.assert_array_equal(terminations, [False] * 15 + [True])
    assert int(state.time) == 16


@pytest.mark.parametrize("mu", [-1.0, 1.0])
def test_scenario_a_wrong_goal(mazes, mu):
    env, params = mazes["A"]
    plan = plan_a(-mu)  # heads for the other goal
    observations, rewards, terminations, _ = run_plan(env, params, start_with(env, params, mu), plan)
    np.testing.assert_array_equal(np.rint(observations[-1, :2] * HALF_WIDTH), GOAL_1 if mu > 0 else GOAL_2)
    np.testing.assert_array_equal(rewards, [0.0] * 15 + [-1.0])
    np.testing.assert_array_equal(terminations, [False] * 15 + [True])


@pytest.mark.parametrize("mu", [-1.0, 1.0])
def test_scenario_b_optimal_plan(mazes, mu):
    env, params = mazes["B"]
    goal = GOAL_2 if mu > 0 else GOAL_1
    plan = plan_b(mu)
    assert len(plan) == bfs_optimal_length((0, 0), (0, -5), goal) == 24
    observations, rewards, terminations, _ = run_plan(env, params, start_with(env, params, mu), plan)
    positions = check_path(env, observations, (0, -5), mu)
    np.testing.assert_array_equal(positions[0], (0, 0))
    np.testing.assert_array_equal(positions[7], (0, -5))
    np.testing.assert_array_equal(positions[-1], goal)
    np.testing.assert_array_equal(rewards, [0.0] * (len(plan) - 1) + [1.0])
    np.testing.assert_array_equal(terminations, [False] * (len(plan) - 1) + [True])
    # The wrong goal by the mirrored plan.
    _, rewards, terminations, _ = run_plan(env, params, start_with(env, params, -mu), plan)
    assert rewards[-1] == -1.0 and terminations[-1] and not terminations[:-1].any()


def test_start_observation_and_layout(mazes):
    for scenario, (env, params) in mazes.items():
        obs, state = env.reset(jax.random.PRNGKey(1), params)
        start = SCENARIOS[scenario]["start"]
        assert obs.shape == (7,) and obs.dtype == jnp.float32
        assert env.observation_space(params).shape == (7,)
        sign_value = float(state.task[0]) if start == SCENARIOS[scenario]["sign"] else 0.0
        np.testing.assert_allclose(np.asarray(obs), [start[0] / 6, start[1] / 6, 1, 0, 0, 0, sign_value])
    env, params = mazes["A"]
    state = start_with(env, params, 1.0)
    step = jax.jit(env.step_env)
    expected = {R: [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]], L: [[0, 0, 0, 1], [0, 0, 1, 0]]}
    for action, headings in expected.items():
        s = state
        for heading in headings:
            obs, s, reward, terminated, _ = step(jax.random.PRNGKey(0), s, jnp.int32(action), params)
            np.testing.assert_array_equal(np.asarray(obs[2:6]), heading)
            np.testing.assert_array_equal(np.asarray(s.position), state.position)  # turning does not move
            assert float(reward) == 0.0 and not bool(terminated)


@pytest.mark.parametrize(
    "position, heading", [((6, 0), 1), ((-6, 2), 3), ((3, 6), 0), ((0, -6), 2), ((6, -6), 1), ((-6, 6), 0)]
)
def test_borders_block_forward(mazes, position, heading):
    env, params = mazes["A"]
    state = start_with(env, params, 1.0).replace(
        position=jnp.array(position, jnp.int32), heading=jnp.int32(heading)
    )
    obs, new_state, reward, terminated, _ = jax.jit(env.step_env)(
        jax.random.PRNGKey(0), state, jnp.int32(F), params
    )
    np.testing.assert_array_equal(np.asarray(new_state.position), position)
    assert int(new_state.heading) == heading and int(new_state.time) == int(state.time) + 1
    assert float(reward) == 0.0 and not bool(terminated)
    np.testing.assert_allclose(np.asarray(obs[:2]), np.array(position) / 6)


def test_goal_ends_the_episode_through_gymnax_step(mazes):
    env, params = mazes["A"]
    state = start_with(env, params, -1.0).replace(
        position=jnp.array([-4, 5], jnp.int32), heading=jnp.int32(3)
    )
    obs, new_state, reward, terminated, truncated, info = env.step(
        jax.random.PRNGKey(0), state, jnp.int32(F), params
    )
    assert float(reward) == 1.0 and bool(terminated) and not bool(truncated)
    np.testing.assert_allclose(np.asarray(info["final_observation"][:2]), np.array(GOAL_1) / 6)
    np.testing.assert_array_equal(np.asarray(new_state.position), SCENARIOS["A"]["start"])  # auto-reset
    assert int(new_state.time) == 0 and float(obs[6]) == 0.0
