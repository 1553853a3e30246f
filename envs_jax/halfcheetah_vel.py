"""HalfCheetahVel with per-step task changes: brax's HalfCheetah, rewarded for running at a target speed.

The task μ ∈ [-1, 1] sets the target forward velocity v* = 1.5 + 1.5μ ∈ [0, 3] m/s (varibad's
HalfCheetahVel range); it is resampled at every step with probability ρ (train: fresh uniform draws;
val/test: the fixed pools). The reward is varibad's: −|v_x − v*| − 0.05·|a|², v_x being brax's
`x_velocity` (the torso's x displacement over the control step) and the control cost brax's
`reward_ctrl` with its weight set to varibad's 0.05 (brax's default is 0.1). The physics and reset noise
are brax's `halfcheetah` environment, run through its `spring` pipeline by default (`backend`: spring,
positional or generalized; spring and positional share brax's 16 substeps of 3.125 ms and gears, and
spring ran 4× faster here: 11.8 k against 2.8 k env steps/s, 128 envs, random actions). Episodes never
terminate and are truncated at T = 200. Needs brax (`pip install -e '.[brax]'`).

Observation: brax's 17 values (joint positions without the x position, then velocities), followed by the
previous reward r_{t−1} (0 at an episode's first step): 18 values. The target is not observed and the
physics do not depend on it, so μ enters only through the reward; without r_{t−1} no history of
actions and observations could tell two targets apart. Observing the reward is a property of the family
(`reward_in_observation`, see `core.TaskEnvironment`), not an option of every family: it is set where the
reward is μ's only channel (here and halfcheetah-dir; the bandit's observation already is r_{t−1}), and
one family name then always means one observation, while the paper's families keep the paper's
observations. Stated difference from varibad: its observation has 20 values (these 17 and the torso's
centre of mass, 3 values) and no reward, which varibad's encoder reads beside it; here the torso's
position is not added and the reward is part of the observation.

MuJoCo Playground (`playground` on PyPI) and brax 0.14 part at mujoco 3.4: `pip install --dry-run
playground 'jax<0.12' gymnax==1.0.1 'brax==0.14.2' 'mujoco<3.4' 'mujoco-mjx<3.4'` picks playground 0.0.5,
its last release allowing mujoco < 3.4 (0.1.0 needs mujoco ≥ 3.4 and warp-lang, 0.2.0 mujoco-mjx ≥ 3.6);
without the brax pins 0.2.0 resolves beside jax < 0.12 and gymnax with mujoco 4.x, where brax 0.14.2
breaks. 0.0.5 imports only after cloning mujoco_menagerie from GitHub, and its cheetah is dm_control's
(another model, 10 ms control steps). So this family stays on brax's HalfCheetah; moving to Playground
means its own cheetah and dropping the brax extra.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core
from envs_jax.domains import choice

TASK_DIM = 1
BACKENDS = ("spring", "positional", "generalized")
CTRL_COST_WEIGHT = 0.05  # varibad's HalfCheetahVel and HalfCheetahDir: 0.5 · 1e-1 · |a|²


@struct.dataclass
class HalfCheetahState(environment.EnvState):
    brax_state: Any  # brax.envs.State: pipeline state, observation, brax's reward terms
    task: jax.Array
    last_reward: jax.Array  # r_{t−1}, observed (0 at an episode's first step)
    time: int


HalfCheetahVelState = HalfCheetahState


@struct.dataclass
class HalfCheetahVelParams(environment.EnvParams):
    rho: float = 0.05
    split: int = core.TRAIN
    max_steps_in_episode: int = 200
    task_scale: float = 1.0  # μ = task_scale · draw (0: a fixed target of 1.5 m/s)


def target_velocity(task: jax.Array) -> jax.Array:
    """v* in m/s for a normalised task μ."""
    return 1.5 + 1.5 * task[0]


def brax_envs(family: str):
    """brax's `envs` module, or a one-line refusal naming `family` where brax is missing."""
    try:
        from brax import envs
    except ImportError:
        raise core.TaskOptionError(
            f"env: {family!r} needs brax; allowed: pip install -e '.[brax]' (or '.[test]')"
        ) from None
    return envs


class BraxHalfCheetah(core.TaskEnvironment):
    """brax's HalfCheetah under a task that only the reward reads; the reward is observed.

    Subclasses define `family` (the name in refusals) and `task_reward(brax_state, task)`.
    """

    family: str
    reward_in_observation = True
    init_uniforms = 2  # bits of a key for brax's own reset noise
    transition_uniforms = 0

    def __init__(self, backend: str = "spring", **param_options):
        self.backend = self.checked_option("backend", backend)
        self.brax_env = brax_envs(self.family).get_environment(
            "halfcheetah", backend=self.backend, ctrl_cost_weight=CTRL_COST_WEIGHT
        )
        reset = jax.eval_shape(self.brax_env.reset, jax.random.PRNGKey(0))  # brax's sizes reset eagerly
        self.observation_size = reset.obs.shape[0] + int(self.reward_in_observation)
        super().__init__(**param_options)

    def task_reward(self, brax_state: Any, task: jax.Array) -> jax.Array:
        """The reward of the step that led to `brax_state` under `task` (before the control cost)."""
        raise NotImplementedError

    def initial_state_from_uniforms(self, uniforms, params, task):
        # brax's reset draws its noise from a key: the key's bits are those of two of our uniforms.
        key = jax.lax.bitcast_convert_type(uniforms[:2], jnp.uint32)
        return HalfCheetahState(
            brax_state=self.brax_env.reset(key),
            task=task["task"],
            last_reward=jnp.zeros((), jnp.float32),
            time=0,
        )

    def transition_from_uniforms(self, uniforms, state, action, params):
        brax_state = self.brax_env.step(state.brax_state, action)
        # reward_ctrl = −CTRL_COST_WEIGHT·|a|², brax's own term.
        reward = self.task_reward(brax_state, state.task) + brax_state.metrics["reward_ctrl"]
        state = state.replace(brax_state=brax_state, time=state.time + 1)
        return state, reward, jnp.zeros((), bool)

    def get_obs(self, state, params=None, key=None):
        return self.with_previous_reward(state.brax_state.obs, state)

    @property
    def num_actions(self) -> int:
        """The action's dimension (gymnax's convention for a Box)."""
        return self.brax_env.action_size

    def action_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (self.brax_env.action_size,), jnp.float32)

    def observation_space(self, params=None):
        return spaces.Box(-jnp.inf, jnp.inf, (self.observation_size,), jnp.float32)


class HalfCheetahVel(BraxHalfCheetah, core.BoxTaskEnvironment):
    """brax's HalfCheetah with a target forward velocity μ_t, resampled within the episode."""

    family = "halfcheetah-vel"
    gymnax_id = "HalfCheetahVel-importjax"
    params_type = HalfCheetahVelParams
    option_domains = {"backend": choice(*BACKENDS), **core.RHO, **core.TASK_SCALE, **core.MAX_STEPS}
    task_dim = TASK_DIM

    def task_reward(self, brax_state, task):
        return -jnp.abs(brax_state.metrics["x_velocity"] - target_velocity(task))
