"""Non-stationary Bernoulli bandit: one arm at μ_max, the others in U[0, μ_min], resampled w.p. ρ."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from envs_jax import core
from envs_jax.domains import PROBABILITY, integer


@struct.dataclass
class BanditState(environment.EnvState):
    task: jax.Array  # (K,) arm success probabilities μ_t
    last_reward: jax.Array
    time: int


@struct.dataclass
class BanditParams(environment.EnvParams):
    mu_max: float = 0.9
    mu_min: float = 0.1
    rho: float = 0.05
    split: int = core.TRAIN
    max_steps_in_episode: int = 100


@struct.dataclass
class BanditDraw:
    best_arm: jax.Array  # int index of the arm that gets μ_max
    uniforms: jax.Array  # (K,) U[0, 1]; the other arms get uniforms * μ_min


class Bandit(core.TaskEnvironment):
    """K-armed Bernoulli bandit; observation is the previous reward, shape (1,)."""

    gymnax_id = "Bandit-importjax"
    params_type = BanditParams
    init_uniforms = 0
    transition_uniforms = 1  # the Bernoulli reward; task_uniforms (K + 1) is set per instance
    option_domains = {
        "num_arms": integer(2, 1024),
        "mu_max": PROBABILITY,
        "mu_min": PROBABILITY,
        **core.RHO,
        **core.MAX_STEPS,
    }

    def __init__(self, num_arms: int = 5, **param_options):
        self.num_arms = num_arms = self.checked_option("num_arms", num_arms)
        self.task_uniforms = num_arms + 1
        super().__init__(**param_options)

    def check_params(self, params: BanditParams) -> None:
        if params.mu_min > params.mu_max:
            raise core.TaskOptionError(
                f"mu_min: got {params.mu_min!r} > mu_max {params.mu_max!r}, allowed: mu_min <= mu_max"
            )

    def pool_draw(self, key: jax.Array) -> BanditDraw:
        key_arm, key_others = jax.random.split(key)
        return BanditDraw(
            best_arm=jax.random.randint(key_arm, (), 0, self.num_arms),
            uniforms=jax.random.uniform(key_others, (self.num_arms,)),
        )

    def task_from_uniforms(self, uniforms, params):
        fresh = BanditDraw(best_arm=core.uniform_index(uniforms[0], self.num_arms), uniforms=uniforms[1:])
        draw = core.task_from_split(uniforms[0], params.split, fresh, self.eval_pools)
        arms = jnp.arange(self.num_arms)
        return {"task": jnp.where(arms == draw.best_arm, params.mu_max, draw.uniforms * params.mu_min)}

    def initial_state_from_uniforms(self, uniforms, params, task):
        return BanditState(task=task["task"], last_reward=jnp.zeros((), jnp.float32), time=0)

    def transition_from_uniforms(self, uniforms, state, action, params):
        reward = (uniforms[0] < state.task[action]).astype(jnp.float32)
        state = state.replace(last_reward=reward, time=state.time + 1)
        return state, reward, jnp.asarray(False)

    def get_obs(self, state, params=None, key=None):
        return state.last_reward[None]

    @property
    def num_actions(self) -> int:
        return self.num_arms

    def action_space(self, params=None):
        return spaces.Discrete(self.num_arms)

    def observation_space(self, params=None):
        return spaces.Box(0.0, 1.0, (1,), jnp.float32)

    def task_space(self, params=None):
        return spaces.Box(0.0, 1.0, (self.num_arms,), jnp.float32)
