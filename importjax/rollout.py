"""The one rollout every method and every evaluation uses: N full episodes, time-major.

Each of the N environments runs one episode from its reset for exactly T = max_steps_in_episode
steps; steps after a termination are masked out (`alive`), so the buffer holds N complete
episodes. The agent's memory starts at zero with the episode and is never reset by a task change,
which the environment applies inside its own step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax import TaskEnvironment


class StepOutput(NamedTuple):
    """What a policy returns for a batch of N environments at one step."""

    logits: jax.Array  # (N, A)
    value: jax.Array  # (N,)
    extras: Any = ()  # method-specific per-step outputs (e.g. z_t, embeddings)


# act(carry, encoded obs, prev_action, task, key) -> (carry, StepOutput); everything batched over N.
ActFn = Callable[[Any, Any, jax.Array, jax.Array, jax.Array], tuple[Any, StepOutput]]


def _raw(obs: jax.Array) -> jax.Array:
    return obs


class Policy(NamedTuple):
    """A behaviour: its initial memory for N episodes, its observation encoder and its step function.

    `encode` is the memoryless, batchable part (e.g. the convolutions): it maps observations with any
    leading axes to what `act` reads, so a replay can encode a whole trajectory in one batch.
    """

    initial_carry: Callable[[int], Any]
    act: ActFn
    encode: Callable[[jax.Array], Any] = _raw


class Trajectory(NamedTuple):
    """N episodes of T steps, time-major (T, N, ...)."""

    obs: jax.Array
    prev_actions: jax.Array
    actions: jax.Array
    rewards: jax.Array  # zero where not alive
    alive: jax.Array  # the step belongs to the episode
    terminated: jax.Array  # the episode terminated at this step (no bootstrap)
    tasks: jax.Array  # μ_t the step was taken under
    logits: jax.Array
    values: jax.Array
    extras: Any
    bootstrap_value: jax.Array  # (N,) V at s_T for episodes still running at T (truncated)
    act_keys: jax.Array  # (T, key) the key `act` got at each step, for a replay

    @property
    def num_episodes(self) -> int:
        return self.alive.shape[1]

    def episode_returns(self) -> jax.Array:
        """Undiscounted return of each episode, (N,)."""
        return self.rewards.sum(0)

    def env_steps(self) -> jax.Array:
        return self.alive.sum().astype(jnp.int32)


def sample_actions(key: jax.Array, logits: jax.Array) -> jax.Array:
    """Sample from softmax(logits) by inverse CDF: one uniform per row.

    Same distribution as `distrax.Categorical(logits).sample`, whose Gumbel trick draws one uniform
    per action; at K = 10 arms this sampling alone was a quarter of a training step.
    """
    cdf = jnp.cumsum(jax.nn.softmax(logits), -1)
    uniform = jax.random.uniform(key, (*logits.shape[:-1], 1)) * cdf[..., -1:]
    return jnp.minimum(jnp.sum(cdf <= uniform, -1), logits.shape[-1] - 1).astype(jnp.int32)


def batch_params(env_params: Any, num_envs: int) -> Any:
    """Give every scalar params leaf a leading axis of size N; leaves with an axis are per-env already."""

    def batch(leaf):
        leaf = jnp.asarray(leaf)
        return jnp.broadcast_to(leaf, (num_envs,)) if leaf.ndim == 0 else leaf

    return jax.tree.map(batch, env_params)


def rollout(
    env: TaskEnvironment, env_params: Any, policy: Policy, key: jax.Array, num_envs: int, num_steps: int
) -> Trajectory:
    """Roll out `policy` for one episode in each of `num_envs` environments.

    `env_params` may be shared or batched over the N environments (e.g. a split per env).
    """
    return rollout_together(env, env_params, [(policy, num_envs)], key, num_steps)[0]


def rollout_together(
    env: TaskEnvironment,
    env_params: Any,
    behaviours: Sequence[tuple[Policy, int]],
    key: jax.Array,
    num_steps: int,
) -> list[Trajectory]:
    """Roll out several policies side by side, each in its own `n` environments, in one scan.

    One environment step serves every policy, so π_H's and π_μ's buffers of an IMPORT update cost one
    loop, not two. Policy i acts with its own key, `fold_in(key, i)`, which its trajectory records.
    """
    sizes = [n for _, n in behaviours]
    num_envs = sum(sizes)
    starts = np.cumsum([0, *sizes])
    rows = list(zip(starts[:-1], starts[1:], strict=True))  # each policy's environments
    env_params = batch_params(env_params, num_envs)
    key_reset, key_steps, key_final = jax.random.split(key, 3)
    obs, env_state = jax.vmap(env.reset_env)(jax.random.split(key_reset, num_envs), env_params)

    def act(carries, obs, prev_action, task, key):
        """Every policy on its own rows; returns the new carries and one StepOutput per policy."""
        results = [
            policy.act(
                carry, policy.encode(obs[a:b]), prev_action[a:b], task[a:b], jax.random.fold_in(key, i)
            )
            for i, ((policy, _), carry, (a, b)) in enumerate(zip(behaviours, carries, rows, strict=True))
        ]
        return tuple(carry for carry, _ in results), tuple(out for _, out in results)

    def step(loop, key):
        env_state, obs, prev_action, carries, alive = loop
        key_act, key_sample, key_env = jax.random.split(key, 3)
        task = jax.vmap(env.task)(env_state)
        carries, outs = act(carries, obs, prev_action, task, key_act)
        action = sample_actions(key_sample, jnp.concatenate([out.logits for out in outs]))
        next_obs, env_state, reward, terminated, _ = jax.vmap(env.step_env)(
            jax.random.split(key_env, num_envs), env_state, action, env_params
        )
        record = (obs, prev_action, action, reward * alive, alive, terminated & alive, task, outs, key_act)
        return (env_state, next_obs, action, carries, alive & ~terminated), record

    carries = tuple(policy.initial_carry(n) for policy, n in behaviours)
    first_action = jnp.full((num_envs,), -1, jnp.int32)
    init = (env_state, obs, first_action, carries, jnp.ones((num_envs,), bool))
    (env_state, obs, prev_action, carries, alive), records = jax.lax.scan(
        step, init, jax.random.split(key_steps, num_steps)
    )
    *per_env, outs, act_keys = records
    _, finals = act(carries, obs, prev_action, jax.vmap(env.task)(env_state), key_final)
    trajectories = []
    for i, (out, final, (a, b)) in enumerate(zip(outs, finals, rows, strict=True)):
        obs_t, prev_t, actions, rewards, alive_t, terminated, tasks = (x[:, a:b] for x in per_env)
        trajectories.append(
            Trajectory(
                obs=obs_t,
                prev_actions=prev_t,
                actions=actions,
                rewards=rewards,
                alive=alive_t,
                terminated=terminated,
                tasks=tasks,
                logits=out.logits,
                values=out.value,
                extras=out.extras,
                bootstrap_value=jnp.where(alive[a:b], final.value, 0.0),
                act_keys=jax.vmap(lambda k, i=i: jax.random.fold_in(k, i))(act_keys),
            )
        )
    return trajectories


def replay(policy: Policy, trajectory: Trajectory) -> Trajectory:
    """`trajectory` with the outputs `policy` gives on its steps: the same acts with the same keys,
    but every observation encoded in one (T × N) batch and only `act` stepping through time.

    Differentiating a replay of a stop-gradient rollout gives the rollout's own gradient, at the cost
    of one more forward pass; it pays off when encoding dominates (images: batched convolutions).
    """
    encoded = policy.encode(trajectory.obs)

    def step(carry, inputs):
        return policy.act(carry, *inputs)

    inputs = (encoded, trajectory.prev_actions, trajectory.tasks, trajectory.act_keys)
    _, out = jax.lax.scan(step, policy.initial_carry(trajectory.num_episodes), inputs)
    return trajectory._replace(logits=out.logits, values=out.value, extras=out.extras)
