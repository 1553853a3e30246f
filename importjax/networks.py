"""Flax networks of the paper's appendix B.2, one module per parameter group.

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
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp

from importjax.actions import ActionHead

Params = dict[str, Any]


class MLPBlock(nn.Module):
    """One linear layer followed by tanh."""

    features: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return jnp.tanh(nn.Dense(self.features)(x))


def conv_as_patches(
    lhs: jax.Array,
    rhs: jax.Array,
    window_strides: tuple[int, int],
    padding: str | tuple[tuple[int, int], ...],
    lhs_dilation: tuple[int, ...] | None = None,
    rhs_dilation: tuple[int, ...] | None = None,
    dimension_numbers: Any = None,
    feature_group_count: int = 1,
    precision: Any = None,
) -> jax.Array:
    """`lax.conv_general_dilated` for a 2-D NHWC × HWIO convolution, as strided slices and one product.

    Inside a `lax.scan` (a chunk scans its updates), XLA's CPU backend runs the gradient of a
    convolution about 40× slower than at the top level (jax-ml/jax#12868); slices, a concatenation and
    a dot have no such cliff (`benchmarks/conv_in_scan.py`). The same sums in another order: equal to
    float tolerance.
    """
    undilated = all(d == 1 for d in (*(lhs_dilation or ()), *(rhs_dilation or ())))
    if lhs.ndim != 4 or feature_group_count != 1 or not undilated:
        raise ValueError("conv_as_patches: only undilated, ungrouped 2-D convolutions")
    kernel_height, kernel_width, channels, features = rhs.shape
    if isinstance(padding, str):
        padding = jax.lax.padtype_to_pads(lhs.shape[1:3], rhs.shape[:2], window_strides, padding)
    x = jnp.pad(lhs, ((0, 0), *padding, (0, 0)))
    (stride_h, stride_w), (height, width) = window_strides, x.shape[1:3]
    out_height, out_width = (height - kernel_height) // stride_h + 1, (width - kernel_width) // stride_w + 1
    patches = jnp.concatenate(  # (N, out_h, out_w, kh · kw · C), ordered as the kernel's rows
        [
            x[
                :,
                i : i + stride_h * (out_height - 1) + 1 : stride_h,
                j : j + stride_w * (out_width - 1) + 1 : stride_w,
            ]
            for i in range(kernel_height)
            for j in range(kernel_width)
        ],
        -1,
    )
    return jnp.dot(patches, rhs.reshape(-1, features), precision=precision)


class PixelEncoder(nn.Module):
    """The image block of appendix B.2: three convolutions (32 channels, kernels 5, 5, 4, stride 2,
    LeakyReLU), flattened, then linear to `features` and tanh. Reads (..., height, width, channels).
    The convolutions are flax's `Conv` (its parameters and initialisation) computed by `convolution`:
    `conv_as_patches`, or `lax.conv_general_dilated` to compare with XLA's own."""

    features: int
    convolution: Callable[..., jax.Array] = conv_as_patches

    @nn.compact
    def __call__(self, image: jax.Array) -> jax.Array:
        batch_shape = image.shape[:-3]
        x = image.reshape((-1, *image.shape[-3:]))
        for kernel in (5, 5, 4):
            conv = nn.Conv(32, (kernel, kernel), 2, "SAME", conv_general_dilated=self.convolution)
            x = nn.leaky_relu(conv(x))
        x = x.reshape((*batch_shape, -1))
        return jnp.tanh(nn.Dense(self.features)(x))


def state_block(features: int, image: bool) -> nn.Module:
    """block(s_t): the pixel encoder for image observations, else an MLP block."""
    return (PixelEncoder if image else MLPBlock)(features)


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

    def setup(self):
        self.action_block = MLPBlock(self.hidden_size)
        self.state_block = state_block(self.hidden_size, self.image)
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
    followed by `state_independent` learned outputs (a Gaussian policy's log-std, initialised at 0)."""

    hidden_size: int
    outputs: int
    image: bool = False  # s_t is an image
    state_independent: int = 0

    def setup(self):
        self.state_block = state_block(self.hidden_size, self.image)
        self.hidden_block = MLPBlock(self.hidden_size)
        self.output = nn.Dense(self.outputs)
        if self.state_independent:
            self.log_std = self.param("log_std", nn.initializers.zeros, (self.state_independent,))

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


BELIEF_KINDS = ("Beta", "Normal", "Bernoulli", "Categorical")  # distrax distributions


class BeliefHead(nn.Module):
    """Parameters of the belief over μ from z_t (two MLP outputs of size |μ| where needed)."""

    kind: str
    task_dim: int

    @nn.compact
    def __call__(self, history: jax.Array) -> jax.Array:
        outputs = 2 * self.task_dim if self.kind in ("Beta", "Normal") else self.task_dim
        return nn.Dense(outputs)(history)


class GammaRandoms(NamedTuple):
    """`log_gamma_sample`'s random words for `size` elements, drawn ahead of the concentrations: its
    first proposal, its first retry round (`retry_proposals` per gathered slot), the boost's uniform,
    and the key of any later round (drawn only when that round runs)."""

    first_normal: jax.Array  # (size,)
    first_uniform: jax.Array  # (size,), in (0, 1]
    retry_normal: jax.Array  # (retry_proposals, capacity)
    retry_uniform: jax.Array  # (retry_proposals, capacity), in (0, 1]
    boost_uniform: jax.Array  # (size,), in (0, 1]
    key_rounds: jax.Array


def _proposal_words(key: jax.Array, shape: tuple[int, ...]) -> tuple[jax.Array, jax.Array]:
    key_normal, key_uniform = jax.random.split(key)
    return jax.random.normal(key_normal, shape), 1.0 - jax.random.uniform(key_uniform, shape)


def gamma_randoms(
    key: jax.Array, size: int, retry_proposals: int = 4, retry_share: float = 0.1
) -> GammaRandoms:
    """The words of `size` Gamma samples (`log_gamma_from_randoms`), which a rollout draws for all its
    steps before its loop: inside a loop on the CPU each threefry call is a loop of its own."""
    key_first, key_rounds, key_boost = jax.random.split(key, 3)
    capacity = int(retry_share * size) + 16
    first = _proposal_words(key_first, (1, size))
    retry = _proposal_words(jax.random.fold_in(key_rounds, 0), (retry_proposals, capacity))
    boost = 1.0 - jax.random.uniform(key_boost, (size,))
    return GammaRandoms(first[0][0], first[1][0], *retry, boost, key_rounds)


def log_gamma_from_randoms(randoms: GammaRandoms, concentration: jax.Array) -> jax.Array:
    """log of an exact Gamma(concentration, 1) sample per element, vectorised, from `gamma_randoms`.

    Marsaglia and Tsang's rejection sampler for Gamma(α + 1), times U^(1/α) (exact for every α > 0),
    in log space so that small α does not underflow. The random words are what it costs on the CPU, so
    it draws few: one proposal per element, accepted at a rate ≥ 0.95; then the rejected elements, up
    to `capacity` of them, gathered and given `retry_proposals` more each; then, while some element has
    none accepted (a while loop that rarely runs), further such rounds from `key_rounds`. Each element
    takes the first accepted proposal of its own independent sequence, so the sample is exact.
    jax.random.gamma runs a while loop per element, which under vmap and scan costs every element the
    slowest one's iterations; this was most of Thompson sampling's time on the bandits.
    """
    alpha = concentration.reshape(-1)
    size = alpha.shape[0]
    d = alpha + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    retry_proposals, capacity = randoms.retry_normal.shape

    def propose(x, u, d, c):
        """Whether any of the candidates (rows) per element was accepted, and the first accepted."""
        v = (1.0 + c * x) ** 3
        log_v = jnp.log(jnp.where(v > 0, v, 1.0))
        accepted = (v > 0) & (jnp.log(u) < 0.5 * x**2 + d - d * v + d * log_v)
        first = jnp.argmax(accepted, 0)
        return accepted.any(0), jnp.take_along_axis(log_v, first[None], 0)[0]

    def retry(round_index, done, log_v, x, u):
        # Padding rows hold the index `size`: their gathers clip and their scatters are dropped.
        (rejected,) = jnp.nonzero(~done, size=capacity, fill_value=size)
        retried, retry_log_v = propose(
            x, u, jnp.take(d, rejected, mode="clip"), jnp.take(c, rejected, mode="clip")
        )
        return (
            round_index + 1,
            done.at[rejected].set(retried, mode="drop"),
            log_v.at[rejected].set(retry_log_v, mode="drop"),
        )

    def later_round(loop):
        words = _proposal_words(jax.random.fold_in(randoms.key_rounds, loop[0]), (retry_proposals, capacity))
        return retry(*loop, *words)

    done, log_v = propose(randoms.first_normal[None], randoms.first_uniform[None], d, c)
    loop = retry(0, done, log_v, randoms.retry_normal, randoms.retry_uniform)
    _, _, log_v = jax.lax.while_loop(lambda loop: ~jnp.all(loop[1]), later_round, loop)
    boost = jnp.log(randoms.boost_uniform) / alpha
    return (jnp.log(d) + log_v + boost).reshape(concentration.shape)


def log_gamma_sample(
    key: jax.Array, concentration: jax.Array, retry_proposals: int = 4, retry_share: float = 0.1
) -> jax.Array:
    """log of an exact Gamma(concentration, 1) sample per element (`log_gamma_from_randoms`)."""
    randoms = gamma_randoms(key, concentration.size, retry_proposals, retry_share)
    return log_gamma_from_randoms(randoms, concentration)


def beta_from_randoms(
    randoms: GammaRandoms, concentration1: jax.Array, concentration0: jax.Array
) -> jax.Array:
    """A Beta(concentration1, concentration0) sample per element from the words of twice as many Gammas."""
    log_1, log_0 = log_gamma_from_randoms(randoms, jnp.stack([concentration1, concentration0]))
    return jax.nn.sigmoid(log_1 - log_0)  # G₁ / (G₁ + G₀), without logaddexp's slow log1p


class Beta(distrax.Beta):
    """distrax's Beta with `log_gamma_sample`'s sampler (the same distribution, sampled faster)."""

    def _sample_n(self, key: jax.Array, n: int) -> jax.Array:
        shape = (n, *self.batch_shape)
        alpha, beta = jnp.broadcast_to(self.alpha, shape), jnp.broadcast_to(self.beta, shape)
        return beta_from_randoms(gamma_randoms(key, 2 * alpha.size), alpha, beta)


def belief_distribution(kind: str, raw: jax.Array) -> distrax.Distribution:
    """The distrax belief over μ_t for the family's task kind, from BeliefHead's outputs."""
    if kind == "Beta":
        concentration1, concentration0 = jnp.split(jax.nn.softplus(raw) + 1e-3, 2, -1)
        return distrax.Independent(Beta(concentration1, concentration0), 1)
    if kind == "Normal":
        mean, variance = jnp.split(raw, 2, -1)
        return distrax.MultivariateNormalDiag(mean, jnp.sqrt(jax.nn.sigmoid(variance)) + 1e-3)
    if kind == "Bernoulli":
        return distrax.Independent(distrax.Bernoulli(logits=raw), 1)
    if kind == "Categorical":
        return distrax.Categorical(logits=raw)
    raise ValueError(f"belief kind: got {kind!r}, allowed: {', '.join(BELIEF_KINDS)}")


def belief_noise(kind: str, key: jax.Array, batch_shape: tuple[int, ...], task_dim: int) -> Any:
    """The randoms of a batch of belief samples (`belief_sample`), drawn from `key` as distrax would."""
    shape = (*batch_shape, task_dim)
    if kind == "Beta":
        return gamma_randoms(key, 2 * math.prod(shape))
    if kind == "Normal":
        return jax.random.normal(key, shape)
    if kind == "Bernoulli":
        return jax.random.uniform(key, shape)
    return key  # Categorical: distrax's own draw, from the key


def belief_sample(kind: str, raw: jax.Array, noise: Any) -> jax.Array:
    """A sample of `belief_distribution(kind, raw)` from `belief_noise`: distrax's sample, bit for bit."""
    if kind == "Beta":
        concentration1, concentration0 = jnp.split(jax.nn.softplus(raw) + 1e-3, 2, -1)
        return beta_from_randoms(noise, concentration1, concentration0)
    if kind == "Normal":
        mean, variance = jnp.split(raw, 2, -1)
        return mean + (jnp.sqrt(jax.nn.sigmoid(variance)) + 1e-3) * noise
    if kind == "Bernoulli":
        return jnp.less(noise, jax.nn.sigmoid(raw)).astype(jnp.int32)
    return belief_distribution(kind, raw).sample(seed=noise)


def belief_target(kind: str, task: jax.Array) -> jax.Array:
    """μ_t expressed in the belief's support (clipped into (0, 1), {0, 1} or an id)."""
    if kind == "Beta":
        return jnp.clip(task, 1e-3, 1 - 1e-3)
    if kind == "Bernoulli":
        return (task > 0).astype(jnp.int32)
    if kind == "Categorical":
        return jnp.argmax(task, -1)
    return task


def belief_sample_to_task(kind: str, sample: jax.Array, task_dim: int) -> jax.Array:
    """A belief sample μ̃ in the task descriptor's own encoding."""
    if kind == "Bernoulli":
        return 2.0 * sample.astype(jnp.float32) - 1.0
    if kind == "Categorical":
        return jax.nn.one_hot(sample, task_dim)
    return sample


@dataclasses.dataclass(frozen=True)
class Networks:
    """The modules of every group, for one set of shapes; a method uses the groups it names."""

    action_head: ActionHead
    obs_shape: tuple[int, ...]
    task_dim: int
    belief_kind: str
    hidden_size: int = 32
    task_embedding_size: int = 32

    @property
    def image_obs(self) -> bool:
        """Observations are (height, width, channels) images, embedded by the pixel encoder."""
        return len(self.obs_shape) == 3

    @property
    def modules(self) -> dict[str, nn.Module]:
        image = self.image_obs
        return {
            "history_encoder": HistoryEncoder(self.hidden_size, self.action_head, image),
            "history_embedding": MLPBlock(self.task_embedding_size),
            "task_embedding": TaskEmbedding(self.task_embedding_size),
            "policy_head": Head(
                self.hidden_size, self.action_head.mean_size, image, self.action_head.log_std_size
            ),
            "critic": Head(self.hidden_size, 1, image),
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
