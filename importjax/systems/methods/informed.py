"""The informed oracle π_μ: acts with the true μ_t (an upper reference, not a test-time method)."""

from importjax.systems.methods.base import Method


class Informed(Method):
    name = "informed"
    label = "Informed (oracle)"
    reference = True
    groups = ("task_embedding", "policy_head", "critic")
    shape_keys = ("hidden_size", "task_embedding_size", "episodes_per_update", "return_steps", "init_log_std")

    @property
    def latent_size(self):
        return self.shape.task_embedding_size

    def loss_terms(self, params, hparams, key):
        trajectory = self.collect(self.informed_policy, params, key, self.shape.episodes_per_update)
        loss = self.a2c(trajectory, hparams)
        return {"informed_policy_gradient": loss.total}, self.info(trajectory, loss)

    def test_policy(self, params, hparams):
        return self.informed_policy(params)
