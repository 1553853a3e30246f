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
from importjax.networks.actions import action_head


class StepOutput(NamedTuple):
    """What a policy returns for a batch of N environments at one step."""

    policy_outputs: jax.Array  # (N, the action head's outputs): logits, or a Normal's mean and log-std
    value: jax.Array  # (N,)
    extras: Any = ()  # method-specific per-step outputs (e.g. z_t, embeddings)


def _raw(obs: jax.Array) -> jax.Array:
    return obs


def _no_memory_input(encoded: Any, prev_action: jax.Array, prev_reward: jax.Array) -> tuple:
    return ()


def _no_memory_step(carry: Any, memory_input: Any) -> Any:
    return carry


def _the_key(key: jax.Array, num_envs: int) -> jax.Array:
    return key


def _shared(draw: Any, rows: slice) -> Any:
    return draw


def leading_rows(draw: Any, rows: slice) -> Any:
    """`Policy.draw_rows` of a draw whose every leaf has a leading axis of episodes."""
    return jax.tree.map(lambda leaf: leaf[rows], draw)


class Policy(NamedTuple):
    """A behaviour for N episodes: a memory recurrence and the memoryless parts around it.

    Only `memory_step` is sequential. `encode`, `memory_input` and `readout` map a step's inputs to its
    outputs whatever the leading axes, so a replay (`replay`) computes them for all T × N steps of a
    trajectory in a few large products and steps only the recurrence through time.
    - `initial_carry(n)`: the memory at the start of n episodes (zeros: never reset by a task change);
    - `encode(obs)`: what the other parts read of s_t (e.g. each group's state block);
    - `memory_input(encoded, prev_action, prev_reward)`: the recurrence's input at a step (r_{t−1} is 0 at
      an episode's first step; only VariBAD's encoder reads it);
    - `memory_step(carry, memory_input)`: the memory after the step's input (z_t);
    - `readout(carry, encoded, task, randoms)`: the step's StepOutput from that memory;
    - `draw(key, n)`: the randoms `readout` uses at a step of n episodes (by default the key itself, which
      the readout does not read), which a rollout draws for all its steps before its loop;
    - `draw_rows(draw, rows)`: the part of a step's draw for n episodes that episodes `rows` read, so that a
      rollout of some of them plays each as it plays among all (`rollout`'s `rows`); None where the
      draws couple the episodes.
    """

    initial_carry: Callable[[int], Any]
    readout: Callable[[Any, Any, jax.Array, jax.Array], StepOutput]
    encode: Callable[[jax.Array], Any] = _raw
    memory_input: Callable[[Any, jax.Array, jax.Array], Any] = _no_memory_input
    memory_step: Callable[[Any, Any], Any] = _no_memory_step
    draw: Callable[[jax.Array, int], Any] = _the_key
    draw_rows: Callable[[Any, slice], Any] | None = _shared

    def act(
        self,
        carry: Any,
        obs: jax.Array,
        prev_action: jax.Array,
        task: jax.Array,
        randoms: Any,
        prev_reward: jax.Array | None = None,
    ):
        """One step for N environments, given the step's `draw`: (new carry, StepOutput)."""
        encoded = self.encode(obs)
        prev_reward = jnp.zeros(obs.shape[:1]) if prev_reward is None else prev_reward
        carry = self.memory_step(carry, self.memory_input(encoded, prev_action, prev_reward))
        return carry, self.readout(carry, encoded, task, randoms)


class Trajectory(NamedTuple):
    """N episodes of T steps, time-major (T, N, ...)."""

    obs: jax.Array
    prev_actions: jax.Array
    actions: jax.Array
    rewards: jax.Array  # zero where not alive
    alive: jax.Array  # the step belongs to the episode
    terminated: jax.Array  # the episode terminated at this step (no bootstrap)
    tasks: jax.Array  # μ_t the step was taken under
    policy_outputs: jax.Array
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

    def prev_rewards(self) -> jax.Array:
        """r_{t−1} at each step, (T, N): 0 at an episode's first step."""
        return jnp.concatenate([jnp.zeros_like(self.rewards[:1]), self.rewards[:-1]])

    def env_steps(self) -> jax.Array:
        return self.alive.sum().astype(jnp.int32)


def batch_params(env_params: Any, num_envs: int) -> Any:
    """Give every scalar params leaf a leading axis of size N; leaves with an axis are per-env already."""

    def batch(leaf):
        leaf = jnp.asarray(leaf)
        return jnp.broadcast_to(leaf, (num_envs,)) if leaf.ndim == 0 else leaf

    return jax.tree.map(batch, env_params)


def rollout(
    env: TaskEnvironment,
    env_params: Any,
    policy: Policy,
    key: jax.Array,
    num_envs: int,
    num_steps: int,
    rows: slice | None = None,
) -> Trajectory:
    """Roll out `policy` for one episode in each of `num_envs` environments; with `rows`, in those of
    them only, each episode played as it is among all `num_envs`, from the same randoms (the policy's
    `draw_rows` says which of a step's draw an episode reads).

    `env_params` may be shared or batched over the N environments (e.g. a split per env).
    """
    return rollout_together(env, env_params, [(policy, num_envs)], key, num_steps, rows)[0]


def tabulated(policy: Policy, observations: jax.Array) -> Policy:
    """`policy` reading row indices into `observations`: every row encoded once, each step gathers its own."""
    table = policy.encode(observations)
    return policy._replace(encode=lambda rows: jax.tree.map(lambda encoded: encoded[rows], table))


def evaluation_rollout(
    env: TaskEnvironment,
    env_params: Any,
    policy: Policy,
    key: jax.Array,
    num_envs: int,
    num_steps: int,
    rows: slice | None = None,
) -> Trajectory:
    """`rollout`, through the env's observation table where it has one (`observation_table`): the
    distinct observations encoded once instead of every step's (exact; the trajectory's `obs` are then
    the rows). For acting without gradients, where T × N steps far outnumber the table's rows."""
    table = env.observation_table()
    if table is None:
        return rollout(env, env_params, policy, key, num_envs, num_steps, rows)
    return rollout(
        table.indexed_env, env_params, tabulated(policy, table.observations), key, num_envs, num_steps, rows
    )


def rollout_together(
    env: TaskEnvironment,
    env_params: Any,
    behaviours: Sequence[tuple[Policy, int]],
    key: jax.Array,
    num_steps: int,
    played: slice | None = None,
) -> list[Trajectory]:
    """Roll out several policies side by side, each in its own `n` environments, in one scan.

    One environment step serves every policy, so π_H's and π_μ's buffers of an IMPORT update cost one
    loop, not two. Policy i acts with its own key, `fold_in(key, i)`, which its trajectory records.
    With `played` (one policy only), the episodes of those environments alone (`rollout`'s `rows`).
    """
    sizes = [n for _, n in behaviours]
    num_envs = sum(sizes)
    keep = _rows_keeper(behaviours, played)
    if played is not None:
        sizes = [len(range(num_envs)[played])]
    starts = np.cumsum([0, *sizes])
    rows = list(zip(starts[:-1], starts[1:], strict=True))  # each policy's environments
    env_params = keep(batch_params(env_params, num_envs))
    head = action_head(env.action_space())
    key_reset, key_steps, key_final = jax.random.split(key, 3)
    obs, env_state = jax.vmap(env.reset_env)(keep(jax.random.split(key_reset, num_envs)), env_params)

    def policy_randoms(key):
        """Each policy's key of a step (`fold_in(key, i)`, from the step's act key) and its draw."""
        keys = tuple(jax.random.fold_in(key, i) for i in range(len(behaviours)))
        draws = tuple(policy.draw(k, n) for (policy, n), k in zip(behaviours, keys, strict=True))
        if played is not None:
            draws = (behaviours[0][0].draw_rows(draws[0], played),)
        return keys, draws

    def act(carries, obs, prev_action, prev_reward, task, draws):
        """Every policy on its own rows with its own draw; the new carries and one StepOutput per policy."""
        results = [
            policy.act(carry, obs[a:b], prev_action[a:b], task[a:b], draw, prev_reward[a:b])
            for (policy, _), carry, (a, b), draw in zip(behaviours, carries, rows, draws, strict=True)
        ]
        return tuple(carry for carry, _ in results), tuple(out for _, out in results)

    def step_randoms(key):
        """A step's randoms: each policy's key and draw, the action sample's noise and each environment's."""
        key_act, key_sample, key_env = jax.random.split(key, 3)
        env_randoms = jax.vmap(env.step_randoms)(jax.random.split(key_env, num_envs))
        return policy_randoms(key_act), keep(head.noise(key_sample, (num_envs,))), keep(env_randoms)

    def step(loop, randoms):
        env_state, obs, prev_action, prev_reward, carries, alive = loop
        draws, action_noise, env_randoms = randoms
        task = jax.vmap(env.task)(env_state)
        carries, outs = act(carries, obs, prev_action, prev_reward, task, draws)
        # A sampled action carries no gradient: the loss is a score-function (REINFORCE/A2C) estimate, and
        # a Gaussian's reparameterised sample would otherwise leak a pathwise gradient into it.
        outputs = jnp.concatenate([out.policy_outputs for out in outs])
        action = jax.lax.stop_gradient(head.sample_from_noise(action_noise, outputs))
        next_obs, env_state, reward, terminated, _ = jax.vmap(env.step_from_uniforms)(
            env_randoms, env_state, head.env_action(action), env_params
        )
        record = (obs, prev_action, action, reward * alive, alive, terminated & alive, task, outs)
        return (env_state, next_obs, action, reward * alive, carries, alive & ~terminated), record

    carries = tuple(policy.initial_carry(n) for (policy, _), n in zip(behaviours, sizes, strict=True))
    first = (head.first_action(sum(sizes)), jnp.zeros((sum(sizes),)))
    init = (env_state, obs, *first, carries, jnp.ones((sum(sizes),), bool))
    # Every step's keys and randoms are drawn before the loop, in a few hashes of T steps' each: on the
    # CPU each threefry call inside the loop body is a loop of its own, costly at the paper's small
    # batches. They are the numbers each step would draw from its own key, bit for bit.
    (act_keys, draws), action_noise, env_randoms = jax.vmap(step_randoms)(
        jax.random.split(key_steps, num_steps)
    )
    (env_state, obs, prev_action, prev_reward, carries, alive), records = jax.lax.scan(
        step, init, (draws, action_noise, env_randoms)
    )
    *per_env, outs = records
    final_task = jax.vmap(env.task)(env_state)
    _, finals = act(carries, obs, prev_action, prev_reward, final_task, policy_randoms(key_final)[1])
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
                policy_outputs=out.policy_outputs,
                values=out.value,
                extras=out.extras,
                bootstrap_value=jnp.where(alive[a:b], final.value, 0.0),
                act_keys=act_keys[i],
            )
        )
    return trajectories


def _rows_keeper(behaviours: Sequence[tuple[Policy, int]], played: slice | None) -> Callable[[Any], Any]:
    """The leading-axis slice of a batch of all environments to the `played` ones (the identity without)."""
    if played is None:
        return _raw
    if len(behaviours) != 1 or behaviours[0][0].draw_rows is None:
        raise ValueError("rollout rows: one policy whose draws are per episode (draw_rows) only")
    return lambda tree: leading_rows(tree, played)


def replay(policy: Policy, trajectory: Trajectory) -> Trajectory:
    """`trajectory` with the outputs `policy` gives on its steps (the same acts with the same keys):
    every observation encoded and every memory input computed in one batch, only `memory_step`
    stepping through time, and every readout in one batch after the recurrence.

    Differentiating a replay of a stop-gradient rollout gives the rollout's own gradient (float
    rounding aside); the per-step work it differentiates is the recurrence alone.
    """
    encoded = policy.encode(trajectory.obs)
    inputs = policy.memory_input(encoded, trajectory.prev_actions, trajectory.prev_rewards())

    def step(carry, memory_input):
        carry = policy.memory_step(carry, memory_input)
        return carry, carry

    initial = policy.initial_carry(trajectory.num_episodes)
    _, carries = jax.lax.scan(step, initial, inputs, length=trajectory.alive.shape[0])
    draws = jax.vmap(policy.draw, (0, None))(trajectory.act_keys, trajectory.num_episodes)
    out = jax.vmap(policy.readout)(carries, encoded, trajectory.tasks, draws)
    return trajectory._replace(policy_outputs=out.policy_outputs, values=out.value, extras=out.extras)
