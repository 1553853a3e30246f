"""The training run: vmapped == alone, determinism, memory resets, env-step accounting, selection."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import importjax
from importjax.systems.config import HParams, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem

from tiny import SUMMARY_METHOD_KEYS, TINY_ENV, TINY_GRID, tiny_grid


def tiny_sweep(methods=("import",), seeds=2, grid=None, **kwargs):
    return importjax.sweep(
        "bandit",
        TINY_ENV,
        methods=list(methods),
        seeds=seeds,
        total_env_steps=kwargs.pop("total_env_steps", 2000),
        grid={**tiny_grid(methods), **(grid or {})},
        eval_every=kwargs.pop("eval_every", 5),
        eval_episodes=kwargs.pop("eval_episodes", 10),
        evals_per_chunk=kwargs.pop("evals_per_chunk", 2),
        **kwargs,
    )


def records(result, method):
    r = result.methods[method]
    return r.env_steps, r.val_return, r.test_return, r.valid


def test_run_inside_a_sweep_equals_the_run_alone():
    # The grid's first configuration (η = 10⁻³, not the default) and every seed, against a sweep of it alone.
    grid_sweep = tiny_sweep(seeds=2, grid={"lr": [1e-3, 3e-3], "entropy_coef": [0.05]})
    alone = tiny_sweep(seeds=2, grid={"lr": [1e-3], "entropy_coef": [0.05]})
    for a, b in zip(records(grid_sweep, "import"), records(alone, "import"), strict=True):
        np.testing.assert_allclose(a[0], b[0], rtol=1e-5)
    val_return = grid_sweep.methods["import"].val_return
    assert not np.allclose(val_return[0], val_return[1])  # the two learning rates train differently
    assert not np.allclose(val_return[0, 0], val_return[0, 1])  # and so do the two seeds


def test_same_seed_same_result():
    first, second = tiny_sweep(), tiny_sweep()
    for a, b in zip(records(first, "import"), records(second, "import"), strict=True):
        np.testing.assert_array_equal(a, b)
    assert first.summary() == second.summary()


def test_budget_counts_informed_steps_and_stops_training():
    # T = 10, M = 4 (2 history + 2 informed episodes): 40 env steps per update, π_μ's included, so
    # an evaluation every 5 updates comes every 200 env steps; one chunk holds 3 evaluations.
    result = tiny_sweep(total_env_steps=400, evals_per_chunk=3)
    steps, _, _, valid = records(result, "import")
    np.testing.assert_array_equal(steps, np.broadcast_to([200, 400, 400], steps.shape))
    # The third period starts over budget: the run no longer trains and its evaluation does not count.
    np.testing.assert_array_equal(valid, np.broadcast_to([True, True, False], valid.shape))


def test_cartpole_env_steps_are_the_alive_steps_of_both_buffers():
    problem = make_problem("cartpole", {"rho": 0.1})
    method = METHODS["import"](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=6))
    params = method.init(jax.random.PRNGKey(0))
    key = jax.random.PRNGKey(5)
    _, info = method.loss_terms(params, HParams(), key)
    counted = info.env_steps
    history, informed = method.collect_together(
        [(method.history_policy, 3), (method.informed_policy, 3)], params, key
    )
    assert history.num_episodes == informed.num_episodes == 3
    assert int(counted) == int(history.alive.sum() + informed.alive.sum())
    assert int(counted) < 6 * problem.num_steps  # random policies drop the pole early


def test_memory_resets_at_episode_start_only_not_at_task_changes():
    problem = make_problem("bandit", {"num_arms": 3, "rho": 0.5, "max_steps_in_episode": 30})
    shape = Shape(hidden_size=8, task_embedding_size=8, episodes_per_update=4)
    method = METHODS["rnn"](problem, shape, replay=False)  # the memory of the rollout that acted
    params = method.init(jax.random.PRNGKey(0))
    trajectory = method.collect(method.history_policy, params, jax.random.PRNGKey(1), 4)
    changed = jnp.any(trajectory.tasks[1:] != trajectory.tasks[:-1], -1)
    assert int(changed.sum()) > 10  # many task changes inside the episodes

    # Recompute z_t by the GRU recurrence from zeros: equal at every step, so no reset happened.
    def recurrence(hidden, step):
        prev_action, obs = step
        state_embedding = method.networks.embed_state(params, "history_encoder", obs)
        memory_input = method.networks.history_input(params, prev_action, state_embedding)
        hidden = method.networks.history_step(params, hidden, memory_input)
        return hidden, hidden

    _, expected = jax.lax.scan(recurrence, jnp.zeros((4, 8)), (trajectory.prev_actions, trajectory.obs))
    np.testing.assert_allclose(trajectory.extras["history"], expected, rtol=1e-5, atol=1e-6)
    assert np.all(trajectory.prev_actions[0] == -1)  # an episode starts with no previous action
    # A fresh episode (the next rollout) starts from a zero memory again.
    assert np.all(method.history_policy(params).initial_carry(4) == 0)


def test_hidden_state_at_episode_start_does_not_depend_on_the_previous_episode():
    problem = make_problem("bandit", TINY_ENV)
    method = METHODS["rnn"](problem, Shape(hidden_size=8, task_embedding_size=8, episodes_per_update=2))
    params = method.init(jax.random.PRNGKey(0))
    a = method.collect(method.history_policy, params, jax.random.PRNGKey(1), 2)
    b = method.collect(method.history_policy, params, jax.random.PRNGKey(2), 2)
    # First observation of every episode is the reset observation (reward 0): equal first memories.
    np.testing.assert_allclose(a.extras["history"][0], b.extras["history"][0])


def test_carry_best_snapshot_matches_selection_from_records():
    result = tiny_sweep(seeds=2, total_env_steps=1200)
    sel = result.methods["import"].selection()
    r = result.methods["import"]
    best = np.where(r.valid, r.val_return, -np.inf).max(-1)
    np.testing.assert_allclose(sel.best_val, best)
    summary = result.summary()["methods"]["import"]
    assert summary["val_return_best_mean"] == pytest.approx(best.mean())
    # The snapshot kept in the compiled carry is the one the records select, with its test score.
    ((_, run),) = result.sweep.group_runs
    np.testing.assert_allclose(np.asarray(run.state.best_val)[: best.size], best.ravel())
    np.testing.assert_allclose(np.asarray(run.state.test_at_best)[: best.size], sel.test_at_best_val.ravel())


def test_ucb_beats_uniform_play_on_validation_tasks():
    result = importjax.sweep(
        "bandit", {"num_arms": 5}, methods=["ucb", "sw-ucb"], seeds=2, total_env_steps=1, eval_episodes=50
    )
    summary = result.summary()["methods"]
    # Uniform play earns about 100 * (0.9 + 4 * 0.05) / 5 = 22; UCB tuned on validation about 64.
    assert summary["ucb"]["test_return_mean"] > 55
    assert summary["sw-ucb"]["test_return_mean"] > 50
    assert set(summary["sw-ucb"]["best_config"]) == {"ucb_c", "window"}


def test_import_b0_trains_with_beta_zero_whatever_the_grid():
    from importjax.sweeps.plan import method_configs

    configs = method_configs(METHODS["import-b0"], make_problem("bandit"), {"beta": [1.0, 0.1]})
    assert [c.values["beta"] for c in configs] == [0.0]
    assert [
        c.values["beta"]
        for c in method_configs(METHODS["import"], make_problem("bandit"), {"beta": [1.0, 0.1]})
    ] == [1.0, 0.1]


def test_summary_schema():
    summary = tiny_sweep(methods=("import", "import-b0", "rnn")).summary()
    assert summary["schema"] == 1 and summary["num_seeds"] == 2 and summary["total_env_steps"] == 2000
    assert summary["env"] == {"name": "bandit", **TINY_ENV}
    for method in ("import", "import-b0", "rnn"):
        entry = summary["methods"][method]
        assert set(entry) == SUMMARY_METHOD_KEYS
    assert summary["methods"]["import-b0"]["best_config"].get("beta") is None
    assert "beta" in summary["methods"]["import"]["best_config"]


def test_chunk_compiles_once_and_settings_differing_in_values_lower_to_the_same_program():
    def lowered_chunks(mu_max):
        spec = importjax.SweepSpec(
            "bandit",
            {**TINY_ENV, "mu_max": mu_max},
            ["import"],
            seeds=1,
            total_env_steps=2000,
            grid=TINY_GRID,
            eval_every=5,
            eval_episodes=10,
            evals_per_chunk=2,
        )
        ((_, run),) = importjax.Sweep.create(spec).group_runs
        run.start()
        first = run.lower().as_text()
        run.step()
        return first, run.lower().as_text()

    # init's state has the types chunk returns: the chunk after init is the chunk after a chunk.
    first, later = lowered_chunks(0.9)
    assert first == later
    # μ_max is an argument of the program, not a constant in it: one compilation serves both settings.
    assert lowered_chunks(0.5) == (first, later)


def test_l_step_returns_are_a_grid_key_shown_only_when_named():
    # One method: the plan shows the key, and the shared losses read it, for every method alike.
    with_l = tiny_sweep(methods=("rnn",), grid={"return_steps": [5]}, total_env_steps=800)
    without = tiny_sweep(methods=("rnn",), total_env_steps=800)
    assert with_l.summary()["methods"]["rnn"]["best_config"]["return_steps"] == 5
    assert "return_steps" not in without.summary()["methods"]["rnn"]["best_config"]
    # 5-step returns bootstrap with the critic: the runs differ from Monte-Carlo ones.
    assert not np.array_equal(with_l.methods["rnn"].val_return, without.methods["rnn"].val_return)


def test_seeds_of_a_larger_sweep_are_the_smaller_sweeps_and_first_seed_gives_fresh_ones():
    small, large = tiny_sweep(seeds=2), tiny_sweep(seeds=4)
    fresh = tiny_sweep(seeds=2, first_seed=2)
    for a, b, c in zip(
        records(small, "import"), records(large, "import"), records(fresh, "import"), strict=True
    ):
        np.testing.assert_array_equal(a, b[:, :2])  # seeds 0-1 of a 4-seed sweep: the 2-seed sweep's bits
        np.testing.assert_array_equal(c, b[:, 2:])  # seeds 2-3: what first_seed = 2 trains
    assert not np.array_equal(small.methods["import"].val_return, fresh.methods["import"].val_return)


def test_runs_from_first_seed_share_no_key_with_the_seeds_before_it():
    from importjax.sweeps.sweep import Sweep

    def run_keys(first_seed):
        spec = importjax.SweepSpec("bandit", TINY_ENV, ("import",), seeds=3, first_seed=first_seed)
        (run,) = Sweep.create(spec).runs["import"]
        return {tuple(np.asarray(k)) for key in run.keys for k in jax.random.split(key, 3)} | {
            tuple(k) for k in run.keys
        }  # each run's key and the init, evaluation and training keys split from it

    assert not run_keys(0) & run_keys(3)
    assert len(run_keys(0)) == 12


def test_the_informed_diagnostic_draws_no_key_the_tested_policy_draws(monkeypatch):
    from importjax.systems import train

    def drawn(key, num_envs, num_steps):
        """A rollout's keys (`rollout_together`): its own, its reset/steps/final keys, each episode's
        reset key, each step's key and that step's act/sample/env keys."""
        reset, steps, final = jax.random.split(key, 3)
        per_step = jax.random.split(steps, num_steps)
        keys = [key[None], jnp.stack([reset, steps, final]), jax.random.split(reset, num_envs), per_step]
        keys.append(jax.vmap(lambda k: jax.random.split(k, 3))(per_step).reshape(-1, 2))
        return {tuple(map(int, k)) for k in np.asarray(jnp.concatenate(keys))}

    rollouts = []

    def recorded(env, env_params, policy, key, num_envs, num_steps, rows=None):  # the keys only
        rollouts.append(drawn(key, num_envs, num_steps))
        return SimpleNamespace(episode_returns=lambda: jnp.zeros(num_envs))

    monkeypatch.setattr(train, "evaluation_rollout", recorded)
    problem = make_problem("bandit", TINY_ENV)
    method = METHODS["import"](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4))
    trainer = train.Trainer(method, 1000, 1, eval_episodes=10)
    for seed in range(3):
        rollouts.clear()
        state = trainer.init(jax.random.PRNGKey(seed), HParams())
        trainer.evaluation(state, HParams(), jnp.asarray(True), {})
        tested, informed = rollouts  # the test-time policy's evaluation, then π_μ's diagnostic
        assert len(informed) == 1 + 3 + 10 + 10 + 30
        assert not tested & informed
