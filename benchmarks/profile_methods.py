"""Where each method's time goes at a paper table's shape: its compiled parts, each timed alone.

    python -m benchmarks.profile_methods [--setting 1] [--methods ts rnn ti] [--repeats 3]
runs one setting of Table 1 as `importjax reproduce table1` would (the quick grid: M = 4, one
configuration, 3 seeds vmapped) and prints one JSON line per method: the best-of-`--repeats` seconds of
each part, compiled alone and vmapped over the group's runs — `updates` (the `eval_every` updates of one
evaluation period: rollouts, losses, Adam), `evaluation` (the test-time policy on the validation and
test pools in one rollout, as `test_curve` plays them), `validation` (the validation pool alone, as an
evaluation plays it without `test_curve`, where the policy's draws are per episode), `informed` (π_μ's
validation diagnostic, for the methods that report it) — each part's share of a period that plays the
test pool at every evaluation, and the training env steps per second of a period of either protocol.
"""

from __future__ import annotations

import argparse
import json
import time

import jax

import importjax
from importjax.paper.presets import PRESETS
from importjax.sweeps.backend import ExecutionPolicy, configure_cpu_runtime
from importjax.sweeps.spec import FIELD_DOMAINS


def best_time(fn, *args, repeats: int) -> float:
    compiled = jax.jit(fn).lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - started)
    return min(times)


def parts(trainer, state, hparams) -> dict:
    """The compiled parts of one evaluation period, each a function of (state, hparams), vmapped."""

    def updates(state, hparams):
        return trainer.period(state, hparams)

    def evaluation(state, hparams):
        return trainer.evaluate(state.params, hparams, state.eval_key)

    def validation(state, hparams):
        return trainer.validation_return(state.params, hparams, state.eval_key)

    found = {"updates": updates, "evaluation": evaluation}
    if trainer.plays_test_apart(state.params, jax.tree.map(lambda x: x[0], hparams)):
        found["validation"] = validation
    if trainer.method.reports_informed_return:
        found["informed"] = lambda state, hparams: trainer.informed_return(
            state.params, hparams, state.eval_key
        )
    return {name: jax.vmap(fn) for name, fn in found.items()}


def main() -> None:
    configure_cpu_runtime()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", default="table1")
    parser.add_argument("--setting", type=int, default=1, help="index of the table's setting")
    parser.add_argument("--methods", nargs="+", help="default: the table's learning methods")
    parser.add_argument("--eval-every", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    preset = PRESETS[args.table]
    setting = preset.settings[args.setting]
    methods = args.methods or [m for m in preset.methods if importjax.METHODS[m].learns]
    spec = importjax.SweepSpec(
        env=setting.env,
        env_options=setting.options,
        methods=methods,
        seeds=3,
        total_env_steps=int(FIELD_DOMAINS["total_env_steps"].high),
        grid=preset.budget("quick")[1],
        eval_every=args.eval_every,
    )
    sweep = importjax.Sweep.create(spec, ExecutionPolicy.for_backend())
    sweep.start()
    for name, run in sweep.group_runs:
        trainer = run.trainer
        seconds = {
            part: best_time(fn, run.state, run.hparams, repeats=args.repeats)
            for part, fn in parts(trainer, run.state, run.hparams).items()
        }
        informed = seconds.get("informed", 0.0)
        # A period as the protocol played it with the test pool at every evaluation, and as it plays it
        # now: the validation pool, and the test pool once per chunk (of about the validation's cost).
        every_evaluation = seconds["updates"] + seconds["evaluation"] + informed
        test_once = seconds["validation"] * (1 + 1 / run.evals_per_chunk) if "validation" in seconds else None
        at_best = seconds["updates"] + (test_once or seconds["evaluation"]) + informed
        steps = run.num_runs * trainer.eval_every * run.group.shape.episodes_per_update
        steps *= trainer.method.problem.num_steps
        row = {
            "method": name,
            "setting": setting.name,
            "runs": run.num_runs,
            **{f"{part}_s": round(s, 4) for part, s in seconds.items()},
            **{f"{part}_share": round(s / every_evaluation, 3) for part, s in seconds.items()},
            "env_steps_per_s_test_every_evaluation": round(steps / every_evaluation),
            "env_steps_per_s_test_at_best": round(steps / at_best),
        }
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
