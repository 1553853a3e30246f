"""VariBAD (Zintgraf et al., ICLR 2020): a policy on the posterior q(m | τ:t) of a reward VAE.

- The encoder, a GRU over (s_t, a_{t−1}, r_{t−1}) (`networks.vae.PosteriorEncoder`, of `hidden_size`),
  gives q(m | τ:t) = N(mean_t, diag σ²_t) over m of `latent_dim`; the policy head and the critic read
  (s_t, mean_t, log σ²_t) under a stop-gradient: the RL loss never reaches the encoder.
- The reward decoder p(r | s, a, m) is Bernoulli where the family's rewards are 0 or 1 (the bandit),
  else a unit-variance Normal (`FamilyDefaults.reward_kind`).
- The ELBO of an episode is Σ_t [E_{q(m|τ:t)} log p(r_1..r_T | m) − kl_weight · KL(q(m|τ:t) ‖ q(m|τ:t−1))]
  with q(m | τ:0) = N(0, I), one reparameterised sample of m per t. Each posterior decodes the whole
  episode, past and future (the reference's default, `decode_only_past` false), also where μ changes
  inside it: the latent is a belief over the episode's rewards, and decoding only the segment of the
  current task would need the change times, which are μ's information that VariBAD never reads.
- The VAE trains on the update's own M episodes (the reference keeps a buffer of past trajectories),
  with its own clipped Adam at `vae_lr`; the policy and critic by the harness's A2C (REINFORCE on the
  mazes) on the same episodes, with the same λ_h, λ_c, γ and M as the other methods, at `lr`. Its loss
  is −ELBO / T: the mean of the T ELBO terms (the reference's `vae_avg_elbo_terms`).
"""

import jax
import jax.numpy as jnp
import optax

from importjax.networks import vae
from importjax.systems.losses import episode_mean
from importjax.systems.methods.base import Method, make_optimizer
from importjax.systems.rollout import Policy

VAE_GROUPS = ("vae_encoder", "reward_decoder")


class VariBAD(Method):
    name = "varibad"
    label = "VariBAD"
    groups = (*VAE_GROUPS, "policy_head", "critic")
    value_keys = (*Method.value_keys, "kl_weight", "vae_lr")
    shape_keys = (*Method.shape_keys, "latent_dim")

    def __init__(self, problem, shape, replay=True):
        super().__init__(problem, shape, replay)
        head, image, convolution = problem.action_head, self.networks.image_obs, problem.convolution
        self.vae = {
            "vae_encoder": vae.PosteriorEncoder(
                shape.hidden_size, shape.latent_dim, head, image, convolution
            ),
            "reward_decoder": vae.RewardDecoder(head, image, convolution),
        }

    @property
    def latent_size(self):
        return 2 * self.shape.latent_dim  # the posterior's mean and log-variance

    @property
    def loss_floats_per_step(self):
        """Each step is decoded from every posterior: T decoder activations (both layers, and the output)."""
        return self.problem.num_steps * (sum(vae.DECODER_LAYERS) + 1)

    def init(self, key):
        key_rl, key_vae = jax.random.split(key)
        rl_groups = self.groups[len(VAE_GROUPS) :]
        params = self.networks.init(key_rl, rl_groups, self.latent_size, self.param_groups)
        obs, action = jnp.zeros(self.problem.obs_shape), self.problem.action_head.first_action(1)[0]
        examples = {
            "vae_encoder": (jnp.zeros(self.shape.hidden_size), action, jnp.zeros(()), obs),
            "reward_decoder": (obs, action, jnp.zeros(self.shape.latent_dim)),
        }
        keys = jax.random.split(key_vae, len(VAE_GROUPS))
        return {
            **params,
            **{g: self.vae[g].init(k, *examples[g]) for g, k in zip(VAE_GROUPS, keys, strict=True)},
        }

    def optimizer(self, hparams):
        """The VAE's own clipped Adam at `vae_lr`, the policy's and critic's at `lr`."""
        optimizers = {"vae": make_optimizer(hparams.vae_lr), "rl": make_optimizer(hparams.lr)}
        return optax.multi_transform(
            optimizers, lambda params: {g: "vae" if g in VAE_GROUPS else "rl" for g in params}
        )

    def apply(self, params, group, *args, method=None):
        return self.vae[group].apply(params[group], *args, method=method)

    def belief_policy(self, params) -> Policy:
        """The policy on (s_t, q(m | τ:t)), the encoder's carry its memory."""
        readers = self.encoder(params, False)

        def encode(obs):
            return {
                "vae_encoder": self.apply(params, "vae_encoder", obs, method="embed_state"),
                **readers(obs),
            }

        def memory_input(encoded, prev_action, prev_reward):
            state = encoded["vae_encoder"]
            return self.apply(params, "vae_encoder", state, prev_action, prev_reward, method="memory_input")

        def memory_step(hidden, memory_input):
            return self.apply(params, "vae_encoder", hidden, memory_input, method="step")

        def readout(hidden, encoded, task, key):
            posterior = self.apply(params, "vae_encoder", hidden, method="posterior")
            return self.heads(params, encoded, jax.lax.stop_gradient(posterior), {"posterior": posterior})

        return Policy(
            initial_carry=lambda n: jnp.zeros((n, self.shape.hidden_size)),
            readout=readout,
            encode=encode,
            memory_input=memory_input,
            memory_step=memory_step,
        )

    def elbo(self, params, trajectory, kl_weight, key):
        """Per episode (means over the buffer's): the ELBO, its reward log-likelihood and its KL."""
        posterior = trajectory.extras["posterior"]  # (T, N, 2·latent_dim): q(m | τ:t) for t = 1..T
        previous = jnp.concatenate(
            [vae.prior(posterior.shape[1:-1], self.shape.latent_dim)[None], posterior[:-1]]
        )
        kl = vae.posterior_distribution(posterior).kl_divergence(vae.posterior_distribution(previous))
        mean, log_var = jnp.split(posterior, 2, -1)
        latent = mean + jnp.exp(0.5 * log_var) * jax.random.normal(key, mean.shape)
        features = self.apply(
            params, "reward_decoder", trajectory.obs, trajectory.actions, method="embed_step"
        )
        outputs = self.apply(params, "reward_decoder", features[None], latent[:, None], method="decode")
        log_likelihood = vae.reward_distribution(self.problem.defaults.reward_kind, outputs).log_prob(
            trajectory.rewards
        )  # (T posteriors, T decoded steps, N)
        decoded = jnp.sum(log_likelihood * trajectory.alive, 1)  # each posterior's Σ over the episode
        reward_log_likelihood = episode_mean(decoded, trajectory)
        kl = episode_mean(kl, trajectory)
        return reward_log_likelihood - kl_weight * kl, reward_log_likelihood, kl

    def loss_terms(self, params, hparams, key):
        key_rollout, key_latent = jax.random.split(key)
        trajectory = self.collect(self.belief_policy, params, key_rollout, self.shape.episodes_per_update)
        elbo, reward_log_likelihood, kl = self.elbo(params, trajectory, hparams.kl_weight, key_latent)
        loss = self.a2c(trajectory, hparams)
        terms = {"policy_gradient": loss.total, "negative_elbo": -elbo / self.problem.num_steps}
        info = self.info(trajectory, loss)
        diagnostics = {
            **info.diagnostics,
            "elbo": elbo,
            "reward_log_likelihood": reward_log_likelihood,
            "kl": kl,
        }
        return terms, info._replace(diagnostics=diagnostics)

    def test_policy(self, params, hparams):
        return self.belief_policy(params)
