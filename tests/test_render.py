"""render_episodes on every family: the file, its frames, what they show (first views, task changes, ends)."""

import base64
import json
import re
import zlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

import envs_jax
from importjax.errors import RenderError
from importjax.io.render import family_of, output_suffix, render_episodes, write_episodes
from importjax.render import bandit, canvas, maze
from importjax.render.episodes import collect

STEPS, EPISODES = 6, 2
KEY = jax.random.PRNGKey(3)


class RandomPolicy:
    """Uniform actions from the env's action space; the carry counts the steps (as a memory would)."""

    def __init__(self, env, params):
        self.space = env.action_space(params)

    def initial_carry(self):
        return jnp.zeros((), jnp.int32)

    def first_action(self):
        return jnp.zeros_like(self.space.sample(jax.random.PRNGKey(0)))

    def act(self, key, carry, obs, prev_action, prev_reward):
        return self.space.sample(key), carry + 1


class ToGoal2:
    """Maze scenario A: forward to (0, 5), turn east, forward to G2 = (5, 5): the episode ends at step 16."""

    def initial_carry(self):
        return jnp.zeros((), jnp.int32)

    def first_action(self):
        return jnp.zeros((), jnp.int32)

    def act(self, key, carry, obs, prev_action, prev_reward):
        action = jnp.where(carry == 10, envs_jax.maze2d.TURN_RIGHT, envs_jax.maze2d.FORWARD)
        return action.astype(jnp.int32), carry + 1


def frames_of(path):
    image = Image.open(path)
    for index in range(image.n_frames):
        image.seek(index)
        yield np.asarray(image.convert("RGB"))


def play(family, tmp_path, policy=None, steps=STEPS, episodes=EPISODES, **options):
    """The episodes played, and the file `write_episodes` draws them to."""
    env, params = envs_jax.make(family, max_steps_in_episode=steps, **options)
    played = collect(env, params, policy or RandomPolicy(env, params), KEY, episodes, steps)
    return env, played, write_episodes(env, params, played, tmp_path / "rollout")


@pytest.mark.parametrize("family", ["cartpole", "cartpole-task", "acrobot", "pendulum"])
def test_gif_has_a_frame_per_step_of_every_episode(family, tmp_path):
    env, params = envs_jax.make(family, max_steps_in_episode=STEPS, rho=0.5)
    path = render_episodes(env, params, RandomPolicy(env, params), KEY, EPISODES, tmp_path / "rollout")
    assert path == tmp_path / "rollout.gif"
    with Image.open(path) as image:
        assert image.n_frames == STEPS * EPISODES
        assert image.info["duration"] > 0


def test_maze3d_shows_its_observation_exactly_beside_the_top_view(tmp_path):
    env, played, path = play("maze3d", tmp_path, rho=0.5)
    frames = list(frames_of(path))
    assert len(frames) == STEPS * EPISODES
    left, top, right, bottom = maze.layout(env).first_person
    first_observation, _ = env.reset_env(jax.random.PRNGKey(0), env.default_params)  # the start's, any task
    scale = maze.FIRST_PERSON_SCALE
    expected = np.asarray(first_observation[..., :3]).repeat(scale, 0).repeat(scale, 1)
    for frame in (frames[0], frames[STEPS]):  # each episode's first
        assert np.array_equal(frame[top:bottom, left:right], np.round(expected * 255).astype(np.uint8))
    for t in range(STEPS):  # every frame's view is its step's observation
        view = canvas.pixels(played.observations[0, t], scale)
        assert np.array_equal(frames[t][top:bottom, left:right], view)
    x, y = maze.layout(env).cell_centre(played.states.position[0, 0])
    assert tuple(frames[0][y, x]) == maze.AGENT


def test_maze_flashes_the_header_where_the_task_changes(tmp_path):
    _, played, path = play("maze2d", tmp_path, steps=12, rho=1.0)
    changed = played.task_changed.ravel()
    assert 0 < changed.sum() < changed.size
    flashes = [tuple(frame[1, 1]) == canvas.CHANGED for frame in frames_of(path)]
    assert len(flashes) == 12 * EPISODES
    assert flashes == changed.tolist()


def test_maze_draws_the_agent_and_holds_the_end_of_an_episode(tmp_path):
    env, played, path = play("maze2d", tmp_path, policy=ToGoal2(), steps=20, episodes=1)
    frames = list(frames_of(path))
    assert len(frames) == 20
    ended = 16  # the frame of s_16: the agent on G2, the episode over
    assert played.alive[0].tolist() == [True] * ended + [False] * (20 - ended)
    assert float(played.rewards[0].sum()) == float(played.tasks[0, 0, 0])  # +1 at G2 under μ = +1, else −1
    layout = maze.layout(env)
    for t, frame in enumerate(frames):
        x, y = layout.cell_centre(played.states.position[0, t])
        assert tuple(frame[y, x]) == maze.AGENT
        assert (tuple(frame[1, 1]) == canvas.OVER) == (t >= ended)
    assert tuple(played.states.position[0, -1].tolist()) == envs_jax.maze2d.GOAL_2


def test_bandit_strip_shows_each_pull_reward_and_mean(tmp_path):
    _, played, path = play("bandit", tmp_path, steps=10, num_arms=3, rho=0.5)
    assert path.suffix == ".png"
    layout = bandit.StripLayout(3, 10, EPISODES)
    pixels = np.asarray(Image.open(path).convert("RGB"))
    assert pixels.shape[1::-1] == layout.size
    for n in range(EPISODES):
        for t in range(10):
            chosen = int(played.actions[n, t])
            left, top, right, bottom = layout.cell(n, chosen, t)
            assert tuple(pixels[(top + bottom) // 2, (left + right) // 2]) == bandit.CHOSEN
            assert tuple(pixels[top, right]) == bandit.heat(played.tasks[n, t, chosen])
            left, top, right, bottom = layout.cell(n, 3, t)
            rewarded = bandit.REWARDED if played.rewards[n, t] > 0 else bandit.UNREWARDED
            assert tuple(pixels[top, right]) == rewarded
            changed = tuple(pixels[layout.cell(n, 0, t)[1], layout.cell(n, 0, t)[0]]) == bandit.CHANGE
            assert changed == played.task_changed[n, t]


def test_refusals_name_the_field(tmp_path):
    env, params = envs_jax.make("bandit", max_steps_in_episode=4)
    policy = RandomPolicy(env, params)
    (tmp_path / "kept.gif").write_bytes(b"old")
    with pytest.raises(RenderError, match=r"path: .*kept.gif.* for bandit; allowed: a \.png file"):
        render_episodes(env, params, policy, KEY, 1, tmp_path / "kept.gif")
    assert (tmp_path / "kept.gif").read_bytes() == b"old"
    with pytest.raises(RenderError, match="episodes: got 0, allowed: an integer >= 1"):
        render_episodes(env, params, policy, KEY, 0, tmp_path / "out")
    with pytest.raises(RenderError, match="is not a directory"):
        render_episodes(env, params, policy, KEY, 1, tmp_path / "missing" / "out")
    with pytest.raises(RenderError, match="family: got 'maze4d'"):
        render_episodes(env, params, policy, KEY, 1, tmp_path / "out", family="maze4d")


def test_family_and_suffix():
    assert family_of(envs_jax.make("cartpole-task")[0]) == "cartpole-task"
    assert family_of(envs_jax.make("cartpole")[0]) == "cartpole"
    assert [output_suffix(f) for f in ("maze3d", "bandit", "halfcheetah-dir")] == [".gif", ".png", ".html"]


@pytest.mark.slow
@pytest.mark.parametrize("family", ["halfcheetah-vel", "halfcheetah-dir"])
def test_halfcheetah_page_holds_every_state_and_step(family, tmp_path):
    _, played, path = play(family, tmp_path, steps=4, rho=0.5)
    text = path.read_text()
    assert path.suffix == ".html"
    system = json.loads(zlib.decompress(base64.b64decode(re.search(r'var system = "([^"]+)"', text)[1])))
    assert len(system["states"]["x"]) == 4 * EPISODES
    assert text.count("<tr") == 1 + 4 * EPISODES
    assert text.count("<tr class='changed'>") == int(played.task_changed.sum())
    velocity = np.asarray(played.states.brax_state.metrics["x_velocity"])
    assert np.all(velocity[:, 0] == 0) and np.all(velocity[:, 1:] != 0)  # each state's own metrics
