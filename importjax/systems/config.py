"""Hyperparameters: value ones are pytree leaves (a grid is a vmap), shape ones compile once per value."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp
from flax import struct

from envs_jax.domains import Domain, integer, real


@struct.dataclass
class HParams:
    """Value hyperparameters; every field is a leaf, so a batch of them vmaps."""

    lr: float = 3e-3
    entropy_coef: float = 1e-2
    critic_coef: float = 1e-1
    beta: float = 1e-1
    gamma: float = 0.95
    ucb_c: float = 1.0
    window: float = 25.0
    reward_scale: float = 1.0  # rewards × this in the loss only (returns, critic); evaluation is unscaled
    kl_weight: float = 1.0  # VariBAD: the KL terms' weight in its ELBO
    vae_lr: float = 1e-3  # VariBAD: Adam's η for its encoder and reward decoder (its own optimizer)


@dataclasses.dataclass(frozen=True)
class Shape:
    """Shape hyperparameters (they set array sizes): one compiled program per distinct value.

    The network sizes have no default here: each family's (the paper's) live in `problems.py`.
    """

    hidden_size: int
    task_embedding_size: int
    episodes_per_update: int = 32
    informed_fraction: float = 0.5
    return_steps: int = 0  # L of Algorithm 2's L-step returns (A2C); 0: Monte-Carlo returns
    # A Gaussian head's log-std at initialisation: how widely a continuous-action policy explores at
    # first. It sets parameters, not array sizes, but is one value per program like the sizes.
    init_log_std: float = 0.0
    latent_dim: int = 5  # VariBAD: the dimension of its latent m (the policy reads its mean and log-variance)

    def split_episodes(self) -> tuple[int, int]:
        """(history episodes, informed episodes) of an update: (1 − λ)·M and λ·M."""
        informed = int(round(self.informed_fraction * self.episodes_per_update))
        return self.episodes_per_update - informed, informed


# The allowed values of every grid key (the paper's Table 5 and appendix C use values inside them).
GRID_DOMAINS: dict[str, Domain] = {
    "lr": real(0.0, low_open=True),
    "entropy_coef": real(0.0),
    "critic_coef": real(0.0),
    "beta": real(0.0),
    "gamma": real(0.0, 1.0, low_open=True),
    "ucb_c": real(0.0),
    "window": integer(1),  # steps
    "reward_scale": real(0.0, low_open=True),
    "hidden_size": integer(1, 4096),
    "task_embedding_size": integer(1, 4096),
    "episodes_per_update": integer(1, 65_536),
    "informed_fraction": real(0.0, 1.0, low_open=True, high_open=True),
    "return_steps": integer(0, 100_000),  # 0: Monte-Carlo
    "init_log_std": real(-10.0, 10.0),
    "kl_weight": real(0.0),
    "vae_lr": real(0.0, low_open=True),
    "latent_dim": integer(1, 4096),
}

VALUE_KEYS = tuple(f.name for f in dataclasses.fields(HParams))
SHAPE_KEYS = tuple(f.name for f in dataclasses.fields(Shape))
GRID_KEYS = VALUE_KEYS + SHAPE_KEYS
INTEGER_SHAPE_KEYS = (
    "hidden_size",
    "task_embedding_size",
    "episodes_per_update",
    "return_steps",
    "latent_dim",
)
# Keys a configuration shows (in summary.json and curves.npz) only when the grid names them.
OPTIONAL_KEYS = ("return_steps", "reward_scale", "init_log_std")
# Keys that act only through the critic: REINFORCE (no critic) neither crosses nor shows them.
CRITIC_KEYS = ("critic_coef", "return_steps")


def split_config(config: dict[str, Any]) -> tuple[dict[str, Any], Shape]:
    """A flat config's value hyperparameters and its Shape."""
    shape = {k: int(v) if k in INTEGER_SHAPE_KEYS else v for k, v in config.items() if k in SHAPE_KEYS}
    return {k: v for k, v in config.items() if k in VALUE_KEYS}, Shape(**shape)


def stack_hparams(values: list[dict[str, Any]]) -> HParams:
    """A batch of HParams with a leading axis, one row per config (float32 leaves)."""
    rows = [HParams(**v) for v in values]
    return HParams(**{k: jnp.asarray([getattr(r, k) for r in rows], jnp.float32) for k in VALUE_KEYS})
