"""IMPORT: π_H = φ ∘ f_H and π_μ = φ ∘ f_μ share the policy head φ.

Each update collects (1 − λ)·M episodes of π_H and λ·M of π_μ; the loss is the sum of the paper's
terms A, B and C (its Algorithm 2):
- `history_policy_gradient` (A): A2C on π_H's buffer (f_H, GRU, φ);
- `informed_policy_gradient` (B): A2C on π_μ's buffer, its policy-gradient term weighted by λ (f_μ, φ);
- `embedding_distance` (C): β·‖f_H(τ_t) − sg(f_μ(μ_t))‖² on π_H's buffer, reaching f_H (and the GRU
  under it) only.
"""

import jax
import jax.numpy as jnp

from importjax.systems.losses import episode_mean
from importjax.systems.methods.base import INFORMED_BUFFER_SHAPE_KEYS, Method


class Import(Method):
    name = "import"
    label = "IMPORT(β>0)"
    groups = ("history_encoder", "history_embedding", "task_embedding", "policy_head", "critic")
    value_keys = (*Method.value_keys, "beta")
    shape_keys = INFORMED_BUFFER_SHAPE_KEYS
    reports_informed_return = True

    @property
    def latent_size(self):
        return self.shape.task_embedding_size

    def history_embedding(self, params, history):
        return self.networks.apply(params, "history_embedding", history)

    def loss_terms(self, params, hparams, key):
        history_episodes, informed_episodes = self.shape.split_episodes()
        history, informed = self.collect_together(
            [(self.history_policy, history_episodes), (self.informed_policy, informed_episodes)], params, key
        )
        task_embedding = jax.lax.stop_gradient(self.networks.apply(params, "task_embedding", history.tasks))
        distance = jnp.sum((history.extras["latent"] - task_embedding) ** 2, -1)
        history_loss = self.a2c(history, hparams)
        terms = {
            "history_policy_gradient": history_loss.total,
            "informed_policy_gradient": self.a2c(informed, hparams, self.shape.informed_fraction).total,
            "embedding_distance": hparams.beta * episode_mean(distance, history),
        }
        return terms, self.info(history, history_loss, informed)

    def test_policy(self, params, hparams):
        return self.history_policy(params)


class ImportBeta0(Import):
    """IMPORT without the auxiliary loss C (β = 0), reported separately as in the paper."""

    name = "import-b0"
    label = "IMPORT(β=0)"
    value_keys = Method.value_keys
    fixed_values = {"beta": 0.0}
