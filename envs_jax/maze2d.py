"""The two-goal maze with a sign, observed as coordinates (the paper's Maze2d).

13 x 13 cells with coordinates -6..6; goals G1 = (-5, 5) and G2 = (5, 5). μ ∈ {-1, +1}: +1 makes G2
the rewarding goal, -1 makes G1. The sign shows μ while the agent stands on its cell.
Actions: 0 forward (blocked at the border), 1 turn left, 2 turn right.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core
from envs_jax.domains import choice

HALF_WIDTH = 6
GOAL_1 = (-5, 5)
GOAL_2 = (5, 5)
# Heading order north, east, south, west; turning left is counter-clockwise.
HEADING_STEPS = jnp.array([[0, 1], [1, 0], [0, -1], [-1, 0]], dtype=jnp.int32)
FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2
SCENARIOS = {"A": {"sign": (0, 0), "start": (0, -5)}, "B": {"sign": (0, -5), "start": (0, 0)}}


@struct.dataclass
class MazeState(environment.EnvState):
    position: jax.Array  # (2,) int32 cell coordinates
    heading: jax.Array  # int32 in 0..3 (north, east, south, west)
    task: jax.Array  # (1,) μ ∈ {-1, +1}
    time: int


@struct.dataclass
class MazeParams(environment.EnvParams):
    rho: float = 0.0
    split: int = core.TRAIN
    max_steps_in_episode: int = 100


class MazeWorld(core.TaskEnvironment):
    """World, dynamics, rewards and task of the maze; subclasses choose the observation."""

    params_type = MazeParams
    option_domains = {"scenario": choice(*SCENARIOS), **core.RHO, **core.MAX_STEPS}
    task_uniforms = 1
    init_uniforms = 0
    transition_uniforms = 0

    def __init__(self, scenario: str = "A", **param_options):
        self.scenario = scenario = self.checked_option("scenario", scenario)
        self.sign = jnp.array(SCENARIOS[scenario]["sign"], jnp.int32)
        self.start = jnp.array(SCENARIOS[scenario]["start"], jnp.int32)
        super().__init__(**param_options)

    def task_from_uniforms(self, uniforms, params):
        # μ has two values only, so the splits share them (the paper holds out no maze tasks).
        return {"task": jnp.where(uniforms[0] < 0.5, 1.0, -1.0)[None]}

    def initial_state_from_uniforms(self, uniforms, params, task):
        return MazeState(position=self.start, heading=jnp.zeros((), jnp.int32), task=task["task"], time=0)

    def transition_from_uniforms(self, uniforms, state, action, params):
        moved = jnp.clip(state.position + HEADING_STEPS[state.heading], -HALF_WIDTH, HALF_WIDTH)
        position = jnp.where(action == FORWARD, moved, state.position)
        heading = (
            state.heading + jnp.where(action == TURN_LEFT, -1, jnp.where(action == TURN_RIGHT, 1, 0))
        ) % 4
        at_goal_1 = jnp.all(position == jnp.array(GOAL_1))
        at_goal_2 = jnp.all(position == jnp.array(GOAL_2))
        active_is_2 = state.task[0] > 0
        reached_active = jnp.where(active_is_2, at_goal_2, at_goal_1)
        reached_other = jnp.where(active_is_2, at_goal_1, at_goal_2)
        reward = jnp.where(reached_active, 1.0, jnp.where(reached_other, -1.0, 0.0))
        state = state.replace(position=position, heading=heading.astype(jnp.int32), time=state.time + 1)
        return state, reward, reached_active | reached_other

    def sign_value(self, state: MazeState) -> jax.Array:
        """μ while the agent stands on the sign cell, else 0; shape (1,)."""
        return jnp.where(jnp.all(state.position == self.sign), state.task, 0.0)

    @property
    def num_actions(self) -> int:
        return 3

    def action_space(self, params=None):
        return spaces.Discrete(3)

    def task_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (1,), jnp.float32)


class Maze2d(MazeWorld):
    """Observation (7,): x/6, y/6, heading one-hot (N, E, S, W), sign value."""

    gymnax_id = "Maze2d-importjax"

    def get_obs(self, state, params=None, key=None):
        return jnp.concatenate(
            [state.position / HALF_WIDTH, jax.nn.one_hot(state.heading, 4), self.sign_value(state)]
        ).astype(jnp.float32)

    def observation_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (7,), jnp.float32)
