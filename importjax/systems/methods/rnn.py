"""RNN: recurrent A2C on the reward alone (RL²-style)."""

from importjax.systems.methods.base import Method


class RNN(Method):
    name = "rnn"
    label = "RNN"
    groups = ("history_encoder", "policy_head", "critic")

    def loss_terms(self, params, hparams, key):
        trajectory = self.collect(self.history_policy, params, key, self.shape.episodes_per_update)
        loss = self.a2c(trajectory, hparams)
        return {"history_policy_gradient": loss.total}, self.info(trajectory, loss)

    def test_policy(self, params, hparams):
        return self.history_policy(params)
