"""A training run as pure functions: `init`, then `chunk` after `chunk` of updates and evaluations.

A chunk is a `lax.scan` over evaluation periods, each a `lax.scan` of `eval_every` updates followed
by one evaluation on the 100 validation tasks (and the 100 test tasks with `test_curve`); the
best-validation snapshot and its test score live in the carry. The sweep vmaps `init` and `chunk`
over seeds × configs.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from envs_jax.core import POOL_SIZE, TEST, VAL
from importjax.systems.config import HParams
from importjax.systems.methods.base import Method
from importjax.systems.rollout import evaluation_rollout


@struct.dataclass
class RunState:
    params: Any
    opt_state: Any
    key: jax.Array
    eval_key: jax.Array  # fixed: every evaluation sees the same task draws
    env_step_budget: jax.Array  # a leaf, so runs of any budget share one compiled program
    env_steps: jax.Array
    updates: jax.Array
    diverged: jax.Array
    best_val: jax.Array
    test_at_best: jax.Array
    best_params: Any


class EvalRecord(NamedTuple):
    env_steps: jax.Array
    val_return: jax.Array
    test_return: jax.Array
    valid: jax.Array  # the run was still training (within budget, finite) during this period
    # Means over the period's updates (NaN if none): each loss term, `loss`, `grad_norm` and the
    # method's `LossInfo.diagnostics`; and `informed_val_return`, π_μ's return on the validation pool.
    diagnostics: dict[str, jax.Array]


@dataclasses.dataclass(frozen=True, eq=False)
class Trainer:
    method: Method
    total_env_steps: int
    eval_every: int = 10  # updates between evaluations
    eval_episodes: int = POOL_SIZE  # per split
    # The test pool at every evaluation; otherwise only where the protocol reads it, at each run's new
    # best validation (the same numbers there, NaN elsewhere), played once per chunk.
    test_curve: bool = False

    def with_env_params(self, env_params: Any) -> Trainer:
        return dataclasses.replace(self, method=self.method.with_env_params(env_params))

    def init(self, key: jax.Array, hparams: HParams) -> RunState:
        key_params, key_eval, key_run = jax.random.split(key, 3)
        params = self.method.init(key_params)
        return RunState(
            params=params,
            opt_state=self.method.optimizer(hparams).init(params),
            key=key_run,
            eval_key=key_eval,
            env_step_budget=jnp.asarray(self.total_env_steps, jnp.int32),
            env_steps=jnp.zeros((), jnp.int32),
            updates=jnp.zeros((), jnp.int32),
            diverged=jnp.zeros((), bool),
            best_val=jnp.full((), -jnp.inf, jnp.float32),  # strong dtypes: `chunk` returns the same
            test_at_best=jnp.full((), jnp.nan, jnp.float32),  # types, so it compiles once, not twice
            best_params=params,
        )

    def evaluation_returns(
        self, params: Any, hparams: HParams, key: jax.Array, rows: slice | None = None
    ) -> jax.Array:
        """Each episode's return of the test-time policy on the n validation then the n test episodes
        (one rollout); with `rows`, those episodes alone, each as it plays among all."""
        problem, n = self.method.problem, self.eval_episodes
        splits = jnp.concatenate([jnp.full((n,), VAL), jnp.full((n,), TEST)])
        trajectory = evaluation_rollout(
            problem.env,
            problem.env_params.replace(split=splits),
            self.method.test_policy(params, hparams),
            key,
            2 * n,
            problem.num_steps,
            rows,
        )
        return trajectory.episode_returns()

    def evaluate(self, params: Any, hparams: HParams, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Mean return of the test-time policy over validation and test episodes (one rollout)."""
        returns, n = self.evaluation_returns(params, hparams, key), self.eval_episodes
        return returns[:n].mean(), returns[n:].mean()

    def validation_return(self, params: Any, hparams: HParams, key: jax.Array) -> jax.Array:
        """`evaluate`'s validation return, the test episodes not played."""
        return self.evaluation_returns(params, hparams, key, slice(0, self.eval_episodes)).mean()

    def test_return(self, params: Any, hparams: HParams, key: jax.Array) -> jax.Array:
        """`evaluate`'s test return, the validation episodes not played."""
        n = self.eval_episodes
        return self.evaluation_returns(params, hparams, key, slice(n, 2 * n)).mean()

    def plays_test_apart(self, params: Any, hparams: HParams) -> bool:
        """Whether evaluations play the test pool apart, only where it is read: without `test_curve`,
        for a test-time policy whose draws are per episode (else a pool played alone would differ)."""
        return not self.test_curve and self.method.test_policy(params, hparams).draw_rows is not None

    def update(self, state: RunState, hparams: HParams) -> tuple[RunState, dict[str, jax.Array], jax.Array]:
        """One gradient step on the method's summed loss terms; frozen (its key too) once over budget or
        diverged, so a run given a larger budget later continues with the key it stopped at. Returns the
        state, the update's diagnostics and whether the update counted."""
        key, key_loss = jax.random.split(state.key)

        def total_loss(params):
            terms, info = self.method.loss_terms(params, hparams, key_loss)
            return sum(terms.values()), (terms, info)

        (loss, (terms, info)), grads = jax.value_and_grad(total_loss, has_aux=True)(state.params)
        updates, opt_state = self.method.optimizer(hparams).update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        active = (state.env_steps < state.env_step_budget) & ~state.diverged
        grad_norm = optax.tree.norm(grads)
        finite = jnp.isfinite(loss) & jnp.isfinite(grad_norm)
        keep = active & finite
        env_steps = info.env_steps
        diagnostics = {**terms, "loss": loss, "grad_norm": grad_norm, **info.diagnostics}
        return (
            state.replace(
                params=_select(keep, params, state.params),
                opt_state=_select(keep, opt_state, state.opt_state),
                key=jnp.where(active, key, state.key),
                env_steps=state.env_steps + jnp.where(active, env_steps, 0),
                updates=state.updates + active,
                diverged=state.diverged | (active & ~finite),
            ),
            diagnostics,
            keep,
        )

    def training(self, state: RunState) -> jax.Array:
        """The run is within budget and finite: the evaluation after its next updates counts."""
        return (state.env_steps < state.env_step_budget) & ~state.diverged

    def informed_return(self, params: Any, hparams: HParams, key: jax.Array) -> jax.Array:
        """Mean return of π_μ on validation episodes, drawn with its own key, `informed_key(key)` (a
        diagnostic: the test-time policy's evaluation keeps its draws)."""
        problem, n = self.method.problem, self.eval_episodes
        trajectory = evaluation_rollout(
            problem.env,
            problem.env_params.replace(split=jnp.full((n,), VAL)),
            self.method.informed_policy(params),
            informed_key(key),
            n,
            problem.num_steps,
        )
        return trajectory.episode_returns().mean()

    def evaluation(
        self, state: RunState, hparams: HParams, valid: jax.Array, diagnostics: dict[str, jax.Array]
    ) -> tuple[RunState, EvalRecord]:
        """Evaluate, and keep the snapshot (and its test score) if validation improved. Where the test pool
        is played apart (`plays_test_apart`), the test return is NaN here and `chunk` fills it in."""
        if self.plays_test_apart(state.params, hparams):
            val = self.validation_return(state.params, hparams, state.eval_key)
            test = jnp.full((), jnp.nan, jnp.float32)
        else:
            val, test = self.evaluate(state.params, hparams, state.eval_key)
        val, test = (jnp.where(state.diverged, jnp.nan, x) for x in (val, test))
        if self.method.reports_informed_return:
            diagnostics = {
                **diagnostics,
                "informed_val_return": self.informed_return(state.params, hparams, state.eval_key),
            }
        improved = valid & (val > state.best_val)
        state = state.replace(
            best_val=jnp.where(improved, val, state.best_val),
            test_at_best=jnp.where(improved, test, state.test_at_best),
            best_params=_select(improved, state.params, state.best_params),
        )
        return state, EvalRecord(state.env_steps, val, test, valid, diagnostics)

    def period(self, state: RunState, hparams: HParams) -> tuple[RunState, dict[str, jax.Array]]:
        """`eval_every` updates and the mean of their diagnostics over the updates that counted."""

        def step(loop, _):
            state, sums, counted = loop
            state, diagnostics, kept = self.update(state, hparams)
            sums = jax.tree.map(lambda total, x: total + jnp.where(kept, x, 0.0), sums, diagnostics)
            return (state, sums, counted + kept), None

        shapes = jax.eval_shape(lambda s: self.update(s, hparams)[1], state)
        zeros = jax.tree.map(lambda s: jnp.zeros(s.shape, jnp.float32), shapes)
        (state, sums, counted), _ = jax.lax.scan(
            step, (state, zeros, jnp.zeros((), jnp.int32)), None, self.eval_every
        )
        return state, jax.tree.map(lambda total: jnp.where(counted > 0, total / counted, jnp.nan), sums)

    def chunk(self, state: RunState, hparams: HParams, num_evals: int) -> tuple[RunState, EvalRecord]:
        """`num_evals` periods of `eval_every` updates, each followed by an evaluation."""

        def period(state, _):
            valid = self.training(state)
            diagnostics = {}
            if self.method.learns:
                state, diagnostics = self.period(state, hparams)
            best_val = state.best_val
            state, record = self.evaluation(state, hparams, valid, diagnostics)
            return state, (record, state.best_val != best_val)

        state, (records, improved) = jax.lax.scan(period, state, None, num_evals)
        if self.plays_test_apart(state.params, hparams):
            state, records = self.test_at_best(state, hparams, records, improved)
        return state, records

    def test_at_best(
        self, state: RunState, hparams: HParams, records: EvalRecord, improved: jax.Array
    ) -> tuple[RunState, EvalRecord]:
        """The test return of the chunk's last new best validation, at its evaluation, the chunk's other
        evaluations left NaN: earlier bests of the chunk are never the run's best, so the protocol reads
        none of them. One test pool per chunk, of the snapshot's parameters with the evaluation's key."""
        test = self.test_return(state.best_params, hparams, state.eval_key)
        last = improved.shape[0] - 1 - jnp.argmax(improved[::-1])
        at_best = improved.any() & (jnp.arange(improved.shape[0]) == last)
        state = state.replace(test_at_best=jnp.where(improved.any(), test, state.test_at_best))
        return state, records._replace(test_return=jnp.where(at_best, test, records.test_return))

    def done(self, state: RunState) -> jax.Array:
        """Whether the run needs no more chunks."""
        if not self.method.learns:
            return jnp.asarray(True)
        return (state.env_steps >= state.env_step_budget) | state.diverged


def informed_key(eval_key: jax.Array) -> jax.Array:
    """π_μ's evaluation key: outside `split(eval_key, 3)`, the keys of the test-time policy's rollout
    (`rollout_together`), and so outside every key drawn from them."""
    return jax.random.fold_in(eval_key, 3)


def _select(condition: jax.Array, on_true: Any, on_false: Any) -> Any:
    return jax.tree.map(lambda a, b: jnp.where(condition, a, b), on_true, on_false)
