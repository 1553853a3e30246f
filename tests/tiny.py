"""The tiny bandit sweep shared by the CLI, reliability and training tests; summary.json's method keys."""

TINY_ENV = {"num_arms": 3, "max_steps_in_episode": 10, "rho": 0.2}
TINY_GRID = {"episodes_per_update": [4], "hidden_size": [8], "task_embedding_size": [4]}


def tiny_grid(methods) -> dict[str, list]:
    """TINY_GRID's keys that one of `methods` reads (a sweep refuses a key no method reads)."""
    from importjax.sweeps.spec import reads
    from importjax.systems.methods import METHODS

    known = [m for m in methods if m in METHODS]
    if len(known) < len(methods):  # an unknown method: its own refusal comes first
        return dict(TINY_GRID)
    return {k: v for k, v in TINY_GRID.items() if any(k in reads(m) for m in known)}


SUMMARY_METHOD_KEYS = {
    "best_config",
    "test_return_mean",
    "test_return_std",
    "val_return_best_mean",
    "diverged_configs",
}


def tiny_cli_args(evals_per_chunk: int = 2) -> list[str]:
    """`importjax sweep` options for the tiny bandit: 2 seeds, an evaluation every 5 updates, quiet."""
    return [
        "--env-option",
        *(f"{key}={value}" for key, value in TINY_ENV.items()),
        "--grid",
        *(f"{key}={values[0]}" for key, values in TINY_GRID.items()),
        *("--seeds", "2", "--eval-every", "5", "--eval-episodes", "10"),
        *("--evals-per-chunk", str(evals_per_chunk), "--quiet"),
    ]
