"""UCB1 and sliding-window UCB (Garivier & Moulines, 2011) for the bandit, as policies in JAX.

Index of arm k after t pulls: mean_k + c·sqrt(log(min(t, τ)) / n_k) over the last τ pulls
(τ = ∞ for UCB1); an arm unpulled in the window is tried first, ties are broken at random.
The exploration constant c (and the window τ) are tuned on validation tasks like any hyperparameter.
"""

import jax
import jax.numpy as jnp

from importjax.systems.methods.base import Method
from importjax.systems.rollout import Policy, StepOutput, leading_rows


class UCB(Method):
    name = "ucb"
    label = "UCB"
    groups = ()
    value_keys = ("ucb_c",)
    shape_keys = ()
    default_grid = {"ucb_c": [0.1, 0.2, 0.3, 0.5, 0.75, 1.0]}  # cheap: validation tasks decide
    learns = False
    reference = True
    families = ("bandit",)
    sliding_window = False

    def test_policy(self, params, hparams):
        num_arms, horizon = self.problem.action_head.num_actions, self.problem.num_steps
        window = hparams.window if self.sliding_window else jnp.inf

        def initial_carry(n):
            # Every pull and its reward so far (−1: none yet), and the number of steps taken.
            return jnp.zeros((n, horizon), jnp.int32) - 1, jnp.zeros((n, horizon)), jnp.zeros((n,), jnp.int32)

        def memory_input(obs, prev_action, prev_reward):
            return prev_action, obs[..., 0]  # the previous pull and the reward it earned

        def memory_step(carry, memory_input):
            actions, rewards, steps = carry
            prev_action, reward = memory_input
            rows = jnp.arange(actions.shape[0])
            write = jnp.maximum(steps - 1, 0)
            actions = jnp.where((steps > 0)[:, None], actions.at[rows, write].set(prev_action), actions)
            rewards = jnp.where((steps > 0)[:, None], rewards.at[rows, write].set(reward), rewards)
            return actions, rewards, steps + 1

        def readout(carry, obs, task, noise):
            actions, rewards, steps = carry
            t = steps - 1  # pulls so far
            in_window = jnp.arange(horizon)[None, :] >= (t[:, None] - window)
            pulls = jax.nn.one_hot(actions, num_arms) * in_window[..., None]  # (N, T, K); -1 gives zeros
            counts = pulls.sum(1)
            means = (pulls * rewards[..., None]).sum(1) / jnp.maximum(counts, 1)
            log_t = jnp.log(jnp.maximum(jnp.minimum(t, window), 1.0))[:, None]
            index = means + hparams.ucb_c * jnp.sqrt(log_t / jnp.maximum(counts, 1))
            index = jnp.where(counts == 0, 1e3 + noise, index + 1e-5 * noise)
            choice = jax.nn.one_hot(jnp.argmax(index, -1), num_arms)
            logits = jnp.where(choice > 0, 0.0, -jnp.inf)
            return StepOutput(logits, jnp.zeros(actions.shape[0]))

        def draw(key, num_envs):  # the indices' tie-breaking noise
            return jax.random.uniform(key, (num_envs, num_arms))

        return Policy(
            initial_carry,
            readout,
            memory_input=memory_input,
            memory_step=memory_step,
            draw=draw,
            draw_rows=leading_rows,
        )


class SlidingWindowUCB(UCB):
    name = "sw-ucb"
    label = "SW-UCB"
    value_keys = ("ucb_c", "window")
    default_grid = {**UCB.default_grid, "window": [10.0, 25.0, 50.0, 75.0]}
    sliding_window = True
