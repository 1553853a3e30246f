"""CartPole-v1 (gymnasium's equations) whose physics are set by μ_t, and its task-id variant.

μ ∈ [-1, 1]^5 maps to gravity = 9.8 + 5μ0, masscart = 1 + 0.5μ1, masspole = 0.1 + 0.09μ2,
length (half-pole) = 0.5 + 0.3μ3 and force_mag = 10μ4 (it can vanish or reverse the push).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core
from envs_jax.domains import integer

TASK_DIM = 5
TAU = 0.02
X_THRESHOLD = 2.4
THETA_THRESHOLD = 12 * 2 * math.pi / 360


@struct.dataclass
class CartPoleState(environment.EnvState):
    x: jax.Array
    x_dot: jax.Array
    theta: jax.Array
    theta_dot: jax.Array
    task: jax.Array  # descriptor μ_t
    time: int


@struct.dataclass
class CartPoleTaskState(CartPoleState):
    dynamics: jax.Array  # (5,) normalised physics of the current task id


@struct.dataclass
class CartPoleParams(environment.EnvParams):
    rho: float = 0.0
    split: int = core.TRAIN
    max_steps_in_episode: int = 100
    task_scale: float = 1.0  # μ = task_scale · draw + (1 − task_scale) · (0, 0, 0, 0, 1): 0 is CartPole-v1


def physics(mu: jax.Array) -> dict[str, jax.Array]:
    """gymnasium's CartPole attributes for a normalised task μ."""
    return {
        "gravity": 9.8 + 5.0 * mu[0],
        "masscart": 1.0 + 0.5 * mu[1],
        "masspole": 0.1 + 0.09 * mu[2],
        "length": 0.5 + 0.3 * mu[3],
        "force_mag": 10.0 * mu[4],
    }


def cartpole_step(state: CartPoleState, action: jax.Array, mu: jax.Array) -> CartPoleState:
    """One Euler step of gymnasium's CartPole-v1 under the physics of μ."""
    p = physics(mu)
    total_mass = p["masspole"] + p["masscart"]
    polemass_length = p["masspole"] * p["length"]
    force = jnp.where(action == 1, p["force_mag"], -p["force_mag"])
    cos_theta, sin_theta = jnp.cos(state.theta), jnp.sin(state.theta)
    temp = (force + polemass_length * state.theta_dot**2 * sin_theta) / total_mass
    theta_acc = (p["gravity"] * sin_theta - cos_theta * temp) / (
        p["length"] * (4.0 / 3.0 - p["masspole"] * cos_theta**2 / total_mass)
    )
    x_acc = temp - polemass_length * theta_acc * cos_theta / total_mass
    return state.replace(
        x=state.x + TAU * state.x_dot,
        x_dot=state.x_dot + TAU * x_acc,
        theta=state.theta + TAU * state.theta_dot,
        theta_dot=state.theta_dot + TAU * theta_acc,
        time=state.time + 1,
    )


class CartPole(core.BoxTaskEnvironment):
    """CartPole with the dynamics descriptor μ_t ∈ [-1, 1]^5 as task; T = 100, reward 1 per step."""

    gymnax_id = "CartPole-importjax"
    params_type = CartPoleParams
    option_domains = {**core.RHO, **core.MAX_STEPS, **core.TASK_SCALE}
    default_task = (0.0, 0.0, 0.0, 0.0, 1.0)  # gymnasium's CartPole-v1: physics((0, 0, 0, 0, 1))

    task_dim = TASK_DIM
    init_uniforms = 4
    transition_uniforms = 0

    def dynamics(self, state: CartPoleState) -> jax.Array:
        """The normalised physics the next transition uses."""
        return state.task

    def _start(self, uniforms: jax.Array) -> dict[str, jax.Array]:
        x, x_dot, theta, theta_dot = 0.1 * uniforms - 0.05
        return {"x": x, "x_dot": x_dot, "theta": theta, "theta_dot": theta_dot, "time": 0}

    def initial_state_from_uniforms(self, uniforms, params, task):
        return CartPoleState(**self._start(uniforms), **task)

    def transition_from_uniforms(self, uniforms, state, action, params):
        state = cartpole_step(state, action, self.dynamics(state))
        terminated = (jnp.abs(state.x) > X_THRESHOLD) | (jnp.abs(state.theta) > THETA_THRESHOLD)
        return state, jnp.ones((), jnp.float32), terminated

    def get_obs(self, state, params=None, key=None):
        return jnp.stack([state.x, state.x_dot, state.theta, state.theta_dot])

    @property
    def num_actions(self) -> int:
        return 2

    def action_space(self, params=None):
        return spaces.Discrete(2)

    def observation_space(self, params=None):
        high = jnp.array(
            [X_THRESHOLD * 2, jnp.finfo(jnp.float32).max, THETA_THRESHOLD * 2, jnp.finfo(jnp.float32).max]
        )
        return spaces.Box(-high, high, (4,), jnp.float32)


class CartPoleTask(CartPole):
    """CartPole whose descriptor is a one-hot id among R training tasks (zeros outside `train`)."""

    gymnax_id = "CartPoleTask-importjax"
    option_domains = {"num_train_tasks": integer(1, 10_000), **CartPole.option_domains}
    task_uniforms = 1

    def __init__(self, num_train_tasks: int = 10, **param_options):
        self.num_train_tasks = num_train_tasks = self.checked_option("num_train_tasks", num_train_tasks)
        super().__init__(**param_options)
        train_keys = jax.random.split(jax.random.PRNGKey(core.POOL_SEEDS[core.TEST] + 1), num_train_tasks)
        self.train_pool = jax.vmap(self.pool_draw)(train_keys)

    def dynamics(self, state: CartPoleTaskState) -> jax.Array:
        return state.dynamics

    def task_from_uniforms(self, uniforms, params):
        # One uniform picks the training id or the pool element: only the current split's is kept.
        task_id = core.uniform_index(uniforms[0], self.num_train_tasks)
        dynamics = core.task_from_split(uniforms[0], params.split, self.train_pool[task_id], self.eval_pools)
        dynamics = self.scaled_task(dynamics, params)
        one_hot = jax.nn.one_hot(task_id, self.num_train_tasks) * (params.split == core.TRAIN)
        return {"task": one_hot, "dynamics": dynamics}

    def initial_state_from_uniforms(self, uniforms, params, task):
        return CartPoleTaskState(**self._start(uniforms), **task)

    def task_space(self, params=None):
        return spaces.Box(0.0, 1.0, (self.num_train_tasks,), jnp.float32)
