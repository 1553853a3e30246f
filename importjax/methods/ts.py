"""TS (Thompson sampling): the informed policy π_μ acting on μ̃ ~ belief(z_t), resampled every step.

Each update trains π_μ by A2C on λ·M informed episodes and the GRU belief by MLE of μ_t on
(1 − λ)·M episodes of the Thompson-sampling behaviour itself.
"""

import jax

from importjax.losses import episode_mean
from importjax.methods.base import INFORMED_BUFFER_SHAPE_KEYS, Method
from importjax.networks import belief_sample_to_task, belief_target
from importjax.rollout import Policy


class ThompsonSampling(Method):
    name = "ts"
    label = "TS"
    groups = ("history_encoder", "belief", "task_embedding", "policy_head", "critic")
    shape_keys = INFORMED_BUFFER_SHAPE_KEYS

    @property
    def latent_size(self):
        return self.shape.task_embedding_size

    def sampling_policy(self, params) -> Policy:
        networks = self.networks
        kind = networks.belief_kind

        def readout(hidden, encoded, task, key):
            sample = jax.lax.stop_gradient(networks.belief(params, hidden).sample(seed=key))
            latent = networks.apply(
                params, "task_embedding", belief_sample_to_task(kind, sample, networks.task_dim)
            )
            return self.heads(params, encoded, latent, {"history": hidden})

        return Policy(readout=readout, **self.history_memory(params))

    def loss_terms(self, params, hparams, key):
        sampling_episodes, informed_episodes = self.shape.split_episodes()
        sampling, informed = self.collect_together(
            [(self.sampling_policy, sampling_episodes), (self.informed_policy, informed_episodes)],
            params,
            key,
        )
        belief = self.networks.belief(params, sampling.extras["history"])
        log_likelihood = belief.log_prob(belief_target(self.networks.belief_kind, sampling.tasks))
        terms = {
            "informed_policy_gradient": self.a2c(informed, hparams),
            "belief_likelihood": -episode_mean(log_likelihood, sampling),
        }
        return terms, sampling.env_steps() + informed.env_steps()

    def test_policy(self, params, hparams):
        return self.sampling_policy(params)
