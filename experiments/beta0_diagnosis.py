"""Why IMPORT(β=0) collapses on the bandits: its policies' entropy and its embeddings over training.

    python experiments/beta0_diagnosis.py [--arms 5] [--mu-max 0.9] [--env-steps 3000000]
        [--every 250000] [--seeds 2] [--runs rnn import-b0 import import-b0:entropy_coef=0.1]

Each run is a method with the quick grid's configuration (M = 4, η = 3e-3, the sweep's defaults), or with
the overrides after its colon (`name:key=value,key=value`, value keys only). Every `--every` env steps it
prints one JSON line per run with, on 100 test-split episodes of π_H:
- `test_return`, and `history_entropy`, the mean entropy of π_H's action distribution (nats; the
  uniform policy's is log K), and `history_argmax_share`, how often π_H's most likely action is its most
  common one across all steps (1: a policy that ignores the history and always favours one arm);
- `latent_abs` and `latent_saturated`: mean |latent| of the head's input and the share of its units
  with |x| > 0.99 (tanh saturation; z_t for RNN, f_H for IMPORT);
and, for IMPORT, on 100 train-split episodes of π_μ: `informed_return` and `informed_entropy`.
Runs of one method and shape are vmapped over seeds; every run is the project's Trainer, unchanged.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

from envs_jax.core import TEST
from importjax.systems.config import HParams
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem
from importjax.systems.rollout import evaluation_rollout, rollout
from importjax.systems.train import Trainer

EPISODES = 100


def parse_run(text: str) -> tuple[str, dict[str, float]]:
    name, _, overrides = text.partition(":")
    values = dict(item.split("=") for item in overrides.split(",") if item)
    return name, {k: float(v) for k, v in values.items()}


def diagnostics(trainer: Trainer, params, hparams: HParams, key: jax.Array) -> dict[str, jax.Array]:
    method = trainer.method
    problem = method.problem
    head = problem.action_head
    key_history, key_informed = jax.random.split(key)
    history = evaluation_rollout(
        problem.env,
        problem.env_params.replace(split=jnp.full((EPISODES,), TEST)),
        method.test_policy(params, hparams),
        key_history,
        EPISODES,
        problem.num_steps,
    )
    policy = head.distribution(history.policy_outputs)
    favourite = jnp.argmax(history.policy_outputs, -1)
    counts = jnp.bincount(favourite.reshape(-1), length=history.policy_outputs.shape[-1])
    latent = history.extras["latent"]
    out = {
        "test_return": history.episode_returns().mean(),
        "history_entropy": policy.entropy().mean(),
        "history_argmax_share": counts.max() / favourite.size,
        "latent_abs": jnp.abs(latent).mean(),
        "latent_saturated": (jnp.abs(latent) > 0.99).mean(),
    }
    if "task_embedding" in method.groups:
        informed = rollout(
            problem.env,
            problem.env_params,
            method.informed_policy(params),
            key_informed,
            EPISODES,
            problem.num_steps,
        )
        out["informed_return"] = informed.episode_returns().mean()
        out["informed_entropy"] = head.distribution(informed.policy_outputs).entropy().mean()
    return out


def probe_over_training(trainer: Trainer, hparams: HParams, seeds: int, every: int, label: str) -> None:
    """Train `seeds` runs of `trainer` side by side, printing their diagnostics every `every` env steps."""
    batch = jax.tree.map(lambda x: jnp.full((seeds,), x, jnp.float32), hparams)
    state = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), seeds), batch)
    shape, num_steps = trainer.method.shape, trainer.method.problem.num_steps
    updates_per_block = max(1, round(every / (shape.episodes_per_update * num_steps)))

    def updates(state, hparams):
        return jax.lax.scan(lambda s, _: (trainer.update(s, hparams), None), state, None, updates_per_block)[
            0
        ]

    @jax.jit
    def block(state, batch):
        state = jax.vmap(updates)(state, batch)
        probe = jax.vmap(lambda *args: diagnostics(trainer, *args))(state.params, batch, state.eval_key)
        return state, probe

    start = time.perf_counter()
    while True:
        state, probe = block(state, batch)
        row = {"run": label, "env_steps": int(state.env_steps[0])}
        row |= {k: [round(float(x), 3) for x in v] for k, v in probe.items()}
        row["wall_s"] = round(time.perf_counter() - start, 1)
        print(json.dumps(row), flush=True)
        if int(state.env_steps.min()) >= trainer.total_env_steps:
            return


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", type=int, default=5)
    parser.add_argument("--mu-max", type=float, default=0.9)
    parser.add_argument("--env-steps", type=int, default=3_000_000)
    parser.add_argument("--every", type=int, default=250_000)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--runs", nargs="+", default=["rnn", "import-b0", "import"])
    args = parser.parse_args()
    options = {"num_arms": args.arms, "mu_max": args.mu_max, "mu_min": 0.1, "rho": 0.05}
    problem = make_problem("bandit", options)
    shape = problem.shape(episodes_per_update=4, informed_fraction=0.5)
    for text in args.runs:
        name, overrides = parse_run(text)
        method = METHODS[name](problem, shape)
        hparams = HParams(**{**overrides, **method.fixed_values})
        probe_over_training(Trainer(method, args.env_steps), hparams, args.seeds, args.every, text)


if __name__ == "__main__":
    main()
