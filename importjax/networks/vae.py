"""VariBAD's modules: the posterior encoder over (s_t, a_{t−1}, r_{t−1}) and the reward decoder."""

from __future__ import annotations

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp

from importjax.networks.actions import ActionHead
from importjax.networks.modules import GRU, MLPBlock, state_block

# The reference's embedding sizes (lmzintgraf/varibad's gridworld config: state 32 as its MuJoCo ones,
# reward 8); the action's is its MuJoCo configs' 16, since here a bandit's s_t does not show a_{t−1}.
STATE_EMBEDDING, ACTION_EMBEDDING, REWARD_EMBEDDING = 32, 16, 8
DECODER_LAYERS = (32, 32)
REWARD_KINDS = ("Bernoulli", "Normal")


class PosteriorEncoder(nn.Module):
    """A GRU over concat(block(s_t), block(a_{t−1}), block(r_{t−1})); q(m | τ:t) = N(mean, diag(exp(log_var)))
    read linearly from its carry. Embedding and `memory_input` batch over any leading axes, as in
    `modules.HistoryEncoder`, so a replay steps only the GRU's hidden product through time."""

    hidden_size: int
    latent_dim: int
    action_head: ActionHead
    image: bool = False
    convolution: str = "xla"

    def setup(self):
        self.state_block = state_block(STATE_EMBEDDING, self.image, self.convolution)
        self.action_block = MLPBlock(ACTION_EMBEDDING)
        self.reward_block = MLPBlock(REWARD_EMBEDDING)
        self.gru = GRU(self.hidden_size)
        self.posterior_output = nn.Dense(2 * self.latent_dim)

    def __call__(self, hidden, prev_action, prev_reward, obs):
        inputs = self.memory_input(self.embed_state(obs), prev_action, prev_reward)
        return self.posterior(self.step(hidden, inputs))

    def embed_state(self, obs: jax.Array) -> jax.Array:
        return self.state_block(obs)

    def memory_input(self, state_embedding, prev_action, prev_reward) -> jax.Array:
        action = self.action_block(self.action_head.as_input(prev_action))
        reward = self.reward_block(prev_reward[..., None])
        return self.gru.project(jnp.concatenate([state_embedding, action, reward], -1))

    def step(self, hidden: jax.Array, memory_input: jax.Array) -> jax.Array:
        return self.gru.step(hidden, memory_input)

    def posterior(self, hidden: jax.Array) -> jax.Array:
        """concat(mean, log-variance) of q(m | τ:t), (..., 2·latent_dim)."""
        return self.posterior_output(hidden)


class RewardDecoder(nn.Module):
    """p(r_t | s_t, a_t, m): two tanh layers of `DECODER_LAYERS` over concat(block(s_t), block(a_t), m),
    then one output (a Bernoulli's logit, or a unit-variance Normal's mean). The first layer's product
    is split: (s_t, a_t)'s part once per step, m's per posterior, so decoding every step of an
    episode from every posterior costs T² sums, not T² state embeddings."""

    action_head: ActionHead
    image: bool = False
    convolution: str = "xla"

    def setup(self):
        self.state_block = state_block(STATE_EMBEDDING, self.image, self.convolution)
        self.action_block = MLPBlock(ACTION_EMBEDDING)
        self.step_input = nn.Dense(DECODER_LAYERS[0])
        self.latent_input = nn.Dense(DECODER_LAYERS[0], use_bias=False)
        self.hidden = MLPBlock(DECODER_LAYERS[1])
        self.output = nn.Dense(1)

    def __call__(self, obs, action, latent):
        return self.decode(self.embed_step(obs, action), latent)

    def embed_step(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        """(s_t, a_t)'s part of the first layer, before its nonlinearity."""
        action = self.action_block(self.action_head.as_input(action))
        return self.step_input(jnp.concatenate([self.state_block(obs), action], -1))

    def decode(self, step_features: jax.Array, latent: jax.Array) -> jax.Array:
        """The reward distribution's parameter from `embed_step`'s features and m (broadcast)."""
        hidden = jnp.tanh(step_features + self.latent_input(latent))
        return self.output(self.hidden(hidden))[..., 0]


def reward_distribution(kind: str, output: jax.Array) -> distrax.Distribution:
    """Bernoulli(logit) for 0/1 rewards, else a unit-variance Normal (the reference's squared error)."""
    if kind == "Bernoulli":
        return distrax.Bernoulli(logits=output)
    return distrax.Normal(output, jnp.ones_like(output))


def posterior_distribution(posterior: jax.Array) -> distrax.Distribution:
    """q(m | τ:t) from concat(mean, log-variance)."""
    mean, log_var = jnp.split(posterior, 2, -1)
    return distrax.MultivariateNormalDiag(mean, jnp.exp(0.5 * log_var))


def prior(batch_shape: tuple[int, ...], latent_dim: int) -> jax.Array:
    """q(m | τ:0) = N(0, I) as concat(mean, log-variance): zeros."""
    return jnp.zeros((*batch_shape, 2 * latent_dim))
