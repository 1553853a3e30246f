"""HalfCheetah episodes in brax's own HTML viewer, with a table of every step's μ_t and reward below it."""

from __future__ import annotations

import html

import jax
import numpy as np

from envs_jax.halfcheetah_vel import target_velocity
from importjax.render import canvas

STYLE = (
    "<style>table.steps{border-collapse:collapse;font:12px monospace;margin:8px}"
    "table.steps td,table.steps th{padding:1px 8px;text-align:right}"
    f"table.steps tr.changed{{background:rgb{canvas.CHANGED}}}</style>"
)


def page(env, episodes, family: str) -> str:
    """brax's viewer of the episodes one after another (N × T states), and the step table."""
    from brax.io import html as brax_html

    pipeline = jax.tree.map(np.asarray, episodes.states.brax_state.pipeline_state)
    count, steps = np.asarray(episodes.rewards).shape
    states = [
        jax.tree.map(lambda leaf, n=n, t=t: leaf[n, t], pipeline) for n in range(count) for t in range(steps)
    ]
    viewer = brax_html.render(env.brax_env.sys, states, height=480, colab=True)
    return viewer.replace("</body>", f"{STYLE}{table(episodes, family)}</body>", 1)


def table(episodes, family: str) -> str:
    """One row per step: episode, step, μ_t (and what it means), x-velocity, reward; task changes shaded."""
    tasks, rewards = np.asarray(episodes.tasks), np.asarray(episodes.rewards)
    velocity = np.asarray(episodes.states.brax_state.metrics["x_velocity"])
    changed = episodes.task_changed
    targets = np.asarray(target_velocity(np.moveaxis(tasks, -1, 0)))
    meaning = "target v* (m/s)" if family == "halfcheetah-vel" else "direction"
    rows = [
        f"<tr><th>episode</th><th>step</th><th>μ</th><th>{meaning}</th>"
        "<th>x-velocity reaching s_t (m/s)</th><th>reward</th><th></th></tr>"
    ]
    for n in range(tasks.shape[0]):
        for t in range(tasks.shape[1]):
            mu = float(tasks[n, t, 0])
            shown = (
                f"{targets[n, t]:.2f}"
                if family == "halfcheetah-vel"
                else ("forward" if mu > 0 else "backward")
            )
            mark = "task changed" if changed[n, t] else ""
            rows.append(
                f"<tr class='{'changed' if changed[n, t] else ''}'><td>{n + 1}</td><td>{t + 1}</td>"
                f"<td>{canvas.number(mu)}</td><td>{shown}</td><td>{velocity[n, t]:+.2f}</td>"
                f"<td>{rewards[n, t]:+.3f}</td><td>{mark}</td></tr>"
            )
    caption = html.escape(
        f"{family}: {tasks.shape[0]} episode(s) of {tasks.shape[1]} steps, played one after another"
    )
    return f"<table class='steps'><caption>{caption}</caption>{''.join(rows)}</table>"
