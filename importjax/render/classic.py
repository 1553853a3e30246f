"""Line drawings of the classic-control families: cart and pole, acrobot's two links, the pendulum."""

from __future__ import annotations

import math

import jax
import numpy as np
from PIL import Image

from envs_jax import acrobot, cartpole, pendulum
from importjax.render import canvas

WIDTH, HEIGHT = 320, 260
TRACK, CART, POLE, LINK, JOINT = (120, 120, 120), (40, 40, 60), (205, 150, 80), (40, 90, 160), (230, 190, 60)
PUSH, GOAL = (220, 50, 40), (0, 150, 60)


def _scene() -> tuple[Image.Image, object]:
    image = Image.new("RGB", (WIDTH, HEIGHT), "white")
    return image, canvas.drawing(image)


def _arrow(draw, start, end, colour) -> None:
    start, end = np.asarray(start, float), np.asarray(end, float)
    draw.line((*start, *end), colour, width=3)
    direction = end - start
    if np.hypot(*direction) < 1:
        return
    direction /= np.hypot(*direction)
    normal = np.array([-direction[1], direction[0]])
    draw.polygon([tuple(end + 6 * direction), tuple(end + 5 * normal), tuple(end - 5 * normal)], fill=colour)


def _torque_arc(draw, centre, radius, torque, limit) -> None:
    """An arc around `centre` whose length is |torque| / limit of 180° and whose end dot shows the sense
    (counter-clockwise for positive torque)."""
    extent = 180.0 * min(abs(float(torque)) / limit, 1.0)
    if extent < 1:
        return
    box = (centre[0] - radius, centre[1] - radius, centre[0] + radius, centre[1] + radius)
    # PIL measures angles clockwise from +x: a counter-clockwise torque runs from −90 to −90 − extent.
    start, end = (-90 - extent, -90) if torque > 0 else (-90, -90 + extent)
    draw.arc(box, start, end, PUSH, width=3)
    tip = math.radians(start if torque > 0 else end)
    dot = (centre[0] + radius * math.cos(tip), centre[1] + radius * math.sin(tip))
    draw.ellipse((dot[0] - 4, dot[1] - 4, dot[0] + 4, dot[1] + 4), fill=PUSH)


def cartpole_scene(state, dynamics: np.ndarray, action: int) -> Image.Image:
    """The cart on its track (±2.4 marked), the pole at its μ-set length, the push μ-set in size and sign."""
    image, draw = _scene()
    scale = WIDTH / (2 * cartpole.X_THRESHOLD * 1.15)
    ground = HEIGHT - 50
    draw.line((0, ground, WIDTH, ground), TRACK, width=2)
    for edge in (-cartpole.X_THRESHOLD, cartpole.X_THRESHOLD):
        x = WIDTH / 2 + edge * scale
        draw.line((x, ground - 10, x, ground + 10), TRACK, width=2)
    physics = {k: float(v) for k, v in cartpole.physics(dynamics).items()}
    x = WIDTH / 2 + float(state.x) * scale
    draw.rectangle((x - 22, ground - 22, x + 22, ground - 2), fill=CART)
    pole = 2 * physics["length"] * scale  # `length` is the half-pole's
    theta = float(state.theta)
    top = (x + pole * math.sin(theta), ground - 22 - pole * math.cos(theta))
    draw.line((x, ground - 22, *top), POLE, width=6)
    draw.ellipse((x - 3, ground - 25, x + 3, ground - 19), fill=JOINT)
    force = physics["force_mag"] * (1 if int(action) == 1 else -1)
    _arrow(draw, (x, ground + 25), (x + 4 * force, ground + 25), PUSH)
    text = f"g {physics['gravity']:.1f}  pole {2 * physics['length']:.2f} m  force {force:+.1f} N"
    draw.text((4, HEIGHT - 16), text, canvas.INK, canvas.font())
    return image


def acrobot_scene(state, task: np.ndarray, action: int, task_scale: float) -> Image.Image:
    """The two links (unit lengths, as the goal test counts them), the goal line one link above the pivot,
    and the torque on the second joint (μ may invert it)."""
    image, draw = _scene()
    scale, pivot = 50.0, np.array([WIDTH / 2, 120.0])  # the links reach 20..220, above the text
    goal = pivot[1] - scale
    draw.line((0, goal, WIDTH, goal), GOAL, width=1)
    angle_1, angle_2 = float(state.joint_angle_1), float(state.joint_angle_2)
    elbow = pivot + scale * np.array([math.sin(angle_1), math.cos(angle_1)])
    tip = elbow + scale * np.array([math.sin(angle_1 + angle_2), math.cos(angle_1 + angle_2)])
    draw.line((*pivot, *elbow), LINK, width=6)
    draw.line((*elbow, *tip), LINK, width=6)
    for joint in (pivot, elbow):
        draw.ellipse((*(joint - 4), *(joint + 4)), fill=JOINT)
    sign = float(acrobot.physics(task, task_scale)["torque_sign"])
    torque = (int(action) - 1) * sign
    _torque_arc(draw, elbow, 16, torque, 1.0)
    draw.text(
        (4, HEIGHT - 16),
        f"torque {torque:+.0f}{'  (inverted)' if sign < 0 else ''}",
        canvas.INK,
        canvas.font(),
    )
    return image


def pendulum_scene(state, task: np.ndarray, action: np.ndarray, task_scale: float) -> Image.Image:
    """The pendulum at its μ-set length (0 rad is upright) and the applied torque as an arc and a bar."""
    image, draw = _scene()
    physics = {k: float(v) for k, v in pendulum.physics(task, task_scale).items()}
    scale, pivot = 60.0, np.array([WIDTH / 2, HEIGHT / 2 - 10])
    angle = float(state.angle)
    end = pivot + scale * physics["l"] * np.array([math.sin(angle), -math.cos(angle)])
    draw.line((*pivot, *end), LINK, width=7)
    draw.ellipse((*(pivot - 4), *(pivot + 4)), fill=JOINT)
    torque = (
        float(np.clip(np.ravel(action)[0], -pendulum.MAX_TORQUE, pendulum.MAX_TORQUE))
        * physics["torque_sign"]
    )
    _torque_arc(draw, pivot, 22, torque, pendulum.MAX_TORQUE)
    bar = HEIGHT - 30
    draw.line((WIDTH / 2 - 80, bar, WIDTH / 2 + 80, bar), canvas.OVER, width=1)
    ends = sorted((WIDTH / 2, WIDTH / 2 + 40 * torque))
    draw.rectangle((ends[0], bar - 4, ends[1], bar + 4), fill=PUSH)
    text = f"torque {torque:+.2f}  m {physics['m']:.2f}  l {physics['l']:.2f}  g {physics['g']:.1f}"
    draw.text((4, HEIGHT - 16), text, canvas.INK, canvas.font())
    return image


def observation_scene(obs: np.ndarray) -> Image.Image:
    """Any family's frame: its observation's values as bars around zero (a family without a drawing)."""
    image, draw = _scene()
    values = np.ravel(obs)[:48]
    scale = max(float(np.max(np.abs(values), initial=0.0)), 1e-6)
    width = (WIDTH - 20) / max(len(values), 1)
    middle = HEIGHT // 2
    draw.line([(10, middle), (WIDTH - 10, middle)], fill="grey")
    for i, value in enumerate(values):
        top = middle - (HEIGHT // 2 - 20) * float(value) / scale
        left = 10 + i * width
        draw.rectangle(
            [left + 1, min(top, middle), left + width - 1, max(top, middle)],
            fill=canvas.diverging(value / scale),
        )
    draw.text(
        (10, HEIGHT - 16),
        f"observation ({np.size(obs)} values, |max| {scale:.3g})",
        fill="black",
        font=canvas.font(),
    )
    return image


def frames(
    env, env_params, episodes, episode: int, steps: list[canvas.Step], family: str
) -> list[Image.Image]:
    """One episode's frames of cartpole, cartpole-task, acrobot or pendulum; of any other family, its
    observations (`observation_scene`)."""
    states = jax.tree.map(np.asarray, episodes.episode(episode).states)
    out = []
    for t, step in enumerate(steps):
        state = jax.tree.map(lambda leaf, t=t: leaf[t], states)
        if family.startswith("cartpole"):
            scene = cartpole_scene(state, np.asarray(env.dynamics(state)), step.action)
        elif family == "acrobot":
            scene = acrobot_scene(state, step.task, step.action, float(env_params.task_scale))
        elif family == "pendulum":
            scene = pendulum_scene(state, step.task, step.action, float(env_params.task_scale))
        else:
            scene = observation_scene(np.asarray(episodes.observations[episode, t]))
        out.append(canvas.compose(step, scene))
    return out
