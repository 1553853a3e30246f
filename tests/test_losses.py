"""Returns: Algorithm 2's L-step returns against a hand-computed example, and Monte-Carlo as their limit."""

import jax
import jax.numpy as jnp
import numpy as np

from importjax.networks.actions import Categorical
from importjax.systems.config import HParams
from importjax.systems.losses import PolicyGradient, discounted_returns, l_step_returns
from importjax.systems.rollout import Trajectory


def trajectory() -> Trajectory:
    """Two episodes of T = 4: the first runs to truncation (V(s_T) = 50), the second ends at step 1."""
    zeros = jnp.zeros((4, 2))
    return Trajectory(
        obs=zeros,
        prev_actions=zeros,
        actions=zeros,
        rewards=jnp.array([[1.0, 1.0], [2.0, 1.0], [3.0, 0.0], [4.0, 0.0]]),
        alive=jnp.array([[True, True], [True, True], [True, False], [True, False]]),
        terminated=jnp.array([[False, False], [False, True], [False, False], [False, False]]),
        tasks=zeros,
        policy_outputs=zeros,
        values=jnp.array([[10.0, 5.0], [20.0, 6.0], [30.0, 7.0], [40.0, 8.0]]),
        extras=(),
        bootstrap_value=jnp.array([50.0, 0.0]),
        act_keys=zeros,
    )


def test_two_step_returns_by_hand():
    # γ = 0.5, L = 2: G_t = r_t + γ r_{t+1} + γ² V(s_{t+2}); at t = 3, r_3 + γ V(s_T); no bootstrap once
    # the second episode has terminated.
    expected = [[1 + 1 + 0.25 * 30, 1 + 0.5], [2 + 1.5 + 0.25 * 40, 1], [3 + 2 + 0.25 * 50, 0], [4 + 25, 0]]
    np.testing.assert_allclose(l_step_returns(trajectory(), 0.5, 2), expected)


def test_returns_longer_than_the_episode_are_monte_carlo():
    np.testing.assert_allclose(
        l_step_returns(trajectory(), 0.5, 10), discounted_returns(trajectory(), 0.5), rtol=1e-6
    )


def policy_gradient_loss(trajectory, gamma, entropy_coef, critic_coef, use_critic, reward_scale, head):
    """The loss of `PolicyGradient` with these hyperparameters (its total)."""
    hparams = HParams(
        gamma=gamma, entropy_coef=entropy_coef, critic_coef=critic_coef, reward_scale=reward_scale
    )
    return PolicyGradient(head, use_critic)(trajectory, hparams).total


def test_reward_scale_multiplies_the_returns_the_loss_sees():
    scored = trajectory()._replace(
        policy_outputs=jnp.tile(jnp.array([0.0, 1.0, -1.0]), (4, 2, 1)), actions=jnp.ones((4, 2), jnp.int32)
    )

    def loss(scale, use_critic, trajectory=scored):
        return policy_gradient_loss(trajectory, 0.5, 0.0, 1.0, use_critic, scale, Categorical(3))

    # REINFORCE (no critic, so no bootstrap): the loss is linear in the returns. A2C: the returns are
    # those of the scaled rewards, bootstrapped with the critic's values, which are in scaled units.
    unbootstrapped = scored._replace(bootstrap_value=jnp.zeros(2))
    np.testing.assert_allclose(
        loss(0.1, False, unbootstrapped), 0.1 * loss(1.0, False, unbootstrapped), rtol=1e-6
    )
    doubled = scored._replace(rewards=2 * scored.rewards)
    direct = policy_gradient_loss(doubled, 0.5, 0.0, 1.0, True, 1.0, Categorical(3))
    np.testing.assert_allclose(loss(2.0, True), direct, rtol=1e-6)


def test_a2c_and_reinforce_losses_by_hand():
    # Logits (0, 1, -1) at every step, action 1 taken; γ = 0.5. Monte-Carlo returns: the first episode
    # is truncated (bootstrap V(s_T) = 50), the second terminates at step 1 (steps 2 and 3 masked).
    scored = trajectory()._replace(
        policy_outputs=jnp.tile(jnp.array([0.0, 1.0, -1.0]), (4, 2, 1)), actions=jnp.ones((4, 2), jnp.int32)
    )
    probabilities = np.exp([0.0, 1.0, -1.0]) / np.exp([0.0, 1.0, -1.0]).sum()
    log_prob, entropy = np.log(probabilities[1]), -(probabilities * np.log(probabilities)).sum()
    returns = [[6.375, 10.75, 17.5, 29.0], [1.5, 1.0]]
    values = [[10.0, 20.0, 30.0, 40.0], [5.0, 6.0]]
    advantages = [np.subtract(g, v) for g, v in zip(returns, values, strict=True)]
    alive_steps = 6
    entropy_coef, critic_coef = 0.1, 0.5
    a2c = (
        -log_prob * sum(a.sum() for a in advantages) / 2
        - entropy_coef * entropy * alive_steps / 2
        + critic_coef * sum((a**2).sum() for a in advantages) / 2
    )
    loss = policy_gradient_loss(scored, 0.5, entropy_coef, critic_coef, True, 1.0, Categorical(3))
    np.testing.assert_allclose(loss, a2c, rtol=1e-5)
    # REINFORCE: no baseline, no critic term (and, without a critic, no bootstrap).
    unbootstrapped = scored._replace(bootstrap_value=jnp.zeros(2))
    reinforce_returns = [3.25, 4.5, 5.0, 4.0, 1.5, 1.0]  # V(s_T) taken as 0
    reinforce = -log_prob * sum(reinforce_returns) / 2 - entropy_coef * entropy * alive_steps / 2
    loss = policy_gradient_loss(unbootstrapped, 0.5, entropy_coef, critic_coef, False, 1.0, Categorical(3))
    np.testing.assert_allclose(loss, reinforce, rtol=1e-5)
    # Descending the loss raises the log-probability of an action with a positive advantage.
    gradient = jax.grad(
        lambda logits: policy_gradient_loss(
            unbootstrapped._replace(policy_outputs=logits), 0.5, 0.0, 0.0, False, 1.0, Categorical(3)
        )
    )(scored.policy_outputs)
    assert float(gradient[0, 1, 1]) < 0  # the second episode's step 0: return 1.5 > 0


def test_reward_scale_is_a_grid_key_shown_only_when_named():
    from importjax.sweeps.plan import method_configs
    from importjax.systems.methods import METHODS
    from importjax.systems.problems import make_problem

    problem = make_problem("pendulum")
    assert "reward_scale" not in method_configs(METHODS["informed"], problem, {})[0].shown
    configs = method_configs(METHODS["informed"], problem, {"reward_scale": [0.1, 1.0]})
    assert [c.shown["reward_scale"] for c in configs] == [0.1, 1.0]
    assert [c.values["reward_scale"] for c in configs] == [0.1, 1.0]


def test_reinforce_neither_crosses_nor_shows_the_critic_keys():
    from importjax.sweeps.plan import method_configs
    from importjax.systems.methods import METHODS
    from importjax.systems.problems import make_problem

    grid = {"critic_coef": [1.0, 0.1, 0.01], "return_steps": [0, 5], "lr": [1e-3, 3e-3]}
    reinforce = method_configs(METHODS["import"], make_problem("maze2d"), grid)
    assert [c.shown["lr"] for c in reinforce] == [1e-3, 3e-3]  # 2 configurations, not 12
    assert all("critic_coef" not in c.shown and "return_steps" not in c.shown for c in reinforce)
    assert {c.shape.return_steps for c in reinforce} == {0}
    a2c = method_configs(METHODS["import"], make_problem("maze2d", algorithm="a2c"), grid)
    assert len(a2c) == 12 and {c.shown["critic_coef"] for c in a2c} == {1.0, 0.1, 0.01}
