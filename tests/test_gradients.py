"""Gradient routing contracts: which parameter groups each loss term reaches, and which it never does."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from importjax.systems.config import HParams, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem

SHAPE = Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4, informed_fraction=0.5)


BANDIT = (("num_arms", 3), ("rho", 0.3), ("max_steps_in_episode", 10))
PENDULUM = (("rho", 0.3), ("max_steps_in_episode", 10))  # a continuous problem: the Gaussian head
PROBLEMS = {"bandit": BANDIT, "pendulum": PENDULUM}
DEFAULTS = HParams()


@functools.cache
def term_group_norms(name, family="bandit", options=BANDIT, hparams=DEFAULTS):
    """For every loss term of the method: the L1 norm of its gradient in each parameter group."""
    method = METHODS[name](make_problem(family, dict(options)), SHAPE)
    params = method.init(jax.random.PRNGKey(0))
    jacobian = jax.jit(jax.jacrev(lambda p: method.loss_terms(p, hparams, jax.random.PRNGKey(3))[0]))(params)
    return {
        term: {
            group: float(sum(jnp.abs(leaf).sum() for leaf in jax.tree.leaves(g)))
            for group, g in grads.items()
        }
        for term, grads in jacobian.items()
    }


# (method, term): groups that must receive gradient, groups that must receive exactly none.
HISTORY_PG, INFORMED_PG = "history_policy_gradient", "informed_policy_gradient"
DISTANCE, BELIEF = "embedding_distance", "belief_likelihood"
ROUTING = [
    (
        "import",
        HISTORY_PG,
        {"history_encoder", "history_embedding", "policy_head", "critic"},
        {"task_embedding"},
    ),
    (
        "import",
        INFORMED_PG,
        {"task_embedding", "policy_head", "critic"},
        {"history_encoder", "history_embedding"},
    ),
    (
        "import",
        DISTANCE,
        {"history_encoder", "history_embedding"},
        {"task_embedding", "policy_head", "critic"},
    ),
    ("ti", HISTORY_PG, {"history_encoder", "policy_head", "critic"}, {"belief"}),
    ("ti", BELIEF, {"history_encoder", "belief"}, {"policy_head", "critic"}),
    ("ts", BELIEF, {"history_encoder", "belief"}, {"task_embedding", "policy_head", "critic"}),
    ("ts", INFORMED_PG, {"task_embedding", "policy_head", "critic"}, {"history_encoder", "belief"}),
    ("rnn", HISTORY_PG, {"history_encoder", "policy_head", "critic"}, set()),
    ("informed", INFORMED_PG, {"task_embedding", "policy_head", "critic"}, set()),
]


@pytest.mark.parametrize("family", PROBLEMS)
@pytest.mark.parametrize(("name", "term", "reached", "untouched"), ROUTING)
def test_loss_term_routing(name, term, reached, untouched, family):
    norms = term_group_norms(name, family, PROBLEMS[family])[term]
    assert set(norms) == set(METHODS[name].groups)  # A2C: every group, the critic too
    for group in reached:
        assert norms[group] > 0, f"{name}.{term} must reach {group}"
    for group in untouched:
        assert norms[group] == 0.0, f"{name}.{term} must not reach {group}"


@pytest.mark.parametrize("family", ["cartpole", "maze2d", "cartpole-task", "acrobot", "pendulum"])
def test_belief_routing_every_family(family):
    """TI's auxiliary MLE never reaches the policy head, whatever the family's belief distribution."""
    options = (
        (("rho", 0.2), ("max_steps_in_episode", 20))
        if family != "maze2d"
        else (("max_steps_in_episode", 20),)
    )
    norms = term_group_norms("ti", family, options)[BELIEF]
    assert norms["belief"] > 0 and norms["history_encoder"] > 0
    assert norms["policy_head"] == 0.0 and norms.get("critic", 0.0) == 0.0  # no critic under REINFORCE


def test_critic_loss_reaches_the_critic_only():
    with_critic = term_group_norms("import", hparams=HParams(critic_coef=1.0, entropy_coef=0.0))[HISTORY_PG]
    without = term_group_norms("import", hparams=HParams(critic_coef=0.0, entropy_coef=0.0))[HISTORY_PG]
    assert without["critic"] == 0.0 and with_critic["critic"] > 0
    for group in ("history_encoder", "history_embedding", "policy_head"):
        assert with_critic[group] == pytest.approx(without[group], rel=1e-6)


def test_beta_zero_removes_term_c():
    norms = term_group_norms("import", hparams=HParams(beta=0.0))
    assert all(v == 0.0 for v in norms[DISTANCE].values())


MAZE3D_TINY = (("width", 8), ("height", 6), ("max_steps_in_episode", 12), ("rho", 0.1))


@pytest.mark.parametrize(
    ("name", "family", "options"),
    [
        ("import", "bandit", BANDIT),
        ("ts", "bandit", BANDIT),
        ("ti", "cartpole", (("rho", 0.1),)),
        ("rnn", "acrobot", (("rho", 0.1), ("max_steps_in_episode", 30))),
        ("import", "pendulum", PENDULUM),
        ("ts", "pendulum", PENDULUM),
        ("import", "maze2d", (("max_steps_in_episode", 20),)),
        ("import", "maze3d", MAZE3D_TINY),
        ("ts", "maze3d", MAZE3D_TINY),
    ],
)
def test_replayed_rollouts_give_the_rollouts_own_losses_and_gradients(name, family, options):
    """Training replays stop-gradient rollouts (batched encoding and readout, only the GRU step in
    time): the same losses and gradients as differentiating through the rollout itself."""
    problem = make_problem(family, dict(options))
    params = METHODS[name](problem, SHAPE).init(jax.random.PRNGKey(0))
    key = jax.random.PRNGKey(7)

    def losses_and_grads(replay):
        method = METHODS[name](problem, SHAPE, replay=replay)
        loss = lambda p: sum(method.loss_terms(p, DEFAULTS, key)[0].values())  # noqa: E731
        return jax.jit(jax.value_and_grad(loss))(params)

    (direct_loss, direct_grads), (replay_loss, replay_grads) = losses_and_grads(False), losses_and_grads(True)
    np.testing.assert_allclose(replay_loss, direct_loss, rtol=1e-4, atol=1e-5)
    for a, b in zip(jax.tree.leaves(replay_grads), jax.tree.leaves(direct_grads), strict=True):
        np.testing.assert_allclose(a, b, rtol=2e-3, atol=2e-5)
    assert any(float(jnp.abs(g).sum()) > 0 for g in jax.tree.leaves(replay_grads))


def test_reinforce_carries_no_critic_and_the_algorithm_is_a_setting():
    key = jax.random.PRNGKey(0)
    maze = make_problem("maze2d")
    assert maze.algorithm == "reinforce"  # the paper's choice for the mazes
    params = METHODS["import"](maze, SHAPE).init(key)
    assert "critic" not in params and "policy_head" in params
    with_critic = METHODS["import"](make_problem("maze2d", algorithm="a2c"), SHAPE).init(key)
    assert "critic" in with_critic
    # Dropping the critic leaves every other group's initial parameters as they were.
    for group in params:
        for a, b in zip(jax.tree.leaves(params[group]), jax.tree.leaves(with_critic[group]), strict=True):
            np.testing.assert_array_equal(a, b)


def test_fused_gru_is_flax_gru_cell():
    """The two-product GRU computes flax's GRUCell (six products) given the same weights."""
    import flax.linen as nn

    from importjax.networks.modules import GRU

    hidden, inputs = (
        jax.random.normal(jax.random.PRNGKey(0), (5, 6)),
        jax.random.normal(jax.random.PRNGKey(1), (5, 4)),
    )
    reference = nn.GRUCell(features=6)
    weights = reference.init(jax.random.PRNGKey(2), hidden, inputs)["params"]
    weights = jax.tree.map(lambda w: w + 0.1 * jax.random.normal(jax.random.PRNGKey(3), w.shape), weights)
    gates = ("r", "z", "n")
    fused = {
        "input_projection": {
            "kernel": jnp.concatenate([weights[f"i{g}"]["kernel"] for g in gates], 1),
            "bias": jnp.concatenate([weights[f"i{g}"]["bias"] for g in gates]),
        },
        "hidden_projection": {"kernel": jnp.concatenate([weights[f"h{g}"]["kernel"] for g in gates], 1)},
        "candidate_bias": weights["hn"]["bias"],
    }
    expected, _ = reference.apply({"params": weights}, hidden, inputs)
    got = GRU(6).apply({"params": fused}, hidden, inputs)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("retry_proposals, retry_share", [(4, 0.1), (1, 0.0)])
def test_gamma_sampler_is_exact(retry_proposals, retry_share):
    """The vectorised Gamma sampler (TS's Beta belief) against scipy's CDF. At (1, 0.0) each round of
    the while loop gathers 16 of the ~2,500 rejected elements, so it runs a few hundred rounds."""
    import scipy.stats

    from importjax.networks.sampling import log_gamma_sample

    for concentration in (0.05, 0.3, 1.0, 3.0, 30.0):
        log_samples = log_gamma_sample(
            jax.random.PRNGKey(3), jnp.full((50_000,), concentration), retry_proposals, retry_share
        )
        samples = np.exp(np.asarray(log_samples, np.float64))  # float32 would underflow at small α
        assert scipy.stats.kstest(samples, scipy.stats.gamma(concentration).cdf).pvalue > 1e-3


def test_gamma_sampler_keeps_the_shape_and_each_elements_concentration():
    """Elements of different α in one call (as the Beta's two Gammas are) each follow their own α."""
    import scipy.stats

    from importjax.networks.sampling import log_gamma_sample

    concentration = jnp.broadcast_to(jnp.array([[0.2], [5.0]]), (2, 40_000))
    samples = np.exp(np.asarray(log_gamma_sample(jax.random.PRNGKey(1), concentration), np.float64))
    assert samples.shape == (2, 40_000)
    for row, alpha in zip(samples, (0.2, 5.0), strict=True):
        assert scipy.stats.kstest(row, scipy.stats.gamma(alpha).cdf).pvalue > 1e-3


def test_beta_belief_samples_the_beta_distribution():
    import scipy.stats

    from importjax.networks.sampling import Beta

    a, b = jnp.array([0.5, 2.0, 8.0]), jnp.array([3.0, 2.0, 1.5])
    samples = np.asarray(Beta(a, b).sample(seed=jax.random.PRNGKey(0), sample_shape=100_000), np.float64)
    assert samples.min() >= 0 and samples.max() <= 1
    for column, alpha, beta in zip(samples.T, np.asarray(a), np.asarray(b), strict=True):
        assert scipy.stats.kstest(column, scipy.stats.beta(alpha, beta).cdf).pvalue > 1e-3


@functools.cache
def log_std_gradients(name: str) -> dict[str, float]:
    """Per loss term of `name` on the pendulum, the L1 norm of its gradient in the policy's log-std."""
    method = METHODS[name](make_problem("pendulum", dict(PENDULUM)), SHAPE)
    params = method.init(jax.random.PRNGKey(0))
    jacobian = jax.jit(jax.jacrev(lambda p: method.loss_terms(p, DEFAULTS, jax.random.PRNGKey(3))[0]))(params)
    return {term: float(jnp.abs(g["policy_head"]["params"]["log_std"]).sum()) for term, g in jacobian.items()}


def test_the_gaussian_log_std_is_trained_by_the_policy_gradients_only():
    import_terms, ti_terms = log_std_gradients("import"), log_std_gradients("ti")
    assert import_terms[HISTORY_PG] > 0 and import_terms[INFORMED_PG] > 0
    assert import_terms[DISTANCE] == 0.0 and ti_terms[BELIEF] == 0.0
