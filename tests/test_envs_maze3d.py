"""Maze3d: the first-person frames (determinism, turning, goal colours, sign channel) and dynamics that
are exactly maze2d's."""

from __future__ import annotations

import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.maze2d import MazeState

F, L, R = 0, 1, 2  # forward, turn left, turn right
NORTH, EAST, SOUTH, WEST = range(4)


@pytest.fixture(scope="module")
def maze3d():
    return envs_jax.make("maze3d", scenario="A")


def state_at(position, heading, mu=1.0):
    return MazeState(
        position=jnp.array(position, jnp.int32),
        heading=jnp.int32(heading),
        task=jnp.array([mu], jnp.float32),
        time=0,
    )


def centre_colour(frame):
    """Mean RGB of the 2 × 2 pixels at the centre of the view (at eye height, straight ahead)."""
    height, width = frame.shape[:2]
    rows, columns = slice(height // 2 - 1, height // 2 + 1), slice(width // 2 - 1, width // 2 + 1)
    return np.asarray(frame[rows, columns, :3]).mean((0, 1))


def test_frame_shape_range_and_determinism(maze3d):
    env, params = maze3d
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    assert obs.shape == (24, 32, 4) and obs.dtype == jnp.float32
    assert env.observation_space(params).contains(obs)
    again = jax.jit(env.get_obs)(state, params)
    np.testing.assert_array_equal(obs, again)
    assert float(obs[..., :3].min()) >= 0 and float(obs[..., :3].max()) <= 1


def test_turning_changes_the_frame(maze3d):
    env, params = maze3d
    frames = [np.asarray(env.get_obs(state_at((0, -5), h), params)) for h in range(4)]
    for a in range(4):
        for b in range(a + 1, 4):
            assert np.abs(frames[a] - frames[b]).max() > 0.1


@pytest.mark.parametrize(
    "position, heading, colour",
    [((-5, 3), NORTH, 2), ((5, 3), NORTH, 0), ((2, 5), EAST, 0), ((-2, 5), WEST, 2)],
)
def test_facing_a_goal_box_shows_its_colour_in_the_centre(maze3d, position, heading, colour):
    # G1 = (-5, 5) is the blue box, G2 = (5, 5) the red one.
    env, params = maze3d
    rgb = centre_colour(env.get_obs(state_at(position, heading), params))
    assert np.argmax(rgb) == colour and rgb[colour] > 2 * np.delete(rgb, colour).max()


def test_the_view_is_not_mirrored(maze3d):
    # From the start (0, -5) facing north, G1 = (-5, 5) (blue) lies to the left, G2 = (5, 5) (red) to the
    # right: tangents -0.5 and +0.5 of the 90° field of view, columns 8 and 24 of 32.
    env, params = maze3d
    frame = np.asarray(env.get_obs(state_at((0, -5), NORTH), params))[..., :3]
    blue = frame[..., 2] > 2 * np.maximum(frame[..., 0], frame[..., 1]) + 0.05
    red = frame[..., 0] > 2 * np.maximum(frame[..., 1], frame[..., 2]) + 0.05
    blue_columns, red_columns = np.nonzero(blue)[1], np.nonzero(red)[1]
    assert blue_columns.size and red_columns.size
    assert abs(blue_columns.mean() - 8) <= 1.5 and abs(red_columns.mean() - 24) <= 1.5


def test_facing_the_sign_shows_grey_and_facing_a_wall_shows_no_box(maze3d):
    env, params = maze3d  # scenario A: sign at (0, 0)
    grey = centre_colour(env.get_obs(state_at((0, -3), NORTH), params))
    assert np.ptp(grey) < 0.02 and 0.2 < grey.mean() < 0.6
    wall = np.asarray(env.get_obs(state_at((0, -3), SOUTH), params))[..., :3]
    # Looking south from (0, -3) sees only the wall, floor and ceiling: no blue or red anywhere.
    assert (wall[..., 2] - wall[..., 0]).max() < 0.05 and (wall[..., 0] - wall[..., 2]).max() < 0.3


@pytest.mark.parametrize("scenario", ["A", "B"])
@pytest.mark.parametrize("mu", [-1.0, 1.0])
def test_fourth_channel_is_mu_exactly_on_the_sign_cell(scenario, mu):
    env, params = envs_jax.make("maze3d", scenario=scenario)
    sign = tuple(env.sign.tolist())
    for position in [sign, (sign[0] + 1, sign[1]), (sign[0], sign[1] + 1), (3, 3)]:
        obs = env.get_obs(state_at(position, NORTH, mu), params)
        expected = mu if position == sign else 0.0
        np.testing.assert_array_equal(obs[..., 3], np.full(obs.shape[:2], expected, np.float32))


@pytest.mark.parametrize("scenario", ["A", "B"])
def test_dynamics_rewards_and_tasks_equal_maze2d_for_the_same_actions_and_keys(scenario):
    options = {"scenario": scenario, "rho": 0.2}
    env2d, params2d = envs_jax.make("maze2d", **options)
    env3d, params3d = envs_jax.make("maze3d", **options)

    def run(env, params):
        def step(state, inputs):
            key, action = inputs
            obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)
            return state, (state, reward, terminated, truncated)

        _, state = env.reset(jax.random.PRNGKey(0), params)
        keys = jax.random.split(jax.random.PRNGKey(1), 400)
        actions = jax.random.choice(jax.random.PRNGKey(2), 3, (400,), p=jnp.array([0.6, 0.2, 0.2]))
        return jax.jit(lambda: jax.lax.scan(step, state, (keys, actions))[1])()

    trace2d, trace3d = run(env2d, params2d), run(env3d, params3d)
    for a, b in zip(jax.tree.leaves(trace2d), jax.tree.leaves(trace3d), strict=True):
        np.testing.assert_array_equal(a, b)
    states, rewards, terminated, _ = trace3d
    assert np.any(rewards != 0) and np.any(terminated)  # the run reached goals, not only walls


def test_frames_vmap_over_many_envs_and_the_registry_builds_it():
    env, params = gymnax.make("Maze3d-importjax")
    obs, _ = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.PRNGKey(0), 64), params)
    assert obs.shape == (64, 24, 32, 4)
    big, _ = envs_jax.make("maze3d", width=600, height=400)
    assert big.observation_space(None).shape == (400, 600, 4)


@pytest.mark.parametrize(
    "options, field",
    [({"width": 2}, "width"), ({"height": 1.5}, "height"), ({"field_of_view_degrees": 190}, "field_of_view")],
)
def test_bad_resolution_is_a_one_line_error(options, field):
    with pytest.raises(envs_jax.TaskOptionError, match=field):
        envs_jax.make("maze3d", **options)


def test_save_frame_writes_a_png(tmp_path, maze3d):
    import matplotlib.image

    env, params = maze3d
    obs, _ = env.reset(jax.random.PRNGKey(0), params)
    path = envs_jax.save_frame(tmp_path / "frame.png", obs, scale=2)
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (48, 64)


@pytest.mark.parametrize("scenario", ["A", "B"])
def test_the_observation_table_holds_the_frame_of_every_state(scenario):
    """Every (cell, heading, μ): the indexed twin's observation is the table row equal to the frame."""
    env, params = envs_jax.make("maze3d", scenario=scenario, width=12, height=8)
    table = env.observation_table()
    cells = jnp.arange(-6, 7)
    x, y, heading, mu = (a.ravel() for a in jnp.meshgrid(cells, cells, jnp.arange(4), jnp.array([-1.0, 1.0])))
    states = MazeState(
        position=jnp.stack([x, y], -1).astype(jnp.int32),
        heading=heading.astype(jnp.int32),
        task=mu[:, None],
        time=jnp.zeros_like(x),
    )
    rows = jax.vmap(table.indexed_env.get_obs)(states)
    frames = jax.vmap(env.get_obs)(states)
    assert table.observations.shape == (684, 8, 12, 4)
    np.testing.assert_array_equal(table.observations[rows], frames)
    assert len(np.unique(np.asarray(rows))) == 676 + 4  # the sign cell's 4 plain rows go unused
    obs, state = table.indexed_env.reset_env(jax.random.PRNGKey(0), params)
    assert obs.shape == () and table.indexed_env.observation_space().contains(obs)
