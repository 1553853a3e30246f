"""The Flax modules of the paper's appendix B.2, one per parameter group, and `Networks`, which holds them.

Groups (the names gradient-routing contracts speak of):
- `history_encoder`: GRU(hs) over concat(block(one-hot a_{t-1}), block(s_t)); its carry is z_t.
  block(s_t) is the pixel encoder of B.2 when s_t is an image (Maze3d), in every group that reads s_t.
- `history_embedding`: f_H, a block from z_t to size hs_μ (IMPORT).
- `task_embedding`: f_μ = tanh(linear(μ_t)) to size hs_μ.
- `policy_head`: φ(s_t, latent), softmax policy over actions.
- `critic`: V(s_t, latent).
- `belief`: parameters of a distrax belief over μ_t from z_t (TS, TI).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp

from importjax.networks.actions import ActionHead
from importjax.networks.beliefs import belief_distribution
from importjax.networks.layers import conv_as_patches

# How a convolution is computed: XLA's own op, or `conv_as_patches` (the CPU backend's choice inside a
# scan, see `sweeps.backend.ExecutionPolicy`). The same function of the parameters either way.
CONVOLUTIONS = {"xla": jax.lax.conv_general_dilated, "patches": conv_as_patches}

Params = dict[str, Any]


class MLPBlock(nn.Module):
    """One linear layer followed by tanh."""

    features: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return jnp.tanh(nn.Dense(self.features)(x))


class PixelEncoder(nn.Module):
    """The image block of appendix B.2: three convolutions (32 channels, kernels 5, 5, 4, stride 2,
    LeakyReLU), flattened, then linear to `features` and tanh. Reads (..., height, width, channels).
    The convolutions are flax's `Conv` (its parameters and initialisation) computed as `convolution`
    names (`CONVOLUTIONS`)."""

    features: int
    convolution: str = "xla"

    @nn.compact
    def __call__(self, image: jax.Array) -> jax.Array:
        batch_shape = image.shape[:-3]
        x = image.reshape((-1, *image.shape[-3:]))
        for kernel in (5, 5, 4):
            conv = nn.Conv(
                32, (kernel, kernel), 2, "SAME", conv_general_dilated=CONVOLUTIONS[self.convolution]
            )
            x = nn.leaky_relu(conv(x))
        x = x.reshape((*batch_shape, -1))
        return jnp.tanh(nn.Dense(self.features)(x))


def state_block(features: int, image: bool, convolution: str) -> nn.Module:
    """block(s_t): the pixel encoder for image observations, else an MLP block."""
    return PixelEncoder(features, convolution) if image else MLPBlock(features)


class GRU(nn.Module):
    """A GRU cell as two products: every gate's input projection at once, then every gate's hidden one.

    The gates are flax's `GRUCell`'s (reset r, update u, candidate n; the hidden projection of n has
    a bias, the others do not): h' = (1 − u) ⊙ n + u ⊙ h with n = tanh(x_n + r ⊙ (W_hn h + b_hn)).
    `project` (batchable over any leading axes) and `step` (the recurrence) run apart.
    """

    features: int

    def setup(self):
        self.input_projection = nn.Dense(3 * self.features, kernel_init=nn.initializers.lecun_normal())
        self.hidden_projection = nn.Dense(
            3 * self.features, kernel_init=nn.initializers.orthogonal(), use_bias=False
        )
        self.candidate_bias = self.param("candidate_bias", nn.initializers.zeros_init(), (self.features,))

    def project(self, inputs: jax.Array) -> jax.Array:
        return self.input_projection(inputs)

    def step(self, hidden: jax.Array, projected: jax.Array) -> jax.Array:
        reset_in, update_in, candidate_in = jnp.split(projected, 3, -1)
        reset_h, update_h, candidate_h = jnp.split(self.hidden_projection(hidden), 3, -1)
        reset = jax.nn.sigmoid(reset_in + reset_h)
        update = jax.nn.sigmoid(update_in + update_h)
        candidate = jnp.tanh(candidate_in + reset * (candidate_h + self.candidate_bias))
        return (1.0 - update) * candidate + update * hidden

    def __call__(self, hidden: jax.Array, inputs: jax.Array) -> jax.Array:
        return self.step(hidden, self.project(inputs))


class HistoryEncoder(nn.Module):
    """The GRU over the embedded previous action and current state; its carry is z_t.

    `embed_state` and `memory_input` (batchable) and `step` (the recurrence) run apart, so that a replay
    embeds all T × N steps at once and only the GRU's hidden product steps through time.
    """

    hidden_size: int
    action_head: ActionHead
    image: bool = False  # s_t is an image
    convolution: str = "xla"  # how the pixel encoder's convolutions are computed (`CONVOLUTIONS`)

    def setup(self):
        self.action_block = MLPBlock(self.hidden_size)
        self.state_block = state_block(self.hidden_size, self.image, self.convolution)
        self.gru = GRU(self.hidden_size)

    def __call__(self, hidden: jax.Array, prev_action: jax.Array, obs: jax.Array) -> jax.Array:
        return self.step(hidden, self.memory_input(prev_action, self.embed_state(obs)))

    def embed_state(self, obs: jax.Array) -> jax.Array:
        return self.state_block(obs)

    def memory_input(self, prev_action: jax.Array, state_embedding: jax.Array) -> jax.Array:
        """The GRU's projected input from a_{t−1} (as the action head encodes it: a one-hot, zero at an
        episode's first step, or the action taken) and block(s_t)."""
        action_embedding = self.action_block(self.action_head.as_input(prev_action))
        return self.gru.project(jnp.concatenate([action_embedding, state_embedding], -1))

    def step(self, hidden: jax.Array, memory_input: jax.Array) -> jax.Array:
        return self.gru.step(hidden, memory_input)


class Head(nn.Module):
    """A head reading its own state block and a latent: block(concat(block(s), latent)) -> linear,
    followed by `state_independent` learned outputs (a Gaussian policy's log-std, from `init_log_std`)."""

    hidden_size: int
    outputs: int
    image: bool = False  # s_t is an image
    state_independent: int = 0
    convolution: str = "xla"  # how the pixel encoder's convolutions are computed (`CONVOLUTIONS`)
    init_log_std: float = 0.0

    def setup(self):
        self.state_block = state_block(self.hidden_size, self.image, self.convolution)
        self.hidden_block = MLPBlock(self.hidden_size)
        self.output = nn.Dense(self.outputs)
        if self.state_independent:
            self.log_std = self.param(
                "log_std", nn.initializers.constant(self.init_log_std), (self.state_independent,)
            )

    def __call__(self, obs: jax.Array, latent: jax.Array) -> jax.Array:
        return self.from_embedding(self.embed_state(obs), latent)

    def embed_state(self, obs: jax.Array) -> jax.Array:
        return self.state_block(obs)

    def from_embedding(self, state_embedding: jax.Array, latent: jax.Array) -> jax.Array:
        outputs = self.output(self.hidden_block(jnp.concatenate([state_embedding, latent], -1)))
        if not self.state_independent:
            return outputs
        log_std = jnp.broadcast_to(self.log_std, (*outputs.shape[:-1], self.state_independent))
        return jnp.concatenate([outputs, log_std], -1)


class TaskEmbedding(nn.Module):
    """f_μ: tanh(linear(μ))."""

    features: int

    @nn.compact
    def __call__(self, task: jax.Array) -> jax.Array:
        return jnp.tanh(nn.Dense(self.features)(task))


class BeliefHead(nn.Module):
    """Parameters of the belief over μ from z_t (two MLP outputs of size |μ| where needed)."""

    kind: str
    task_dim: int

    @nn.compact
    def __call__(self, history: jax.Array) -> jax.Array:
        outputs = 2 * self.task_dim if self.kind in ("Beta", "Normal") else self.task_dim
        return nn.Dense(outputs)(history)


@dataclasses.dataclass(frozen=True)
class Networks:
    """The modules of every group, for one set of shapes; a method uses the groups it names."""

    action_head: ActionHead
    obs_shape: tuple[int, ...]
    task_dim: int
    belief_kind: str
    hidden_size: int = 32
    task_embedding_size: int = 32
    init_log_std: float = 0.0  # the policy head's, where actions are continuous
    convolution: str = "xla"  # how pixel encoders compute their convolutions (`CONVOLUTIONS`)

    @property
    def image_obs(self) -> bool:
        """Observations are (height, width, channels) images, embedded by the pixel encoder."""
        return len(self.obs_shape) == 3

    @property
    def modules(self) -> dict[str, nn.Module]:
        image, convolution = self.image_obs, self.convolution
        head = self.action_head
        return {
            "history_encoder": HistoryEncoder(self.hidden_size, head, image, convolution),
            "history_embedding": MLPBlock(self.task_embedding_size),
            "task_embedding": TaskEmbedding(self.task_embedding_size),
            "policy_head": Head(
                self.hidden_size, head.mean_size, image, head.log_std_size, convolution, self.init_log_std
            ),
            "critic": Head(self.hidden_size, 1, image, convolution=convolution),
            "belief": BeliefHead(self.belief_kind, self.task_dim),
        }

    def init(
        self,
        key: jax.Array,
        groups: tuple[str, ...],
        latent_size: int,
        trained: tuple[str, ...] | None = None,
    ) -> Params:
        """Parameters of the `trained` groups among `groups` (default: all); heads are built for a
        latent of `latent_size`. Each group's key depends on its place in `groups` only."""
        obs = jnp.zeros(self.obs_shape)
        hidden = jnp.zeros(self.hidden_size)
        example_inputs = {
            "history_encoder": (hidden, self.action_head.first_action(1)[0], obs),
            "history_embedding": (hidden,),
            "task_embedding": (jnp.zeros(self.task_dim),),
            "policy_head": (obs, jnp.zeros(latent_size)),
            "critic": (obs, jnp.zeros(latent_size)),
            "belief": (hidden,),
        }
        trained = groups if trained is None else trained
        keys = jax.random.split(key, len(groups))
        return {
            g: self.modules[g].init(k, *example_inputs[g])
            for g, k in zip(groups, keys, strict=True)
            if g in trained
        }

    def apply(self, params: Params, group: str, *args: jax.Array, method: str | None = None) -> jax.Array:
        return self.modules[group].apply(params[group], *args, method=method)

    def embed_state(self, params: Params, group: str, obs: jax.Array) -> jax.Array:
        """block(s_t) of `group` (history_encoder, policy_head or critic), over any leading axes."""
        return self.apply(params, group, obs, method="embed_state")

    def history_input(self, params: Params, prev_action: jax.Array, state_embedding: jax.Array) -> jax.Array:
        """The GRU's input from a_{t−1} and the history encoder's block(s_t), over any leading axes."""
        return self.apply(params, "history_encoder", prev_action, state_embedding, method="memory_input")

    def history_step(self, params: Params, hidden: jax.Array, memory_input: jax.Array) -> jax.Array:
        """z_t from z_{t−1} and the step's `history_input`."""
        return self.apply(params, "history_encoder", hidden, memory_input, method="step")

    def policy(self, params: Params, state_embedding: jax.Array, latent: jax.Array) -> jax.Array:
        """φ(s, latent) as the action head reads it (logits, or mean and log-std), from the policy
        head's block(s_t)."""
        return self.apply(params, "policy_head", state_embedding, latent, method="from_embedding")

    def value(self, params: Params, state_embedding: jax.Array, latent: jax.Array) -> jax.Array:
        """V(s, latent) from the critic's block(s_t); the critic trains only itself (latent stop-gradient)."""
        latent = jax.lax.stop_gradient(latent)
        return self.apply(params, "critic", state_embedding, latent, method="from_embedding")[..., 0]

    def belief(self, params: Params, history: jax.Array) -> distrax.Distribution:
        return belief_distribution(self.belief_kind, self.apply(params, "belief", history))
