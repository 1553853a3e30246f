"""HalfCheetahVel with per-step task changes: brax's HalfCheetah, rewarded for running at a target speed.

The task μ ∈ [-1, 1] sets the target forward velocity v* = 1.5 + 1.5μ ∈ [0, 3] m/s (varibad's
HalfCheetahVel range); it is resampled at every step with probability ρ (train: fresh uniform draws;
val/test: the fixed pools). The reward is −|v_x − v*| − 0.1·|a|², where v_x and the control cost are
brax's own (`x_velocity`, `reward_ctrl`), as in varibad. The physics, reset noise and observation (17
values, the x position excluded) are brax's `halfcheetah` environment, run through its `spring` pipeline
by default (`backend`: spring, positional or generalized; spring and positional share brax's 16 substeps
of 3.125 ms and gears, and spring ran 4× faster here: 11.8 k against 2.8 k env steps/s, 128 envs, random
actions); the target is not observed. Episodes never terminate and are truncated at T = 200. Needs brax
(`pip install -e '.[brax]'`).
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


@struct.dataclass
class HalfCheetahVelState(environment.EnvState):
    brax_state: Any  # brax.envs.State: pipeline state, observation, brax's reward terms
    task: jax.Array
    time: int


@struct.dataclass
class HalfCheetahVelParams(environment.EnvParams):
    rho: float = 0.05
    split: int = core.TRAIN
    max_steps_in_episode: int = 200
    task_scale: float = 1.0  # μ = task_scale · draw (0: a fixed target of 1.5 m/s)


def target_velocity(task: jax.Array) -> jax.Array:
    """v* in m/s for a normalised task μ."""
    return 1.5 + 1.5 * task[0]


def _brax_envs():
    try:
        from brax import envs
    except ImportError:
        raise core.TaskOptionError(
            "env: 'halfcheetah-vel' needs brax; allowed: pip install -e '.[brax]' (or '.[test]')"
        ) from None
    return envs


class HalfCheetahVel(core.BoxTaskEnvironment):
    """brax's HalfCheetah with a target forward velocity μ_t, resampled within the episode."""

    gymnax_id = "HalfCheetahVel-importjax"
    params_type = HalfCheetahVelParams
    option_domains = {"backend": choice(*BACKENDS), **core.RHO, **core.TASK_SCALE, **core.MAX_STEPS}

    task_dim = TASK_DIM
    init_uniforms = 2  # bits of a key for brax's own reset noise
    transition_uniforms = 0

    def __init__(self, backend: str = "spring", **param_options):
        self.backend = self.checked_option("backend", backend)
        self.brax_env = _brax_envs().get_environment("halfcheetah", backend=self.backend)
        reset = jax.eval_shape(self.brax_env.reset, jax.random.PRNGKey(0))  # brax's sizes reset eagerly
        self.observation_size = reset.obs.shape[0]
        super().__init__(**param_options)

    def initial_state_from_uniforms(self, uniforms, params, task):
        # brax's reset draws its noise from a key: the key's bits are those of two of our uniforms.
        key = jax.lax.bitcast_convert_type(uniforms[:2], jnp.uint32)
        return HalfCheetahVelState(brax_state=self.brax_env.reset(key), task=task["task"], time=0)

    def transition_from_uniforms(self, uniforms, state, action, params):
        brax_state = self.brax_env.step(state.brax_state, action)
        speed_error = jnp.abs(brax_state.metrics["x_velocity"] - target_velocity(state.task))
        reward = -speed_error + brax_state.metrics["reward_ctrl"]  # reward_ctrl = −0.1·|a|²
        state = state.replace(brax_state=brax_state, time=state.time + 1)
        return state, reward, jnp.zeros((), bool)

    def get_obs(self, state, params=None, key=None):
        return state.brax_state.obs

    @property
    def num_actions(self) -> int:
        """The action's dimension (gymnax's convention for a Box)."""
        return self.brax_env.action_size

    def action_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (self.brax_env.action_size,), jnp.float32)

    def observation_space(self, params=None):
        return spaces.Box(-jnp.inf, jnp.inf, (self.observation_size,), jnp.float32)
