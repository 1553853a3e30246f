"""The bandit's adaptation strip: per step the arm means μ_t as a heat column, the arm chosen, the reward,
and a line where μ changed; one block per episode, one above the other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from importjax.render import canvas

LEFT, RIGHT, ROW, GAP = 56, 8, 10, 8
MIN_WIDTH = 600  # room for the legend
LEGEND = 2 * canvas.LINE + 4
CHOSEN, REWARDED, UNREWARDED, CHANGE = (0, 0, 0), (0, 150, 60), (225, 225, 225), (0, 110, 255)
HOT = np.array([200, 30, 30])


def heat(mean: float) -> tuple[int, int, int]:
    """White at μ = 0, red at μ = 1."""
    white = np.array([255, 255, 255])
    return tuple(int(c) for c in np.round(white + float(np.clip(mean, 0, 1)) * (HOT - white)))


@dataclass(frozen=True)
class StripLayout:
    """Where the strip of `episodes` episodes of `steps` steps over `num_arms` arms puts each cell."""

    num_arms: int
    steps: int
    episodes: int

    @property
    def column(self) -> int:
        """Pixels per step: the strip stays about 1200 pixels wide at most, 3 to 12 per step."""
        return int(np.clip(1200 // self.steps, 3, 12))

    @property
    def block(self) -> int:
        """Pixels per episode: title, arm rows, the reward row, step labels and a gap."""
        return canvas.LINE + (self.num_arms + 1) * ROW + 2 + canvas.LINE + GAP

    @property
    def size(self) -> tuple[int, int]:
        return max(MIN_WIDTH, LEFT + self.steps * self.column + RIGHT), LEGEND + self.episodes * self.block

    def cell(self, episode: int, row: int, step: int) -> tuple[int, int, int, int]:
        """The box (left, top, right, bottom) of arm `row` (row `num_arms`: the reward) at `step`."""
        top = LEGEND + episode * self.block + canvas.LINE + row * ROW + (2 if row == self.num_arms else 0)
        left = LEFT + step * self.column
        return left, top, left + self.column - 1, top + ROW - 1


def strip(episodes) -> Image.Image:
    """The adaptation strip of `episodes` (an `episodes.Episodes` of the bandit)."""
    tasks, actions = np.asarray(episodes.tasks), np.asarray(episodes.actions)
    rewards, changed = np.asarray(episodes.rewards), episodes.task_changed
    count, steps, arms = tasks.shape
    layout = StripLayout(arms, steps, count)
    image = Image.new("RGB", layout.size, "white")
    draw = canvas.drawing(image)
    legend = "μ_t per arm: white 0 → red 1   ■ arm pulled   green: reward 1   blue line: μ changed"
    draw.text((4, 2), legend, canvas.INK, canvas.font())
    draw.text(
        (4, 2 + canvas.LINE),
        f"{count} episode(s) of {steps} steps, one block each",
        canvas.INK,
        canvas.font(),
    )
    dot = max(1, min(layout.column, ROW) - 4)
    for n in range(count):
        top = LEGEND + n * layout.block
        title = f"episode {n + 1}: return {rewards[n].sum():.0f}, {int(changed[n].sum())} task change(s)"
        draw.text((4, top), title, canvas.INK, canvas.font())
        for arm in range(arms):
            draw.text((4, layout.cell(n, arm, 0)[1] - 2), f"arm {arm}", canvas.INK, canvas.font(9))
        draw.text((4, layout.cell(n, arms, 0)[1] - 2), "reward", canvas.INK, canvas.font(9))
        for t in range(steps):
            for arm in range(arms):
                draw.rectangle(layout.cell(n, arm, t), fill=heat(tasks[n, t, arm]))
            left, cell_top, right, bottom = layout.cell(n, int(actions[n, t]), t)
            cx, cy = (left + right) // 2, (cell_top + bottom) // 2
            draw.rectangle(
                (cx - dot // 2, cy - dot // 2, cx - dot // 2 + dot - 1, cy - dot // 2 + dot - 1), fill=CHOSEN
            )
            draw.rectangle(layout.cell(n, arms, t), fill=REWARDED if rewards[n, t] > 0 else UNREWARDED)
            if changed[n, t]:
                left, first = layout.cell(n, 0, t)[:2]
                draw.line((left, first, left, layout.cell(n, arms, t)[3]), CHANGE, width=1)
        labels = layout.cell(n, arms, 0)[3] + 2
        every = max(1, int(np.ceil(50 / layout.column / 10)) * 10)  # a label every ≥ 50 pixels
        for t in [0, *range(every - 1, steps, every)]:
            draw.text((layout.cell(n, 0, t)[0], labels), str(t + 1), canvas.INK, canvas.font(9))
    return image
