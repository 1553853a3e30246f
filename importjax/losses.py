"""Returns and the shared policy-gradient losses (A2C and REINFORCE).

Sums run over the steps of an episode and average over the episodes of a buffer, as in the
paper's Algorithm 2.
"""

from __future__ import annotations

import distrax
import jax
import jax.numpy as jnp

from importjax.rollout import Trajectory


def discounted_returns(trajectory: Trajectory, gamma: jax.Array) -> jax.Array:
    """Monte-Carlo returns to the episode's end, bootstrapped with V(s_T) at truncation only, (T, N)."""

    def backward(next_return, step):
        reward, terminated = step
        value = reward + gamma * jnp.where(terminated, 0.0, next_return)
        return value, value

    bootstrap = jax.lax.stop_gradient(trajectory.bootstrap_value)
    _, returns = jax.lax.scan(backward, bootstrap, (trajectory.rewards, trajectory.terminated), reverse=True)
    return returns


def episode_mean(per_step: jax.Array, trajectory: Trajectory) -> jax.Array:
    """Σ_t over alive steps, averaged over the buffer's episodes."""
    return jnp.sum(per_step * trajectory.alive) / trajectory.num_episodes


def policy_gradient_loss(
    trajectory: Trajectory,
    gamma: jax.Array,
    entropy_coef: jax.Array,
    critic_coef: jax.Array,
    use_critic: bool,
    pg_weight: jax.Array | float = 1.0,
) -> jax.Array:
    """A2C (advantage = return − V, entropy bonus, critic loss) or REINFORCE (no critic)."""
    returns = discounted_returns(trajectory, gamma)
    baseline = trajectory.values if use_critic else jnp.zeros_like(returns)
    advantage = jax.lax.stop_gradient(returns - baseline)
    policy = distrax.Categorical(logits=trajectory.logits)
    loss = -pg_weight * episode_mean(policy.log_prob(trajectory.actions) * advantage, trajectory)
    loss -= entropy_coef * episode_mean(policy.entropy(), trajectory)
    if use_critic:
        loss += critic_coef * episode_mean((returns - trajectory.values) ** 2, trajectory)
    return loss
