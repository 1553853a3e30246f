"""Learning tests: the methods reach the paper's level at small budgets (slow: `pytest -m slow`).

Budgets are the smallest found to pass with a margin on CPU (3 seeds, the sweep's default
evaluation: 100 validation and 100 test tasks, ~40 evaluations a run, best-validation selection).
Runs are chaotic: a run's numbers move slightly with what else shares its vmapped batch, so the
thresholds keep a margin over the values measured when the budgets were chosen (noted below).
"""

import pytest

import importjax

pytestmark = pytest.mark.slow

BANDIT = {"num_arms": 5, "mu_max": 0.9, "mu_min": 0.1, "rho": 0.05}


def summary_of(env, options, methods, total_env_steps, grid=None):
    result = importjax.sweep(
        env, options, methods=list(methods), seeds=3, total_env_steps=total_env_steps, grid=grid
    )
    return result.summary()["methods"]


def test_informed_policy_balances_cartpole():
    # Measured at 5e6 steps with entropy 1e-3: lr 3e-3 gives 95.8, 95.8, 96.3 over the seeds; lr 1e-2
    # (used here until 8a312c8, whose code gives the same) 95.8, 96.8, 37.7: one seed collapses.
    methods = summary_of(
        "cartpole", {"rho": 0.05}, ["informed"], 5_000_000, {"lr": [3e-3], "entropy_coef": [1e-3]}
    )
    informed = methods["informed"]
    assert not informed["diverged_configs"]
    assert informed["test_return_mean"] >= 95.0, informed


def test_import_beats_rnn_on_the_bandit_at_a_small_budget():
    # Measured at 3e5 steps: IMPORT 64.49 (1.37), RNN 43.31 (3.85); at 2e5: 46.92 vs 33.34.
    methods = summary_of("bandit", BANDIT, ["import", "rnn"], 300_000)
    assert methods["import"]["test_return_mean"] > methods["rnn"]["test_return_mean"] + 5.0, methods


def test_import_reaches_60_on_the_bandit():
    # Measured: 70.42 (0.15) at 5e5 steps (paper, Table 1: 73.13 after 4e7); 64.49 at 3e5.
    methods = summary_of("bandit", BANDIT, ["import"], 500_000)
    assert methods["import"]["test_return_mean"] >= 60.0, methods
