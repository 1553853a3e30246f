"""Maze frames: the top view (walls, agent, goals, sign, coloured by μ) and Maze3d's own view beside it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from envs_jax.maze2d import GOAL_1, GOAL_2, HALF_WIDTH
from importjax.render import canvas

CELL = 18  # pixels per maze cell in the top view
MARGIN = 8
SIDE = (2 * HALF_WIDTH + 1) * CELL
FIRST_PERSON_SCALE = 8  # Maze3d's observation pixels, each shown as 8 × 8
# As Maze3d colours its boxes: G1 blue, G2 red; the goal μ makes active is drawn full, the other pale.
GOAL_COLOURS = {GOAL_1: ((30, 65, 240), (190, 200, 245)), GOAL_2: ((240, 30, 25), (245, 195, 190))}
GRID, WALL, SIGN, TRAIL, AGENT = (225, 225, 225), (60, 50, 40), (128, 128, 128), (150, 210, 150), (0, 110, 40)
# The heading's (dx, dy) in cell coordinates, north first (y grows northward, up the picture).
HEADINGS = ((0, 1), (1, 0), (0, -1), (-1, 0))


@dataclass(frozen=True)
class Layout:
    """Where a maze frame puts its parts, in frame pixels (x right, y down)."""

    top_view: tuple[int, int]  # the top view's top-left corner
    first_person: tuple[int, int, int, int] | None  # Maze3d's view: left, top, right, bottom

    def cell_centre(self, position) -> tuple[int, int]:
        """The pixel at the centre of the cell at `position` (cell coordinates −6..6)."""
        x, y = (int(c) for c in position)
        left, top = self.top_view
        return left + (x + HALF_WIDTH) * CELL + CELL // 2, top + (HALF_WIDTH - y) * CELL + CELL // 2


def layout(env) -> Layout:
    """The layout of `env`'s frames (Maze2d: the top view alone; Maze3d: its view, then the top view)."""
    top = canvas.HEADER_HEIGHT + MARGIN
    view_width = env.width * FIRST_PERSON_SCALE + MARGIN if hasattr(env, "width") else 0
    scene_width = view_width + SIDE + 2 * MARGIN
    left = (max(canvas.MIN_WIDTH, scene_width) - scene_width) // 2 + MARGIN  # as `canvas.compose` centres
    if not view_width:
        return Layout((left, top), None)
    right, bottom = left + env.width * FIRST_PERSON_SCALE, top + env.height * FIRST_PERSON_SCALE
    return Layout((right + MARGIN, top), (left, top, right, bottom))


def _cell_box(x: int, y: int, inset: int = 0) -> tuple[int, int, int, int]:
    left, top = MARGIN + (x + HALF_WIDTH) * CELL, MARGIN + (HALF_WIDTH - y) * CELL
    return left + inset, top + inset, left + CELL - 1 - inset, top + CELL - 1 - inset


def top_view(sign, position, heading, task, trail) -> Image.Image:
    """The maze from above: grid and walls, the two goals, the sign showing μ, the visited cells and the
    agent as a triangle pointing along its heading."""
    image = Image.new("RGB", (SIDE + 2 * MARGIN, SIDE + 2 * MARGIN), "white")
    draw = canvas.drawing(image)
    for i in range(2 * HALF_WIDTH + 2):
        draw.line((MARGIN + i * CELL, MARGIN, MARGIN + i * CELL, MARGIN + SIDE), GRID)
        draw.line((MARGIN, MARGIN + i * CELL, MARGIN + SIDE, MARGIN + i * CELL), GRID)
    draw.rectangle((MARGIN - 3, MARGIN - 3, MARGIN + SIDE + 2, MARGIN + SIDE + 2), outline=WALL, width=3)
    for cell in trail:
        draw.rectangle(_cell_box(*cell, inset=5), fill=TRAIL)
    active = GOAL_2 if task[0] > 0 else GOAL_1
    for goal, (full, pale) in GOAL_COLOURS.items():
        draw.rectangle(_cell_box(*goal, inset=2), fill=full if goal == active else pale)
    draw.rectangle(_cell_box(*sign, inset=2), fill=SIGN)
    draw.rectangle(_cell_box(*sign, inset=6), fill=GOAL_COLOURS[active][0])  # the sign shows μ
    left, top, right, bottom = _cell_box(*position, inset=3)
    centre, half = np.array([(left + right) / 2, (top + bottom) / 2]), (right - left) / 2
    dx, dy = HEADINGS[int(heading)]
    forward, side = np.array([dx, -dy]), np.array([dy, dx])  # picture coordinates: y grows downward
    tip, back = centre + half * forward, centre - half * forward
    corners = [tuple(tip), tuple(back + half * side), tuple(back - half * side)]
    draw.polygon(corners, fill=AGENT)
    return image


def frames(env, episodes, episode: int, steps: list[canvas.Step]) -> list[Image.Image]:
    """One episode's frames: Maze2d's top view, or Maze3d's observation (8× per pixel) beside it."""
    states = episodes.episode(episode).states
    positions, headings = np.asarray(states.position), np.asarray(states.heading)
    observations = np.asarray(episodes.observations[episode])
    sign = tuple(int(c) for c in np.asarray(env.sign))
    out = []
    for t, step in enumerate(steps):
        trail = {tuple(int(c) for c in p) for p in positions[:t]}
        view = top_view(sign, positions[t], headings[t], step.task, trail)
        if hasattr(env, "width"):
            first_person = Image.fromarray(canvas.pixels(observations[t], FIRST_PERSON_SCALE))
            height = max(view.height, first_person.height + 2 * MARGIN + canvas.LINE)
            scene = Image.new("RGB", (first_person.width + view.width + MARGIN, height), "white")
            scene.paste(first_person, (MARGIN, MARGIN))
            scene.paste(view, (first_person.width + MARGIN, 0))
            sign_value = float(observations[t][0, 0, 3])
            text = f"sign channel {sign_value:+.0f}" if sign_value else "sign channel 0 (off the sign)"
            canvas.drawing(scene).text(
                (MARGIN, first_person.height + 2 * MARGIN), text, canvas.INK, canvas.font()
            )
            view = scene
        rewarding = "G2 (red)" if step.task[0] > 0 else "G1 (blue)"
        out.append(canvas.compose(step, view, f"{step.task[0]:+.0f}: {rewarding} rewards"))
    return out
