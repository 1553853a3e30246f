"""What every frame shares: its header (step, μ_t, reward, task changes), colours, text and palette."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image, ImageDraw, ImageFont

LINE = 14  # pixels per line of header text
SWATCH = 6  # height of the μ_t swatches under the header text
HEADER_HEIGHT = 3 * LINE + SWATCH + 8
MIN_WIDTH = 320
INK = (20, 20, 20)
HEADER = (245, 245, 245)
# The header of the step at which μ_t differs from μ_{t-1}: the task change shows as a flash.
CHANGED = (255, 176, 0)
OVER = (200, 200, 200)  # the header once the episode has ended
NEGATIVE, ZERO, POSITIVE = np.array([40, 90, 220]), np.array([255, 255, 255]), np.array([220, 50, 40])


@cache
def font(size: int = 11) -> ImageFont.FreeTypeFont:
    """matplotlib's DejaVu Sans Mono (it has μ), drawn without anti-aliasing: few colours per frame."""
    return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts/ttf/DejaVuSansMono.ttf"), size)


def drawing(image: Image.Image) -> ImageDraw.ImageDraw:
    draw = ImageDraw.Draw(image)
    draw.fontmode = "1"
    return draw


def diverging(value: float) -> tuple[int, int, int]:
    """Blue at −1, white at 0, red at +1 (clipped): the colour of one μ component."""
    value = float(np.clip(value, -1.0, 1.0))
    end = POSITIVE if value > 0 else NEGATIVE
    return tuple(int(c) for c in np.round(ZERO + abs(value) * (end - ZERO)))


def number(value: float) -> str:
    return f"{float(value):+.2f}"


def vector(values: np.ndarray, limit: int = 6) -> str:
    """A compact vector: at most `limit` components, two decimals each."""
    values = np.ravel(values)
    text = " ".join(number(v) for v in values[:limit])
    return text + (" …" if values.size > limit else "")


def task_text(task: np.ndarray) -> str:
    """μ_t compactly: an id where μ is one-hot (cartpole-task), else its components."""
    task = np.ravel(task)
    if task.size > 1 and np.all((task == 0) | (task == 1)):
        return f"id {int(task.argmax())}" if task.sum() == 1 else "no id (held-out task)"
    return vector(task)


def action_text(action: np.ndarray) -> str:
    action = np.asarray(action)
    return str(int(action)) if np.issubdtype(action.dtype, np.integer) else vector(action, 3)


@dataclass(frozen=True)
class Step:
    """What a frame's header says about its step."""

    episode: int  # 0-based
    episodes: int
    step: int  # 0-based
    steps: int
    task: np.ndarray
    action: np.ndarray
    reward: float
    alive: bool
    changed: bool


def header(step: Step, width: int, task_text_override: str | None = None) -> Image.Image:
    """The header band: episode and step, μ_t, a_t and r_t, the μ swatches; orange where μ changed."""
    background = CHANGED if step.changed else HEADER if step.alive else OVER
    image = Image.new("RGB", (width, HEADER_HEIGHT), background)
    draw = drawing(image)
    status = "TASK CHANGED" if step.changed else "" if step.alive else "episode over"
    draw.text(
        (4, 2), f"episode {step.episode + 1}/{step.episodes}  step {step.step + 1}/{step.steps}", INK, font()
    )
    draw.text((width - 4, 2), status, INK, font(), anchor="ra")
    draw.text((4, 2 + LINE), f"μ {task_text_override or task_text(step.task)}", INK, font())
    draw.text((4, 2 + 2 * LINE), f"a {action_text(step.action)}   r {number(step.reward)}", INK, font())
    components = np.ravel(step.task)
    edges = np.linspace(0, width, components.size + 1).round().astype(int)
    top = HEADER_HEIGHT - SWATCH - 2
    for left, right, value in zip(edges[:-1], edges[1:], components, strict=True):
        draw.rectangle((left, top, right - 1, top + SWATCH - 1), fill=diverging(value))
    return image


def compose(step: Step, scene: Image.Image, task_text_override: str | None = None) -> Image.Image:
    """The frame: the header above the scene (centred on a canvas at least MIN_WIDTH wide)."""
    width = max(MIN_WIDTH, scene.width)
    frame = Image.new("RGB", (width, HEADER_HEIGHT + scene.height), "white")
    frame.paste(header(step, width, task_text_override), (0, 0))
    frame.paste(scene, ((width - scene.width) // 2, HEADER_HEIGHT))
    return frame


def pixels(rgb: np.ndarray, scale: int = 1) -> np.ndarray:
    """An RGB image in [0, 1] as uint8 pixels, each repeated `scale` × `scale` (nearest neighbour)."""
    values = np.round(np.clip(np.asarray(rgb, np.float32)[..., :3], 0.0, 1.0) * 255).astype(np.uint8)
    return values.repeat(scale, 0).repeat(scale, 1)


def paletted(frame: Image.Image) -> Image.Image:
    """A GIF frame: its own colours exactly where there are at most 256 of them, else quantised."""
    rgb = np.asarray(frame.convert("RGB"))
    packed = (rgb[..., 0].astype(np.uint32) << 16) | (rgb[..., 1].astype(np.uint32) << 8) | rgb[..., 2]
    codes, index = np.unique(packed.ravel(), return_inverse=True)
    if len(codes) > 256:
        return frame.convert("RGB").quantize(256)
    colours = np.stack([codes >> 16, (codes >> 8) & 255, codes & 255], -1)
    image = Image.fromarray(index.reshape(rgb.shape[:2]).astype(np.uint8), "P")
    image.putpalette(colours.astype(np.uint8).ravel().tolist())
    return image
