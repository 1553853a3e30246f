"""Action heads: chosen from the action space; the Gaussian's samples, log-probabilities and clipping."""

import distrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnax.environments import spaces

import envs_jax
from importjax.errors import SweepError
from importjax.networks.actions import Categorical, Gaussian, action_head
from importjax.sweeps.plan import plan
from importjax.sweeps.spec import SweepSpec
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem


def test_the_head_follows_the_action_space():
    assert action_head(spaces.Discrete(5)) == Categorical(5)
    assert action_head(spaces.Box(-2.0, 2.0, (1,))) == Gaussian(1, (-2.0,), (2.0,))
    assert action_head(spaces.Box(jnp.array([-1.0, 0.0]), jnp.array([1.0, 3.0]), (2,))) == Gaussian(
        2, (-1.0, 0.0), (1.0, 3.0)
    )
    with pytest.raises(TypeError, match="allowed: Discrete, or a one-dimensional Box"):
        action_head(spaces.Box(0.0, 1.0, (2, 2)))
    for family in envs_jax.FAMILIES:
        head = make_problem(family).action_head
        assert isinstance(
            head, Gaussian if family in ("pendulum", "halfcheetah-vel", "halfcheetah-dir") else Categorical
        )


def test_gaussian_samples_log_probs_and_clipping():
    head = Gaussian(2, (-1.0, -1.0), (1.0, 1.0))
    outputs = jnp.array([0.5, -0.2, jnp.log(0.3), jnp.log(2.0)])  # mean, then log-std
    samples = jax.vmap(head.sample, in_axes=(0, None))(
        jax.random.split(jax.random.PRNGKey(0), 40000), outputs
    )
    np.testing.assert_allclose(samples.mean(0), [0.5, -0.2], atol=0.03)
    np.testing.assert_allclose(samples.std(0), [0.3, 2.0], rtol=0.02)
    reference = distrax.MultivariateNormalDiag(jnp.array([0.5, -0.2]), jnp.array([0.3, 2.0]))
    action = jnp.array([3.0, -0.4])
    np.testing.assert_allclose(
        head.distribution(outputs).log_prob(action), reference.log_prob(action), rtol=1e-6
    )
    np.testing.assert_allclose(head.distribution(outputs).entropy(), reference.entropy(), rtol=1e-6)
    # The env (and the GRU) get the clipped action; the loss scores the sample itself.
    clipped = np.array([1.0, -0.4], np.float32)
    np.testing.assert_array_equal(head.env_action(action), clipped)
    np.testing.assert_array_equal(head.as_input(action), clipped)
    np.testing.assert_array_equal(head.first_action(3), np.zeros((3, 2)))


def test_a_gaussian_policy_head_starts_at_unit_std_and_acts_in_the_box():
    problem = make_problem("pendulum", {"max_steps_in_episode": 10})
    method = METHODS["import"](problem, problem.shape(hidden_size=8, task_embedding_size=4))
    params = method.init(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(params["policy_head"]["params"]["log_std"], [0.0])
    trajectory = method.collect(method.history_policy, params, jax.random.PRNGKey(1), 4)
    assert trajectory.actions.shape == (10, 4, 1) and trajectory.actions.dtype == jnp.float32
    assert trajectory.policy_outputs.shape == (10, 4, 2)
    np.testing.assert_array_equal(trajectory.policy_outputs[..., 1], 0.0)  # log-std 0: std 1
    assert float(jnp.abs(trajectory.actions).max()) > 0.0
    # The previous actions are the samples (the GRU reads them clipped, `as_input`), zero at the start.
    np.testing.assert_array_equal(trajectory.prev_actions[0], 0.0)
    np.testing.assert_array_equal(trajectory.prev_actions[1:], trajectory.actions[:-1])


def test_init_log_std_sets_where_a_gaussian_policy_starts_and_is_a_grid_key():
    problem = make_problem("pendulum", {"max_steps_in_episode": 10})
    method = METHODS["informed"](
        problem, problem.shape(hidden_size=8, task_embedding_size=4, init_log_std=-1.5)
    )
    params = method.init(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(params["policy_head"]["params"]["log_std"], [-1.5])
    trajectory = method.collect(method.informed_policy, params, jax.random.PRNGKey(1), 4)
    np.testing.assert_array_equal(trajectory.policy_outputs[..., 1], -1.5)  # std e^-1.5 on every step
    # In a grid it is a shape key: one program per value, shown in the labels only when gridded.
    plans = plan(problem, ["import", "rnn"], {"init_log_std": [-1.0, 0.0]})
    assert [g.shape.init_log_std for g in plans["import"].groups] == [-1.0, 0.0]
    assert [c["init_log_std"] for c in plans["rnn"].configs] == [-1.0, 0.0]
    assert "init_log_std" not in plan(problem, ["rnn"], {"lr": [1e-3]})["rnn"].configs[0]
    with pytest.raises(SweepError, match=r"^grid.init_log_std: bandit's actions are discrete"):
        SweepSpec(env="bandit", methods=("rnn",), grid={"init_log_std": [-1.0]})
