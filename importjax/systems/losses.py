"""Returns and the shared policy-gradient losses (A2C and REINFORCE).

Sums run over the steps of an episode and average over the episodes of a buffer, as in the
paper's Algorithm 2.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from importjax.networks.actions import ActionHead
from importjax.systems.config import HParams
from importjax.systems.rollout import Trajectory


def discounted_returns(trajectory: Trajectory, gamma: jax.Array) -> jax.Array:
    """Monte-Carlo returns to the episode's end, bootstrapped with V(s_T) at truncation only, (T, N)."""

    def backward(next_return, step):
        reward, terminated = step
        value = reward + gamma * jnp.where(terminated, 0.0, next_return)
        return value, value

    bootstrap = jax.lax.stop_gradient(trajectory.bootstrap_value)
    _, returns = jax.lax.scan(backward, bootstrap, (trajectory.rewards, trajectory.terminated), reverse=True)
    return returns


def l_step_returns(trajectory: Trajectory, gamma: jax.Array, steps: int) -> jax.Array:
    """Algorithm 2's L-step returns, (T, N): Σ_{k<L} γ^k r_{t+k} + γ^L V(s_{t+L}); an episode that
    terminates first adds no bootstrap, and where t + L ≥ T the bootstrap is the truncation's V(s_T)."""
    num_steps, num_envs = trajectory.rewards.shape
    rewards = jnp.concatenate([trajectory.rewards, jnp.zeros((steps, num_envs))])  # zero after an end
    values = jnp.concatenate([trajectory.values, trajectory.bootstrap_value[None]])  # (T + 1, N)
    alive = jnp.concatenate([trajectory.alive, jnp.ones((1, num_envs), bool)])  # V(s_T) is 0 if ended
    returns = sum(gamma**k * rewards[k : k + num_steps] for k in range(steps))
    horizon = jnp.minimum(jnp.arange(num_steps) + steps, num_steps)
    bootstrap = jnp.where(alive[horizon], jax.lax.stop_gradient(values[horizon]), 0.0)
    return returns + gamma ** (horizon - jnp.arange(num_steps))[:, None].astype(jnp.float32) * bootstrap


def episode_mean(per_step: jax.Array, trajectory: Trajectory) -> jax.Array:
    """Σ_t over alive steps, averaged over the buffer's episodes."""
    return jnp.sum(per_step * trajectory.alive) / trajectory.num_episodes


class PolicyGradientLoss(NamedTuple):
    """A buffer's policy-gradient loss and what it is made of (the last two for diagnostics)."""

    total: jax.Array
    entropy: jax.Array  # the policy's entropy, mean per step
    critic_loss: jax.Array  # (return − V)², summed over an episode's steps, mean over episodes (0: none)


@dataclasses.dataclass(frozen=True)
class PolicyGradient:
    """A2C (advantage = return − V, entropy bonus, critic loss) or REINFORCE (no critic) on a buffer.

    Returns are Monte-Carlo (`return_steps` 0), or L-step (`l_step_returns`) under A2C, of the rewards
    × `reward_scale` (the critic learns values in those units). Every rollout stops at T (the env's
    `max_steps_in_episode`), and an episode still running there is bootstrapped: step t's return gets
    γ^(T−t)·V(s_T) added, so under A2C the last ~1/(1−γ) steps of a fixed-horizon family (the bandit,
    CartPole, Pendulum, HalfCheetah) learn from value past the episode's end, where the paper's
    objective sums rewards to the episode's end only. REINFORCE's V is 0: no bootstrap."""

    action_head: ActionHead
    use_critic: bool
    return_steps: int = 0

    def __call__(
        self, trajectory: Trajectory, hparams: HParams, pg_weight: jax.Array | float = 1.0
    ) -> PolicyGradientLoss:
        trajectory = trajectory._replace(rewards=trajectory.rewards * hparams.reward_scale)
        if self.return_steps and self.use_critic:
            returns = l_step_returns(trajectory, hparams.gamma, self.return_steps)
        else:
            returns = discounted_returns(trajectory, hparams.gamma)
        baseline = trajectory.values if self.use_critic else jnp.zeros_like(returns)
        advantage = jax.lax.stop_gradient(returns - baseline)
        policy = self.action_head.distribution(trajectory.policy_outputs)
        entropy = policy.entropy()
        loss = -pg_weight * episode_mean(policy.log_prob(trajectory.actions) * advantage, trajectory)
        loss -= hparams.entropy_coef * episode_mean(entropy, trajectory)
        critic_loss = jnp.zeros(())
        if self.use_critic:
            critic_loss = episode_mean((returns - trajectory.values) ** 2, trajectory)
            loss += hparams.critic_coef * critic_loss
        steps = jnp.maximum(trajectory.alive.sum(), 1)
        return PolicyGradientLoss(loss, jnp.sum(entropy * trajectory.alive) / steps, critic_loss)
