"""What every method shares: networks, the two behaviours (history and informed) and the A2C term."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import optax

from importjax.networks.modules import Networks, Params
from importjax.systems.config import HParams, Shape
from importjax.systems.losses import PolicyGradient, PolicyGradientLoss
from importjax.systems.problems import Problem
from importjax.systems.rollout import Policy, StepOutput, Trajectory, replay, rollout_together

LossTerms = dict[str, jax.Array]
GRADIENT_CLIP = 40.0


def make_optimizer(lr: jax.Array) -> optax.GradientTransformation:
    """Global-norm clipping at 40, then Adam(η); η may be a traced (vmapped) leaf."""
    return optax.chain(optax.clip_by_global_norm(GRADIENT_CLIP), optax.adam(lr))


class LossInfo(NamedTuple):
    """What an update's rollouts took and showed, beside its loss terms."""

    env_steps: jax.Array
    # Per update: the training return of the behaviour the method is tested with, and the policy entropy
    # and critic loss of that behaviour's policy-gradient buffer; TS's behaviour (μ̃ sampled from the
    # belief) has no policy gradient of its own, so for TS they are π_μ's.
    diagnostics: dict[str, jax.Array]


# The shape keys of methods that fill a λ share of each update with π_μ's episodes (IMPORT, TS).
INFORMED_BUFFER_SHAPE_KEYS = (
    "hidden_size",
    "task_embedding_size",
    "episodes_per_update",
    "informed_fraction",
    "return_steps",
    "init_log_std",
)


class Method:
    """A method states its parameter groups, its loss terms and its test-time policy."""

    name: ClassVar[str]
    label: ClassVar[str]  # its row in tables and its line in plots
    groups: ClassVar[tuple[str, ...]]  # parameter groups it trains (the critic only under A2C)
    # Grid keys that change this method's behaviour (others are ignored in its grid).
    value_keys: ClassVar[tuple[str, ...]] = ("lr", "entropy_coef", "critic_coef", "gamma", "reward_scale")
    shape_keys: ClassVar[tuple[str, ...]] = (
        "hidden_size",
        "episodes_per_update",
        "return_steps",
        "init_log_std",
    )
    # Values this method always uses, whatever the grid says (IMPORT(β=0) fixes β).
    fixed_values: ClassVar[dict[str, float]] = {}
    # Grid values tried when the sweep's grid names none of these keys (UCB's exploration constant).
    default_grid: ClassVar[dict[str, list[float]]] = {}
    learns: ClassVar[bool] = True
    # A reference rather than a test-time competitor (bandit baselines, the oracle): dashed in plots.
    reference: ClassVar[bool] = False
    families: ClassVar[tuple[str, ...] | None] = None  # None: every family
    # Whether evaluations also report π_μ's validation return (a method that trains π_μ beside the
    # policy it is tested with).
    reports_informed_return: ClassVar[bool] = False

    def __init__(self, problem: Problem, shape: Shape, replay: bool = True):
        """`replay`: train on a replay of stop-gradient rollouts (`rollout.replay`), whose only per-step
        work is the GRU's hidden product; `False` differentiates through the rollout itself (the direct
        form: the same losses and gradients, several times slower on CPU)."""
        self.problem = problem
        self.shape = shape
        self.replay = replay
        self.networks = Networks(
            action_head=problem.action_head,
            obs_shape=problem.obs_shape,
            task_dim=problem.task_dim,
            belief_kind=problem.defaults.belief_kind,
            hidden_size=shape.hidden_size,
            task_embedding_size=shape.task_embedding_size,
            init_log_std=shape.init_log_std,
            convolution=problem.convolution,
        )

    @property
    def param_groups(self) -> tuple[str, ...]:
        """The groups this method trains on this problem: no critic under REINFORCE."""
        return tuple(g for g in self.groups if g != "critic" or self.problem.use_critic)

    # --- parameters -----------------------------------------------------------------------
    @property
    def latent_size(self) -> int:
        """Size of the latent the policy head reads (z_t unless the method embeds it)."""
        return self.shape.hidden_size

    @property
    def loss_floats_per_step(self) -> int:
        """Floats the method's own loss holds per env step of an update beyond its rollout's (the memory
        estimate's `sweeps.resources.chunk_bytes`)."""
        return 0

    def init(self, key: jax.Array) -> Params:
        return self.networks.init(key, self.groups, self.latent_size, self.param_groups)

    def optimizer(self, hparams: HParams) -> optax.GradientTransformation:
        """The optimizer of every trained group: `make_optimizer(η)`."""
        return make_optimizer(hparams.lr)

    def with_env_params(self, env_params: Any) -> Method:
        """This method with other env params (e.g. traced ones): settings that differ only in values
        such as μ_max or ρ then run one compiled program."""
        bound = copy.copy(self)
        bound.problem = dataclasses.replace(self.problem, env_params=env_params)
        return bound

    # --- what differs between methods ---------------------------------------------------
    def loss_terms(self, params: Params, hparams: HParams, key: jax.Array) -> tuple[LossTerms, LossInfo]:
        """The method's loss terms (summed for the update) and what its rollouts took and showed."""
        raise NotImplementedError

    def test_policy(self, params: Params, hparams: HParams) -> Policy:
        """The policy evaluated on validation and test tasks (it must not read μ, except the oracle)."""
        raise NotImplementedError

    # --- shared pieces ------------------------------------------------------------------
    def collect(
        self, behaviour: Callable[[Params], Policy], params: Params, key: jax.Array, num_episodes: int
    ) -> Trajectory:
        """Training episodes of `behaviour(params)` on the train split, differentiable in `params`."""
        return self.collect_together([(behaviour, num_episodes)], params, key)[0]

    def collect_together(
        self, behaviours: Sequence[tuple[Callable[[Params], Policy], int]], params: Params, key: jax.Array
    ) -> list[Trajectory]:
        """Episodes of several behaviours (π_H's and π_μ's buffers) rolled out side by side in one scan."""
        p = self.problem

        def run(params):
            policies = [(behaviour(params), n) for behaviour, n in behaviours]
            return rollout_together(p.env, p.env_params, policies, key, p.num_steps)

        if not self.replay:
            return run(params)
        frozen = run(jax.lax.stop_gradient(params))
        return [replay(behaviour(params), t) for (behaviour, _), t in zip(behaviours, frozen, strict=True)]

    @property
    def state_readers(self) -> tuple[str, ...]:
        """The groups that read s_t through their own block (the critic only when it is trained)."""
        return ("policy_head", "critic") if self.problem.use_critic else ("policy_head",)

    def encoder(self, params: Params, history: bool) -> Callable[[jax.Array], dict[str, jax.Array]]:
        """Observations (any leading axes) to each reading group's block(s_t)."""
        groups = ("history_encoder", *self.state_readers) if history else self.state_readers

        def encode(obs):
            return {g: self.networks.embed_state(params, g, obs) for g in groups}

        return encode

    def heads(
        self, params: Params, encoded: dict[str, jax.Array], latent: jax.Array, extras: Any = ()
    ) -> StepOutput:
        """φ and V on the latent; V is zero (and unused) without a critic, as in REINFORCE."""
        outputs = self.networks.policy(params, encoded["policy_head"], latent)
        if "critic" in encoded:
            value = self.networks.value(params, encoded["critic"], latent)
        else:
            value = jnp.zeros(outputs.shape[:-1])
        return StepOutput(outputs, value, extras)

    def a2c(
        self, trajectory: Trajectory, hparams: HParams, pg_weight: jax.Array | float = 1.0
    ) -> PolicyGradientLoss:
        """The policy-gradient loss of a buffer (A2C, or REINFORCE where the problem has no critic)."""
        loss = PolicyGradient(self.problem.action_head, self.problem.use_critic, self.shape.return_steps)
        return loss(trajectory, hparams, pg_weight)

    def info(
        self, acting: Trajectory, loss: PolicyGradientLoss, informed: Trajectory | None = None
    ) -> LossInfo:
        """An update's env steps and diagnostics: the training return of `acting`, the buffer of the
        behaviour the method is tested with, the entropy and critic loss of `loss`, and the return of
        π_μ's buffer where the update has one."""
        diagnostics = {
            "entropy": loss.entropy,
            "critic_loss": loss.critic_loss,
            "train_return": acting.episode_returns().mean(),
        }
        if informed is None:
            return LossInfo(acting.env_steps(), diagnostics)
        diagnostics["informed_train_return"] = informed.episode_returns().mean()
        return LossInfo(acting.env_steps() + informed.env_steps(), diagnostics)

    def history_embedding(self, params: Params, history: jax.Array) -> jax.Array:
        """The latent the policy head reads from z_t: z_t itself unless a method embeds it."""
        return history

    def history_memory(self, params: Params) -> dict[str, Callable]:
        """The GRU memory of π_H (and of TS's sampling behaviour): Policy's carry, input and step."""
        networks = self.networks

        def memory_input(encoded, prev_action, prev_reward):
            return networks.history_input(params, prev_action, encoded["history_encoder"])

        def memory_step(hidden, memory_input):
            return networks.history_step(params, hidden, memory_input)

        return {
            "initial_carry": lambda n: jnp.zeros((n, networks.hidden_size)),
            "encode": self.encoder(params, True),
            "memory_input": memory_input,
            "memory_step": memory_step,
        }

    def history_policy(self, params: Params) -> Policy:
        """π_H: GRU over (a_{t−1}, s_t), then the policy head on the (embedded) history."""

        def readout(hidden, encoded, task, key):
            latent = self.history_embedding(params, hidden)
            return self.heads(params, encoded, latent, {"history": hidden, "latent": latent})

        return Policy(readout=readout, **self.history_memory(params))

    def informed_policy(self, params: Params) -> Policy:
        """π_μ = φ ∘ f_μ, acting on the true task μ_t."""
        networks = self.networks

        def readout(carry, encoded, task, key):
            return self.heads(params, encoded, networks.apply(params, "task_embedding", task))

        return Policy(initial_carry=lambda n: (), readout=readout, encode=self.encoder(params, False))
