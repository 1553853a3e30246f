"""Acrobot-v1 (gymnasium's "book" equations, RK4, dt = 0.2) with physics set by μ_t ∈ [-1, 1]^7.

LINK_LENGTH_1 = 1 + 0.5μ0, LINK_LENGTH_2 = 1 + 0.5μ1, LINK_MASS_1 = 1 + 0.5μ2, LINK_MASS_2 = 1 + 0.5μ3,
MAX_VEL_1 = 4π + πμ4, MAX_VEL_2 = 9π + 2πμ5; μ6 > s(1 − s) inverts the torques, s being `task_scale`
(μ > 0 at s = 1; a fraction s / 2 of the tasks in between; none at s = 0: see `core.inverted`), so every
parameter approaches gymnasium's Acrobot-v1 continuously as s goes to 0. As in gymnasium, the centres
of mass (0.5), moments of inertia (1) and LINK_LENGTH_2's absence from the equations are kept.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core
from envs_jax.domains import real

TASK_DIM = 7
DT = 0.2
LINK_COM_POS = 0.5
LINK_MOI = 1.0
GRAVITY = 9.8


@struct.dataclass
class AcrobotState(environment.EnvState):
    joint_angle_1: jax.Array
    joint_angle_2: jax.Array
    velocity_1: jax.Array
    velocity_2: jax.Array
    task: jax.Array
    time: int


@struct.dataclass
class AcrobotParams(environment.EnvParams):
    rho: float = 0.05
    split: int = core.TRAIN
    torque_noise_max: float = 0.1
    max_steps_in_episode: int = 500
    task_scale: float = 1.0  # μ = task_scale · draw (0: gymnasium's Acrobot-v1 physics, μ = 0)


def physics(mu: jax.Array, task_scale: jax.Array = 1.0) -> dict[str, jax.Array]:
    """gymnasium's Acrobot attributes for a normalised task μ drawn at `task_scale`."""
    return {
        "link_length_1": 1.0 + 0.5 * mu[0],
        "link_length_2": 1.0 + 0.5 * mu[1],
        "link_mass_1": 1.0 + 0.5 * mu[2],
        "link_mass_2": 1.0 + 0.5 * mu[3],
        "max_vel_1": 4 * math.pi + math.pi * mu[4],
        "max_vel_2": 9 * math.pi + 2 * math.pi * mu[5],
        "torque_sign": jnp.where(core.inverted(mu[6], task_scale), -1.0, 1.0),
    }


def _derivatives(s: jax.Array, torque: jax.Array, p: dict[str, jax.Array]) -> jax.Array:
    m1, m2, l1 = p["link_mass_1"], p["link_mass_2"], p["link_length_1"]
    lc1 = lc2 = LINK_COM_POS
    theta1, theta2, dtheta1, dtheta2 = s
    d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * jnp.cos(theta2)) + 2 * LINK_MOI
    d2 = m2 * (lc2**2 + l1 * lc2 * jnp.cos(theta2)) + LINK_MOI
    phi2 = m2 * lc2 * GRAVITY * jnp.cos(theta1 + theta2 - math.pi / 2.0)
    phi1 = (
        -m2 * l1 * lc2 * dtheta2**2 * jnp.sin(theta2)
        - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * jnp.sin(theta2)
        + (m1 * lc1 + m2 * l1) * GRAVITY * jnp.cos(theta1 - math.pi / 2)
        + phi2
    )
    ddtheta2 = (torque + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * jnp.sin(theta2) - phi2) / (
        m2 * lc2**2 + LINK_MOI - d2**2 / d1
    )
    ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
    return jnp.stack([dtheta1, dtheta2, ddtheta1, ddtheta2])


def _wrap(x: jax.Array) -> jax.Array:
    return jnp.where((x >= -math.pi) & (x <= math.pi), x, (x + math.pi) % (2 * math.pi) - math.pi)


def acrobot_step(state: AcrobotState, torque: jax.Array, mu: jax.Array) -> AcrobotState:
    """One RK4 step of length DT, then angle wrapping and velocity bounds, as gymnasium does."""
    p = physics(mu)
    s = jnp.stack([state.joint_angle_1, state.joint_angle_2, state.velocity_1, state.velocity_2])
    k1 = _derivatives(s, torque, p)
    k2 = _derivatives(s + DT / 2 * k1, torque, p)
    k3 = _derivatives(s + DT / 2 * k2, torque, p)
    k4 = _derivatives(s + DT * k3, torque, p)
    s = s + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state.replace(
        joint_angle_1=_wrap(s[0]),
        joint_angle_2=_wrap(s[1]),
        velocity_1=jnp.clip(s[2], -p["max_vel_1"], p["max_vel_1"]),
        velocity_2=jnp.clip(s[3], -p["max_vel_2"], p["max_vel_2"]),
        time=state.time + 1,
    )


class Acrobot(core.BoxTaskEnvironment):
    """Acrobot with per-step resampled physics; reward −1 per step, 0 on reaching the goal (terminal)."""

    gymnax_id = "Acrobot-importjax"
    params_type = AcrobotParams
    option_domains = {**core.RHO, **core.TASK_SCALE, **core.MAX_STEPS, "torque_noise_max": real(0.0, 1.0)}

    task_dim = TASK_DIM
    init_uniforms = 4
    transition_uniforms = 1

    def initial_state_from_uniforms(self, uniforms, params, task):
        angle_1, angle_2, velocity_1, velocity_2 = 0.2 * uniforms - 0.1
        return AcrobotState(
            joint_angle_1=angle_1,
            joint_angle_2=angle_2,
            velocity_1=velocity_1,
            velocity_2=velocity_2,
            task=task["task"],
            time=0,
        )

    def transition_from_uniforms(self, uniforms, state, action, params):
        noise = (2.0 * uniforms[0] - 1.0) * params.torque_noise_max
        torque = (action - 1.0) * physics(state.task, params.task_scale)["torque_sign"] + noise
        state = acrobot_step(state, torque, state.task)
        terminated = -jnp.cos(state.joint_angle_1) - jnp.cos(state.joint_angle_2 + state.joint_angle_1) > 1.0
        return state, jnp.where(terminated, 0.0, -1.0), terminated

    def get_obs(self, state, params=None, key=None):
        return jnp.stack(
            [
                jnp.cos(state.joint_angle_1),
                jnp.sin(state.joint_angle_1),
                jnp.cos(state.joint_angle_2),
                jnp.sin(state.joint_angle_2),
                state.velocity_1,
                state.velocity_2,
            ]
        )

    @property
    def num_actions(self) -> int:
        return 3

    def action_space(self, params=None):
        return spaces.Discrete(3)

    def observation_space(self, params=None):
        high = jnp.array([1.0, 1.0, 1.0, 1.0, 5 * math.pi, 11 * math.pi])
        return spaces.Box(-high, high, (6,), jnp.float32)
