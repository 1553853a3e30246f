"""`render_episodes`: a trained policy's episodes drawn to a file (GIF, PNG strip or brax's HTML viewer)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import jax
import numpy as np

import envs_jax
from importjax.errors import RenderError
from importjax.io.files import write_atomic
from importjax.render import bandit, canvas, cheetah, classic, maze
from importjax.render.episodes import Episodes, TrainedPolicy, collect

# The file each family's episodes go to; every other family is drawn frame by frame into a GIF.
SUFFIXES = {"bandit": ".png", "halfcheetah-vel": ".html", "halfcheetah-dir": ".html"}
# Milliseconds per GIF frame: the mazes step by cells, the others near their physics' time step.
FRAME_MS = {"maze2d": 200, "maze3d": 200, "cartpole": 40, "cartpole-task": 40, "acrobot": 100, "pendulum": 50}


def output_suffix(family: str) -> str:
    """The suffix of the file `render_episodes` writes for `family`."""
    return SUFFIXES.get(family, ".gif")


def family_of(env: Any) -> str:
    """The family name of `env` (as `envs_jax.make` spells it)."""
    for name, cls in envs_jax.FAMILIES.items():
        if type(env) is cls:
            return name
    raise RenderError(f"env: a {type(env).__name__} is no family; allowed: {', '.join(envs_jax.FAMILIES)}")


def render_episodes(
    env: Any,
    env_params: Any,
    policy: TrainedPolicy,
    key: jax.Array,
    episodes: int,
    path: str | Path,
    family: str | None = None,
) -> Path:
    """Play `episodes` episodes of `env_params.max_steps_in_episode` steps with `policy` and draw them,
    one after another, to `path` (its suffix added where it has none); returns the file written.

    GIF (mazes, cartpoles, acrobot, pendulum): one frame per step, T per episode, each headed by the step,
    μ_t, the action and its reward, orange where μ_t differs from μ_{t-1}. PNG (bandit): the adaptation
    strip. HTML (halfcheetah-vel, -dir): brax's viewer and a table of the steps.
    """
    family, path = _checked(env, path, family)
    if not isinstance(episodes, int | np.integer) or isinstance(episodes, bool) or episodes < 1:
        raise RenderError(f"episodes: got {episodes!r}, allowed: an integer >= 1")
    played = collect(env, env_params, policy, key, episodes, int(env_params.max_steps_in_episode))
    return write_episodes(env, env_params, played, path, family)


def write_episodes(
    env: Any, env_params: Any, played: Episodes, path: str | Path, family: str | None = None
) -> Path:
    """Draw episodes already played (`importjax.render.episodes.collect`) as `render_episodes` does.

    The file is replaced atomically: an existing one stays whole until the new one is complete.
    """
    family, path = _checked(env, path, family)
    if family == "bandit":
        buffer = io.BytesIO()
        bandit.strip(played).save(buffer, format="PNG")
        write_atomic(path, buffer.getvalue())
    elif path.suffix == ".html":
        write_atomic(path, cheetah.page(env, played, family))
    else:
        write_atomic(path, gif(frames(env, env_params, played, family), FRAME_MS.get(family, 100)))
    return path


def _checked(env: Any, path: str | Path, family: str | None) -> tuple[str, Path]:
    """The family and the file to write, or a one-line refusal."""
    family = family or family_of(env)
    if family not in envs_jax.FAMILIES:
        raise RenderError(f"family: got {family!r}, allowed: {', '.join(envs_jax.FAMILIES)}")
    path, suffix = Path(path), output_suffix(family)
    if path.suffix == "":
        path = path.with_name(path.name + suffix)
    elif path.suffix != suffix:
        raise RenderError(f"path: {str(path)!r} for {family}; allowed: a {suffix} file (or no suffix)")
    if not path.parent.is_dir():
        raise RenderError(f"path: {str(path.parent)!r} is not a directory; allowed: an existing one")
    return family, path


def steps_of(played: Episodes, episode: int) -> list[canvas.Step]:
    """What the header of each of `episode`'s frames says."""
    tasks, actions = np.asarray(played.tasks[episode]), np.asarray(played.actions[episode])
    rewards, alive = np.asarray(played.rewards[episode]), np.asarray(played.alive[episode])
    changed = played.task_changed[episode]
    count, steps = np.asarray(played.rewards).shape
    return [
        canvas.Step(
            episode,
            count,
            t,
            steps,
            tasks[t],
            actions[t],
            float(rewards[t]),
            bool(alive[t]),
            bool(changed[t]),
        )
        for t in range(steps)
    ]


def frames(env: Any, env_params: Any, played: Episodes, family: str) -> list:
    """Every frame of the episodes, episode after episode."""
    out = []
    for n in range(np.asarray(played.rewards).shape[0]):
        steps = steps_of(played, n)
        if family.startswith("maze"):
            out += maze.frames(env, played, n, steps)
        else:
            out += classic.frames(env, env_params, played, n, steps, family)
    return out


def gif(images: list, frame_ms: int) -> bytes:
    """The frames as a looping GIF, each with its own exact palette where it has ≤ 256 colours."""
    paletted = [canvas.paletted(image) for image in images]
    buffer = io.BytesIO()
    paletted[0].save(
        buffer, format="GIF", save_all=True, append_images=paletted[1:], duration=frame_ms, loop=0
    )
    return buffer.getvalue()
