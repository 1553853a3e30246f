"""TS (Thompson sampling): the informed policy π_μ acting on μ̃ ~ belief(z_t), resampled every step.

Each update trains π_μ by A2C on λ·M informed episodes and the GRU belief by MLE of μ_t on
(1 − λ)·M episodes of the Thompson-sampling behaviour itself.
"""

import jax

from importjax.networks.beliefs import belief_noise, belief_sample, belief_sample_to_task, belief_target
from importjax.systems.losses import episode_mean
from importjax.systems.methods.base import INFORMED_BUFFER_SHAPE_KEYS, Method
from importjax.systems.rollout import Policy, leading_rows


class ThompsonSampling(Method):
    name = "ts"
    label = "TS"
    groups = ("history_encoder", "belief", "task_embedding", "policy_head", "critic")
    shape_keys = INFORMED_BUFFER_SHAPE_KEYS
    reports_informed_return = True

    @property
    def latent_size(self):
        return self.shape.task_embedding_size

    def sampling_policy(self, params) -> Policy:
        networks = self.networks
        kind = networks.belief_kind

        def draw(key, num_envs):
            return belief_noise(kind, key, (num_envs,), networks.task_dim)

        def readout(hidden, encoded, task, noise):
            raw = networks.apply(params, "belief", hidden)
            sample = jax.lax.stop_gradient(belief_sample(kind, raw, noise))
            latent = networks.apply(
                params, "task_embedding", belief_sample_to_task(kind, sample, networks.task_dim)
            )
            return self.heads(params, encoded, latent, {"history": hidden})

        # A Gamma's retries and distrax's categorical draw share their randoms among the episodes.
        rows = leading_rows if kind in ("Normal", "Bernoulli") else None
        return Policy(readout=readout, draw=draw, draw_rows=rows, **self.history_memory(params))

    def loss_terms(self, params, hparams, key):
        sampling_episodes, informed_episodes = self.shape.split_episodes()
        sampling, informed = self.collect_together(
            [(self.sampling_policy, sampling_episodes), (self.informed_policy, informed_episodes)],
            params,
            key,
        )
        belief = self.networks.belief(params, sampling.extras["history"])
        log_likelihood = belief.log_prob(belief_target(self.networks.belief_kind, sampling.tasks))
        loss = self.a2c(informed, hparams)
        terms = {
            "informed_policy_gradient": loss.total,
            "belief_likelihood": -episode_mean(log_likelihood, sampling),
        }
        return terms, self.info(sampling, loss, informed)  # it acts by sampling μ̃; its gradient is π_μ's

    def test_policy(self, params, hparams):
        return self.sampling_policy(params)
