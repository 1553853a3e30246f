"""The two-goal maze seen in first person (the paper's Maze3d), rendered by ray casting in pure JAX.

World, dynamics, rewards, scenarios and task are maze2d's (`MazeWorld`); only the observation differs:
an (height, width, 4) image whose first three channels are the RGB view of the room's walls, the blue
box on G1, the red box on G2 and the grey box on the sign cell, and whose fourth channel is the sign
value (μ while the agent stands on the sign cell, else 0) in every pixel.

The camera stands at the centre of the agent's cell, looking along its heading. Every column casts one
horizontal ray; its hits with the room's walls and the three boxes are found analytically (slab tests),
and every pixel shows the nearest surface its 3-D ray meets, or the floor or ceiling. Nothing loops over
pixels, so thousands of frames render side by side under `vmap`.
"""

from __future__ import annotations

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments import spaces

from envs_jax.core import ObservationTable
from envs_jax.domains import integer, real
from envs_jax.maze2d import GOAL_1, GOAL_2, HALF_WIDTH, HEADING_STEPS, MazeState, MazeWorld

SIDE = 2 * HALF_WIDTH + 1  # cells per row
PLAIN_FRAMES = SIDE * SIDE * 4  # (cell, heading) with the sign channel at 0

ROOM_HALF_SIZE = HALF_WIDTH + 0.5  # walls enclose the 13 × 13 cells
WALL_HEIGHT = 1.0
BOX_HALF_SIZE = 0.4
BOX_HEIGHT = 0.8
EYE_HEIGHT = 0.45
# RGB in [0, 1]: wall, G1 box, G2 box, sign box; then floor and ceiling.
SURFACE_COLOURS = jnp.array(
    [[0.80, 0.72, 0.55], [0.10, 0.25, 0.95], [0.95, 0.12, 0.10], [0.50, 0.50, 0.50]], jnp.float32
)
FLOOR_COLOUR = jnp.array([0.30, 0.27, 0.25], jnp.float32)
CEILING_COLOUR = jnp.array([0.92, 0.92, 0.95], jnp.float32)
FAR = 1e9  # "no hit"


def _positive_inverse(direction: jax.Array) -> jax.Array:
    """1 / direction, with exact zeros nudged: the ray origin never lies on a slab boundary."""
    return 1.0 / jnp.where(direction == 0, 1e-9, direction)


def render(
    position: jax.Array,
    heading: jax.Array,
    box_centres: jax.Array,
    width: int,
    height: int,
    field_of_view: float,
) -> jax.Array:
    """RGB view (height, width, 3) from `position` (cell coordinates) facing `heading` (0..3, N E S W)."""
    forward = HEADING_STEPS[heading].astype(jnp.float32)
    right = jnp.stack([forward[1], -forward[0]])
    half_tangent = math.tan(field_of_view / 2)
    column_tangents = half_tangent * ((jnp.arange(width) + 0.5) / width * 2 - 1)
    # Horizontal ray of each column, with unit forward component: a hit at parameter s is at depth s.
    directions = forward[None, :] + column_tangents[:, None] * right[None, :]  # (W, 2)
    origin = position.astype(jnp.float32)
    inverse = _positive_inverse(directions)

    # Walls: where the ray leaves the room's square; the face axis (x or y) shades the wall.
    walls = jnp.where(directions >= 0, ROOM_HALF_SIZE, -ROOM_HALF_SIZE)  # the wall each ray heads for
    exits = (walls - origin[None, :]) * inverse  # (W, 2)
    wall_depth = exits.min(-1)
    wall_shade = jnp.where(exits[:, 0] < exits[:, 1], 0.8, 1.0)

    # Boxes: slab test per box; a box containing the camera (the agent's own cell) is not seen.
    near = (box_centres[None, :, :] - BOX_HALF_SIZE - origin) * inverse[:, None, :]  # (W, boxes, 2)
    far = (box_centres[None, :, :] + BOX_HALF_SIZE - origin) * inverse[:, None, :]
    entry = jnp.minimum(near, far).max(-1)
    leave = jnp.maximum(near, far).min(-1)
    box_depth = jnp.where((entry <= leave) & (entry > 0), entry, FAR)  # (W, boxes)

    depths = jnp.concatenate([wall_depth[:, None], box_depth], 1)  # (W, surfaces)
    tops = jnp.array([WALL_HEIGHT, BOX_HEIGHT, BOX_HEIGHT, BOX_HEIGHT], jnp.float32)
    # Vertical tangent of each row (top to bottom), for square pixels.
    row_tangents = half_tangent * height / width * (1 - (jnp.arange(height) + 0.5) / height * 2)
    hit_heights = EYE_HEIGHT + row_tangents[:, None, None] * depths[None, :, :]  # (H, W, surfaces)
    covered = (hit_heights >= 0) & (hit_heights <= tops) & (depths[None] < FAR)
    visible_depth = jnp.where(covered, depths[None], FAR)
    nearest = visible_depth.argmin(-1)  # (H, W)
    seen = visible_depth.min(-1) < FAR

    shade = jnp.where(nearest == 0, wall_shade[None, :], 1.0) / (1 + 0.04 * visible_depth.min(-1))
    surface = SURFACE_COLOURS[nearest] * jnp.where(seen, shade, 1.0)[..., None]
    background = jnp.where((row_tangents < 0)[:, None, None], FLOOR_COLOUR, CEILING_COLOUR)
    return jnp.where(seen[..., None], surface, background)


class Maze3d(MazeWorld):
    """Observation (height, width, 4): the first-person RGB view and the sign channel.

    A frame is a function of the cell, the heading and the sign value alone: `observation_table` lists
    the 13 · 13 · 4 frames with the sign channel at 0 and the sign cell's 4 · 2 frames showing μ = ±1,
    so an evaluation can encode those once instead of every frame of every episode.
    """

    gymnax_id = "Maze3d-importjax"
    option_domains = {
        **MazeWorld.option_domains,
        "width": integer(4, 2048),  # pixels
        "height": integer(4, 2048),
        "field_of_view_degrees": real(0.0, 180.0, low_open=True, high_open=True),
    }

    def __init__(
        self,
        scenario: str = "A",
        width: int = 32,
        height: int = 24,
        field_of_view_degrees: float = 90.0,
        **param_options,
    ):
        width, height = self.checked_option("width", width), self.checked_option("height", height)
        fov = self.checked_option("field_of_view_degrees", field_of_view_degrees)
        super().__init__(scenario, **param_options)
        self.width, self.height = width, height
        self.field_of_view = math.radians(fov)
        self.box_centres = jnp.array([GOAL_1, GOAL_2, tuple(self.sign.tolist())], jnp.float32)
        self._options = {
            "scenario": scenario,
            "width": width,
            "height": height,
            "field_of_view_degrees": fov,
            **param_options,
        }

    def render(self, state: MazeState) -> jax.Array:
        """The RGB view (height, width, 3) of `state`, in [0, 1]."""
        return render(
            state.position, state.heading, self.box_centres, self.width, self.height, self.field_of_view
        )

    def get_obs(self, state, params=None, key=None):
        sign = jnp.broadcast_to(self.sign_value(state), (self.height, self.width, 1))
        return jnp.concatenate([self.render(state), sign], -1).astype(jnp.float32)

    def observation_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (self.height, self.width, 4), jnp.float32)

    def frame_index(self, state: MazeState) -> jax.Array:
        """The row of `observation_table().observations` that is the observation at `state`."""
        x, y = state.position[0] + HALF_WIDTH, state.position[1] + HALF_WIDTH
        plain = (x * SIDE + y) * 4 + state.heading
        on_sign = PLAIN_FRAMES + state.heading * 2 + (state.task[0] > 0)
        return jnp.where(jnp.all(state.position == self.sign), on_sign, plain).astype(jnp.int32)

    def observation_table(self) -> ObservationTable:
        """The (684, height, width, 4) frames in `frame_index` order, and the twin that emits indices."""
        cells = jnp.arange(SIDE) - HALF_WIDTH
        x, y, heading = (a.ravel() for a in jnp.meshgrid(cells, cells, jnp.arange(4), indexing="ij"))
        sign_heading = jnp.repeat(jnp.arange(4), 2)
        sign_task = jnp.tile(jnp.array([-1.0, 1.0]), 4)
        position = jnp.concatenate([jnp.stack([x, y], -1), jnp.broadcast_to(self.sign, (8, 2))])
        sign_value = jnp.concatenate([jnp.zeros(PLAIN_FRAMES), sign_task])
        views = jax.vmap(render, (0, 0, None, None, None, None))(
            position,
            jnp.concatenate([heading, sign_heading]),
            self.box_centres,
            self.width,
            self.height,
            self.field_of_view,
        )
        sign = jnp.broadcast_to(sign_value[:, None, None, None], (*views.shape[:-1], 1))
        frames = jnp.concatenate([views, sign], -1).astype(jnp.float32)
        with jax.ensure_compile_time_eval():  # the twin's constants stay concrete if this is traced
            twin = IndexedMaze3d(**self._options)
        return ObservationTable(twin, frames)


class IndexedMaze3d(Maze3d):
    """Maze3d observed as `frame_index`: the row of its observation table (see `Maze3d`)."""

    def get_obs(self, state, params=None, key=None):
        return self.frame_index(state)

    def observation_space(self, params=None):
        return spaces.Discrete(PLAIN_FRAMES + 8)


def save_frame(path: str | Path, frame: jax.Array, scale: int = 8) -> Path:
    """Write the RGB channels of a Maze3d observation (height, width, ≥ 3) as a PNG, upscaled `scale`×."""
    import matplotlib.image

    rgb = np.clip(np.asarray(frame)[..., :3], 0, 1)
    rgb = rgb.repeat(scale, 0).repeat(scale, 1)
    path = Path(path)
    matplotlib.image.imsave(path, rgb)
    return path
