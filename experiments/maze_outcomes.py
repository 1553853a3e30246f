"""How maze episodes end, per method: right goal, wrong goal, or time out, and how often the sign is seen.

    python -m experiments.maze_outcomes RUN_DIR [--episodes 1000] [--policy informed] [--per-seed]

RUN_DIR is a maze2d/maze3d run directory (a `sweep`, or one setting of a `reproduce`), finished or not:
the latest checkpoint is read and each run's best-validation parameters act on test episodes with the
method's test-time policy. A return of 0 can mean "never reaches a goal" or "reaches a goal, the wrong
one half the time"; this tells them apart. Prints a Markdown table (mean over the runs of each method's
selected configuration) and writes it to RUN_DIR/outcomes.md.

`--policy informed` instead lets the informed policy π_μ of each method that has one (IMPORT, TS, the
oracle; it is told μ) act with the runs' latest parameters, and writes RUN_DIR/outcomes-informed.md:
whether the part of IMPORT that sees μ has learnt the maze when π_H has not. `--per-seed` adds a row per
seed under each method's mean, for when a mean of 0.3 is one seed that solves the maze and two that do not.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from envs_jax.core import TEST
from importjax.io.directory import RunDirectory
from importjax.io.files import write_atomic
from importjax.io.report import method_label
from importjax.io.runner import results_so_far
from importjax.systems.rollout import rollout


def outcomes(run, episodes: int, informed: bool = False) -> np.ndarray:
    """(runs, 4): fractions of right goal, wrong goal, time out, and of episodes that saw the sign."""
    problem = run.trainer.method.problem
    method = run.trainer.method
    image = method.networks.image_obs

    def one_run(params, hparams, key):
        policy = method.informed_policy(params) if informed else method.test_policy(params, hparams)
        trajectory = rollout(
            problem.env,
            problem.env_params.replace(split=TEST),
            policy,
            key,
            episodes,
            problem.num_steps,
        )
        returns = trajectory.episode_returns()
        sign = trajectory.obs[..., 3] if image else trajectory.obs[..., -1]
        sign = jnp.abs(sign.reshape(*sign.shape[:2], -1)).max(-1) > 0  # (T, N)
        saw_sign = jnp.any(sign & trajectory.alive, axis=0)
        return jnp.stack([returns > 0, returns < 0, returns == 0, saw_sign]).mean(1)

    keys = jax.random.split(jax.random.PRNGKey(TEST), run.state.key.shape[0])
    params = run.state.params if informed else run.state.best_params
    return np.asarray(jax.jit(jax.vmap(one_run))(params, run.hparams, keys))


def outcome_row(label: str, fractions: np.ndarray, runs: int) -> str:
    """One Markdown row: the four fractions as percentages, and how many runs they average."""
    cells = " | ".join(f"{100 * m:.0f} %" for m in fractions)
    return f"| {label} | {cells} | {runs} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--policy", choices=["test", "informed"], default="test")
    parser.add_argument("--per-seed", action="store_true", help="a row per seed under each method's mean")
    args = parser.parse_args()
    result = results_so_far(RunDirectory.load(args.run_dir))
    if result is None:
        raise SystemExit(f"maze_outcomes.py: error: {args.run_dir} holds no checkpoint")
    sweep = result.sweep
    rows = [
        "| method | right goal | wrong goal | time out | saw the sign | runs |",
        "|---|---|---|---|---|---|",
    ]
    informed = args.policy == "informed"
    for name, run in sweep.group_runs:
        if informed and "task_embedding" not in run.trainer.method.groups:
            continue  # no informed policy
        best = result.methods[name].selection().best_config
        if best not in run.group.config_indices:
            continue  # this group holds other configurations than the selected one
        first = run.group.config_indices.index(best) * run.num_seeds
        fractions = outcomes(run, args.episodes, informed)[first : first + run.num_seeds]
        rows.append(outcome_row(method_label(name), fractions.mean(0), run.num_seeds))
        if args.per_seed:
            rows += [outcome_row(f"seed {seed}", row, 1) for seed, row in enumerate(fractions)]
    table = "\n".join(rows) + "\n"
    write_atomic(args.run_dir / ("outcomes-informed.md" if informed else "outcomes.md"), table)
    print(table)


if __name__ == "__main__":
    main()
