"""TI (task inference): the RNN policy plus an auxiliary MLE of μ_t from z_t, weighted by β.

The auxiliary loss trains the GRU and the belief head only; it never reaches the policy head.
"""

from importjax.networks.beliefs import belief_target
from importjax.systems.losses import episode_mean
from importjax.systems.methods.base import Method


class TaskInference(Method):
    name = "ti"
    label = "TI"
    groups = ("history_encoder", "policy_head", "critic", "belief")
    value_keys = (*Method.value_keys, "beta")

    def loss_terms(self, params, hparams, key):
        trajectory = self.collect(self.history_policy, params, key, self.shape.episodes_per_update)
        belief = self.networks.belief(params, trajectory.extras["history"])
        log_likelihood = belief.log_prob(belief_target(self.networks.belief_kind, trajectory.tasks))
        loss = self.a2c(trajectory, hparams)
        terms = {
            "history_policy_gradient": loss.total,
            "belief_likelihood": -hparams.beta * episode_mean(log_likelihood, trajectory),
        }
        return terms, self.info(trajectory, loss)

    def test_policy(self, params, hparams):
        return self.history_policy(params)
