"""HalfCheetahDir with per-step task changes: brax's HalfCheetah, rewarded for running in a direction.

The task μ ∈ {−1, +1} is the direction to run in (varibad's HalfCheetahDir): the reward is
μ · v_x − 0.05·|a|², v_x being brax's `x_velocity` and the control cost brax's `reward_ctrl` at varibad's
weight 0.05. μ flips to a fresh draw at every step with probability ρ (so it changes sign with
probability ρ / 2). Train draws ±1 with equal probability; val and test draw from fixed pools of 100
(`core.POOL_SIZE`) directions from their own seeds: with two values, the splits share the tasks, and the
pools fix the evaluation's draws (as the mazes' μ, the paper holds out no direction). The physics, reset
noise, pipeline (`backend`) and observation are halfcheetah-vel's: brax's 17 values and the previous
reward r_{t−1}, the only channel through which μ shows (see `envs_jax.halfcheetah_vel`). Episodes never
terminate and are truncated at T = 200. Needs brax (`pip install -e '.[brax]'`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core
from envs_jax.domains import choice
from envs_jax.halfcheetah_vel import BACKENDS, BraxHalfCheetah


@struct.dataclass
class HalfCheetahDirParams(environment.EnvParams):
    rho: float = 0.05
    split: int = core.TRAIN
    max_steps_in_episode: int = 200


def direction(uniform: jax.Array) -> jax.Array:
    """+1 or −1 with equal probability from one U[0, 1) number; shape (1,)."""
    return jnp.where(uniform < 0.5, 1.0, -1.0)[None]


class HalfCheetahDir(BraxHalfCheetah):
    """brax's HalfCheetah rewarded for running forward (μ = +1) or backward (μ = −1)."""

    family = "halfcheetah-dir"
    gymnax_id = "HalfCheetahDir-importjax"
    params_type = HalfCheetahDirParams
    option_domains = {"backend": choice(*BACKENDS), **core.RHO, **core.MAX_STEPS}
    task_uniforms = 1

    def pool_draw(self, key: jax.Array) -> jax.Array:
        return direction(jax.random.uniform(key))

    def task_from_uniforms(self, uniforms, params):
        task = core.task_from_split(uniforms[0], params.split, direction(uniforms[0]), self.eval_pools)
        return {"task": task}

    def task_reward(self, brax_state, task):
        return task[0] * brax_state.metrics["x_velocity"]

    def task_space(self, params=None):
        return spaces.Box(-1.0, 1.0, (1,), jnp.float32)
