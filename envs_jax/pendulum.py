"""Pendulum-v1 (gymnasium's equations, dt = 0.05, continuous torque) with physics set by μ_t ∈ [-1, 1]^4.

m = 1 + 0.5μ0 ∈ [0.5, 1.5], l = 1 + 0.5μ1 ∈ [0.5, 1.5], g = 10 + 5μ2 ∈ [5, 15]; μ3 > s(1 − s) inverts
the torque, s being `task_scale` (μ = s · draw): half the tasks at s = 1 (μ3 > 0), a fraction s / 2 in
between (`core.inverted`), none at s = 0, where every task is gymnasium's Pendulum-v1, so every physical
parameter approaches gymnasium's continuously as s goes to 0. The action is a torque in
[−2, 2] (clipped, as gymnasium does); reward −(θ² + 0.1 θ̇² + 0.001 u²) with θ normalised to [−π, π);
episodes never terminate and are truncated at T = 200.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core

TASK_DIM = 4
DT = 0.05
MAX_SPEED = 8.0
MAX_TORQUE = 2.0


@struct.dataclass
class PendulumState(environment.EnvState):
    angle: jax.Array
    velocity: jax.Array
    task: jax.Array
    time: int


@struct.dataclass
class PendulumParams(environment.EnvParams):
    rho: float = 0.05
    split: int = core.TRAIN
    max_steps_in_episode: int = 200
    task_scale: float = 1.0  # μ = task_scale · draw (0: gymnasium's Pendulum-v1 physics, μ = 0)


def physics(mu: jax.Array, task_scale: jax.Array = 1.0) -> dict[str, jax.Array]:
    """gymnasium's Pendulum attributes for a normalised task μ drawn at `task_scale`."""
    return {
        "m": 1.0 + 0.5 * mu[0],
        "l": 1.0 + 0.5 * mu[1],
        "g": 10.0 + 5.0 * mu[2],
        "torque_sign": jnp.where(core.inverted(mu[3], task_scale), -1.0, 1.0),
    }


def angle_normalize(x: jax.Array) -> jax.Array:
    return ((x + math.pi) % (2 * math.pi)) - math.pi


def pendulum_step(state: PendulumState, torque: jax.Array, mu: jax.Array) -> tuple[PendulumState, jax.Array]:
    """gymnasium's Pendulum-v1 step under physics μ: (next state, reward)."""
    p = physics(mu)
    u = jnp.clip(torque, -MAX_TORQUE, MAX_TORQUE)
    cost = angle_normalize(state.angle) ** 2 + 0.1 * state.velocity**2 + 0.001 * u**2
    acceleration = 3 * p["g"] / (2 * p["l"]) * jnp.sin(state.angle) + 3.0 / (p["m"] * p["l"] ** 2) * u
    velocity = jnp.clip(state.velocity + acceleration * DT, -MAX_SPEED, MAX_SPEED)
    angle = state.angle + velocity * DT
    return state.replace(angle=angle, velocity=velocity, time=state.time + 1), -cost


class Pendulum(core.BoxTaskEnvironment):
    """Pendulum with per-step resampled physics and a continuous torque (a Box action space)."""

    gymnax_id = "Pendulum-importjax"
    params_type = PendulumParams
    option_domains = {**core.RHO, **core.TASK_SCALE, **core.MAX_STEPS}

    task_dim = TASK_DIM
    init_uniforms = 2
    transition_uniforms = 0

    def initial_state_from_uniforms(self, uniforms, params, task):
        return PendulumState(
            angle=math.pi * (2.0 * uniforms[0] - 1.0),
            velocity=2.0 * uniforms[1] - 1.0,
            task=task["task"],
            time=0,
        )

    def transition_from_uniforms(self, uniforms, state, action, params):
        torque = jnp.reshape(action, ()) * physics(state.task, params.task_scale)["torque_sign"]
        state, reward = pendulum_step(state, torque, state.task)
        return state, reward, jnp.zeros((), bool)

    def get_obs(self, state, params=None, key=None):
        return jnp.stack([jnp.cos(state.angle), jnp.sin(state.angle), state.velocity])

    @property
    def num_actions(self) -> int:
        """The action's dimension (gymnax's convention for a Box, as its Pendulum-v1)."""
        return 1

    def action_space(self, params=None):
        return spaces.Box(-MAX_TORQUE, MAX_TORQUE, (1,), jnp.float32)

    def observation_space(self, params=None):
        high = jnp.array([1.0, 1.0, MAX_SPEED])
        return spaces.Box(-high, high, (3,), jnp.float32)
