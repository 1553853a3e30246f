"""Evaluation as the protocol needs it: the test pool played apart, only at new best validations, changes
no selection, cell, snapshot or validation curve; `test_curve` keeps the test return at every evaluation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import importjax
from importjax.io.report import curves_metric, metrics
from importjax.systems.config import HParams, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem
from importjax.systems.train import Trainer

from tiny import TINY_ENV, tiny_grid

METHODS_APART = ["rnn", "ucb"]  # a learner, and a test-time policy with per-episode draws


def tiny(test_curve):
    return importjax.sweep(
        "bandit", TINY_ENV, methods=METHODS_APART, seeds=2, total_env_steps=1600,
        grid=tiny_grid(METHODS_APART), eval_every=2, eval_episodes=10, evals_per_chunk=3,
        test_curve=test_curve,
    )  # fmt: skip


@pytest.fixture(scope="module")
def both():
    return tiny(False), tiny(True)


def test_the_test_pool_played_apart_changes_no_selection_cell_snapshot_or_validation(both):
    apart, curve = both
    assert apart.summary() == curve.summary()
    for name in METHODS_APART:
        a, c = apart.methods[name], curve.methods[name]
        for field in ("env_steps", "val_return", "valid"):
            np.testing.assert_array_equal(getattr(a, field), getattr(c, field), err_msg=f"{name}.{field}")
        np.testing.assert_array_equal(a.selection().test_at_best_val, c.selection().test_at_best_val)
    for (_, run_a), (_, run_c) in zip(apart.sweep.group_runs, curve.sweep.group_runs, strict=True):
        for leaf_a, leaf_c in zip(
            *(jax.tree.leaves(r.state.best_params) for r in (run_a, run_c)), strict=True
        ):
            np.testing.assert_array_equal(leaf_a, leaf_c)
        np.testing.assert_array_equal(run_a.state.test_at_best, run_c.state.test_at_best)


def test_without_the_test_curve_the_test_return_is_held_at_new_best_validations_only(both):
    apart, curve = both
    learner_a, learner_c = apart.methods["rnn"], curve.methods["rnn"]
    held = np.isfinite(learner_a.test_return)
    assert held.sum() < learner_a.valid.sum()  # most evaluations play no test pool
    assert np.isfinite(curve.methods["rnn"].test_return[learner_c.valid]).all()
    np.testing.assert_array_equal(learner_a.test_return[held], learner_c.test_return[held])
    # Each held value is at a new best validation (the last of its chunk), every seed's best among them.
    best_so_far = np.maximum.accumulate(np.where(learner_a.valid, learner_a.val_return, -np.inf), -1)
    new_best = np.diff(best_so_far, prepend=-np.inf, axis=-1) > 0
    assert (new_best | ~held).all()
    best = np.where(learner_a.valid, learner_a.val_return, -np.inf).argmax(-1)
    assert np.take_along_axis(held, best[..., None], -1).all()
    assert curves_metric(apart.methods) == "val_return" and "test_return" not in metrics(apart.methods)
    assert curves_metric(curve.methods) == "test_return"


@pytest.mark.parametrize(("family", "options"), [("bandit", TINY_ENV), ("cartpole", {"rho": 0.05})])
def test_a_pool_played_alone_is_its_episodes_of_the_joint_evaluation(family, options):
    problem = make_problem(family, options)
    for name in ("ts",) if family == "cartpole" else ("import", "ucb"):  # TS: its Normal belief
        method = METHODS[name](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4))
        trainer = Trainer(method, total_env_steps=100, eval_episodes=6)
        params, key = method.init(jax.random.PRNGKey(0)), jax.random.PRNGKey(3)
        assert trainer.plays_test_apart(params, HParams())
        joint = jax.jit(trainer.evaluation_returns)(params, HParams(), key)
        val = jax.jit(trainer.validation_return)(params, HParams(), key)
        test = jax.jit(trainer.test_return)(params, HParams(), key)
        assert (val, test) == (joint[:6].mean(), joint[6:].mean()), name


def test_a_policy_whose_draws_couple_the_episodes_plays_both_pools_together():
    problem = make_problem("bandit", TINY_ENV)  # TS's Beta belief: a Gamma's retries are shared
    method = METHODS["ts"](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4))
    trainer = Trainer(method, total_env_steps=100, eval_episodes=6)
    assert not trainer.plays_test_apart(method.init(jax.random.PRNGKey(0)), HParams())
    with pytest.raises(ValueError, match="draw_rows"):
        trainer.validation_return(method.init(jax.random.PRNGKey(0)), HParams(), jnp.zeros(2, jnp.uint32))


def test_a_run_made_before_test_curve_resumes_without_it_and_refuses_it(tmp_path):
    from importjax.io.directory import RunDirectory
    from importjax.sweeps.spec import SweepError, SweepSpec

    spec = SweepSpec(env="bandit", env_options=TINY_ENV, methods=("rnn",))
    made_before = {k: v for k, v in spec.to_json().items() if k != "test_curve"}
    run = RunDirectory(tmp_path, made_before, "sweep", spec)
    run.check_options(spec.to_json())
    with pytest.raises(SweepError, match="differs in: test_curve"):
        run.check_options({**spec.to_json(), "test_curve": True})
