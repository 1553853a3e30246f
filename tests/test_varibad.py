"""VariBAD: gradient routing, its posterior's KL and prior, the ELBO's likelihood, vmapped == alone."""

import distrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_gradients import BANDIT, PENDULUM, term_group_norms
from test_training import records, tiny_sweep

import importjax
from envs_jax.core import TEST
from importjax.errors import SweepError
from importjax.networks import vae
from importjax.sweeps.spec import reads
from importjax.systems.config import HParams, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem
from importjax.systems.rollout import Policy, StepOutput, replay, rollout

ENCODER, POLICY = {"vae_encoder", "reward_decoder"}, {"policy_head", "critic"}


@pytest.mark.parametrize(("family", "options"), [("bandit", BANDIT), ("pendulum", PENDULUM)])
def test_rl_loss_reaches_no_encoder_and_elbo_no_policy(family, options):
    norms = term_group_norms("varibad", family, options)
    assert set(norms["policy_gradient"]) == ENCODER | POLICY
    for group in POLICY:
        assert norms["policy_gradient"][group] > 0 and norms["negative_elbo"][group] == 0.0
    for group in ENCODER:
        assert norms["negative_elbo"][group] > 0 and norms["policy_gradient"][group] == 0.0


def test_kl_of_a_posterior_with_itself_is_zero_and_the_prior_is_standard():
    posterior = jax.random.normal(jax.random.PRNGKey(0), (7, 2 * 5))
    q = vae.posterior_distribution(posterior)
    np.testing.assert_allclose(q.kl_divergence(q), 0.0, atol=1e-6)
    prior = vae.posterior_distribution(vae.prior((7,), 5))
    np.testing.assert_array_equal(prior.mean(), 0.0)
    np.testing.assert_array_equal(prior.stddev(), 1.0)
    assert float(jnp.min(q.kl_divergence(prior))) > 0  # a posterior that moved is away from it


def method_and_episodes(family, options):
    method = METHODS["varibad"](
        make_problem(family, dict(options)),
        Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=3),
    )
    params = method.init(jax.random.PRNGKey(0))
    trajectory = method.collect(method.belief_policy, params, jax.random.PRNGKey(1), 3)
    return method, params, trajectory


@pytest.mark.parametrize(
    ("family", "options", "kind"), [("bandit", BANDIT, "Bernoulli"), ("pendulum", PENDULUM, "Normal")]
)
def test_elbo_is_distraxs_likelihood_and_kl_step_by_step(family, options, kind):
    method, params, trajectory = method_and_episodes(family, options)
    assert method.problem.defaults.reward_kind == kind
    key = jax.random.PRNGKey(2)
    elbo, log_likelihood, kl = method.elbo(params, trajectory, 0.5, key)
    posterior = trajectory.extras["posterior"]
    mean, log_var = jnp.split(posterior, 2, -1)
    latent = mean + jnp.exp(0.5 * log_var) * jax.random.normal(key, mean.shape)
    num_steps, num_episodes = trajectory.alive.shape
    expected_ll = expected_kl = 0.0
    previous = distrax.MultivariateNormalDiag(jnp.zeros_like(mean[0]), jnp.ones_like(mean[0]))  # q(m | τ:0)
    for t in range(num_steps):
        q = distrax.MultivariateNormalDiag(mean[t], jnp.exp(0.5 * log_var[t]))
        expected_kl += jnp.sum(q.kl_divergence(previous) * trajectory.alive[t])
        previous = q
        for j in range(num_steps):  # every step of the episode, past and future, from q(m | τ:t)
            output = method.vae["reward_decoder"].apply(
                params["reward_decoder"], trajectory.obs[j], trajectory.actions[j], latent[t]
            )
            likelihood = (
                distrax.Bernoulli(logits=output) if kind == "Bernoulli" else distrax.Normal(output, 1.0)
            )
            step_ll = likelihood.log_prob(trajectory.rewards[j]) * trajectory.alive[j] * trajectory.alive[t]
            expected_ll += jnp.sum(step_ll)
    np.testing.assert_allclose(log_likelihood, expected_ll / num_episodes, rtol=1e-5)
    np.testing.assert_allclose(kl, expected_kl / num_episodes, rtol=1e-5)
    np.testing.assert_allclose(elbo, log_likelihood - 0.5 * kl, rtol=1e-6)


def test_policy_reads_the_posterior_the_encoder_gives_from_rewards():
    method, params, trajectory = method_and_episodes("bandit", BANDIT)
    # A replay gives the rollout's posteriors; with other previous rewards they change after step 0.
    other = trajectory._replace(rewards=1.0 - trajectory.rewards)
    posterior = replay(method.belief_policy(params), trajectory).extras["posterior"]
    np.testing.assert_allclose(posterior, trajectory.extras["posterior"], rtol=1e-5, atol=1e-6)
    changed = replay(method.belief_policy(params), other).extras["posterior"]
    np.testing.assert_allclose(changed[0], posterior[0], rtol=1e-6)  # r_0 is 0 at the first step
    assert not np.allclose(changed[1:], posterior[1:])


def test_varibad_run_inside_a_sweep_equals_the_run_alone():
    grid_sweep = tiny_sweep(("varibad",), grid={"kl_weight": [1.0, 0.1]}, total_env_steps=800)
    alone = tiny_sweep(("varibad",), grid={"kl_weight": [1.0]}, total_env_steps=800)
    for a, b in zip(records(grid_sweep, "varibad"), records(alone, "varibad"), strict=True):
        np.testing.assert_allclose(a[0], b[0], rtol=1e-5)
    diagnostics = grid_sweep.methods["varibad"].diagnostics
    assert {"elbo", "reward_log_likelihood", "kl", "negative_elbo", "policy_gradient"} <= set(diagnostics)
    assert not np.allclose(diagnostics["kl"][0], diagnostics["kl"][1])  # the KL weight changes training
    assert np.all(np.isfinite(diagnostics["elbo"])) and np.all(np.asarray(diagnostics["kl"]) >= 0)


def test_varibad_keys_are_refused_under_other_methods():
    assert {"kl_weight", "vae_lr", "latent_dim"} <= reads("varibad")
    assert not any(
        k in reads(m) for k in ("kl_weight", "vae_lr", "latent_dim") for m in METHODS if m != "varibad"
    )
    with pytest.raises(SweepError, match="kl_weight"):
        tiny_sweep(("import",), grid={"kl_weight": [0.1]})
    assert HParams().kl_weight == 1.0


@pytest.mark.slow
def test_varibad_beats_a_uniform_policy_on_the_bandit():
    # K = 5, T = 20, 2·10⁵ steps, vae_lr 3·10⁻³: measured 11.15 (0.54) over 2 seeds; uniform ≈ 5.2.
    env = {"num_arms": 5, "mu_max": 0.9, "mu_min": 0.1, "rho": 0.0, "max_steps_in_episode": 20}
    result = importjax.sweep(
        "bandit", env, methods=["varibad"], seeds=2, total_env_steps=200_000, grid={"vae_lr": [3e-3]}
    )
    varibad = result.summary()["methods"]["varibad"]
    problem = make_problem("bandit", env)
    n = 100
    uniform = Policy(
        initial_carry=lambda n: (),
        readout=lambda carry, obs, task, key: StepOutput(
            jnp.zeros((obs.shape[0], 5)), jnp.zeros(obs.shape[0])
        ),
    )
    params = problem.env_params.replace(split=jnp.full((n,), TEST))
    random_return = (
        rollout(problem.env, params, uniform, jax.random.PRNGKey(0), n, 20).episode_returns().mean()
    )
    assert varibad["test_return_mean"] > float(random_return) + 3.0, (varibad, float(random_return))
