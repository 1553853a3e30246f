"""TS's evaluation alone (3 runs vmapped, K = 10, 100 + 100 episodes), best of 5 calls, by sampler variant.

    taskset -c 1 python ts_evaluation.py sampled|mean|noloop|words|barrier|onecall|sigmoid
mean: the Beta's mean in place of its sample; noloop: one proposal and no retry loop, drawn on the
unflattened shape (not exact); words: the first round's words alone (not a sample); barrier: the
sampler with `lax.optimization_barrier` on its words; onecall: the same sampler with each round's
words (normal, uniform and, in the first round, the boost's uniform) from one `jax.random.uniform`
call, the normal as sqrt(2)·erfinv (as jax.random.normal computes it); sigmoid: the Beta from its
two log-Gammas as sigmoid(log G₁ − log G₀) instead of exp(log G₁ − logaddexp(log G₁, log G₀)) (the
same number).
"""

import inspect
import json
import sys
import time

import jax
import jax.numpy as jnp

import importjax.networks as networks
from importjax.config import Shape, stack_hparams
from importjax.execution import ExecutionPolicy, configure_cpu_runtime, init_runs
from importjax.methods import METHODS
from importjax.problems import make_problem
from importjax.train import Trainer

configure_cpu_runtime()
variant = sys.argv[1]


def no_loop(key, concentration, retry_proposals=4, retry_share=0.1):
    d = concentration + 2.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    normal_key, uniform_key, boost_key = jax.random.split(key, 3)
    x = jax.random.normal(normal_key, concentration.shape)
    u = 1.0 - jax.random.uniform(uniform_key, concentration.shape)
    v = (1.0 + c * x) ** 3
    log_v = jnp.log(jnp.where(v > 0, v, 1.0))
    boost = jnp.log(1.0 - jax.random.uniform(boost_key, concentration.shape)) / concentration
    return jnp.log(d) + log_v + boost + 0 * u


def words_only(key, concentration, retry_proposals=4, retry_share=0.1):
    """The first round's words alone, on the flattened shape as the sampler draws them (not a sample)."""
    alpha = concentration.reshape(-1)
    normal_key, uniform_key, boost_key = jax.random.split(key, 3)
    words = jax.random.normal(normal_key, alpha.shape) + jax.random.uniform(uniform_key, alpha.shape)
    words = words + jax.random.uniform(boost_key, alpha.shape)
    return (jnp.log(alpha) + 1e-3 * words).reshape(concentration.shape)


def with_barriers():
    source = inspect.getsource(networks.log_gamma_sample)
    uniform = "        u = 1.0 - jax.random.uniform(key_uniform, (proposals, *d.shape))  # in (0, 1]\n"
    source = source.replace(uniform, uniform + "        x, u = jax.lax.optimization_barrier((x, u))\n")
    boost = "jnp.log(1.0 - jax.random.uniform(key_boost, alpha.shape))"
    source = source.replace(boost, f"jax.lax.optimization_barrier({boost})")
    assert source.count("optimization_barrier") == 2
    namespace = dict(vars(networks))
    exec(source, namespace)
    return namespace["log_gamma_sample"]


def one_call(key, concentration, retry_proposals=4, retry_share=0.1):
    """log_gamma_sample with one uniform call per round (exact: the same Marsaglia-Tsang test)."""
    alpha = concentration.reshape(-1)
    size = alpha.shape[0]
    d = alpha + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    key_first, key_rounds = jax.random.split(key)
    low = jnp.nextafter(jnp.float32(-1.0), jnp.float32(1.0))

    def propose(words, d, c):
        x = jnp.sqrt(2.0) * jax.lax.erf_inv(words[0])
        u = 1.0 - 0.5 * (words[1] - low)  # in (0, 1]
        v = (1.0 + c * x) ** 3
        log_v = jnp.log(jnp.where(v > 0, v, 1.0))
        accepted = (v > 0) & (jnp.log(u) < 0.5 * x**2 + d - d * v + d * log_v)
        first = jnp.argmax(accepted, 0)
        return accepted.any(0), jnp.take_along_axis(log_v, first[None], 0)[0]

    first_words = jax.random.uniform(key_first, (3, 1, size), minval=low, maxval=1.0)
    done, log_v = propose(first_words[:2], d, c)
    capacity = int(retry_share * size) + 16

    def retry(loop):
        round_index, done, log_v = loop
        (rejected,) = jnp.nonzero(~done, size=capacity, fill_value=size)
        words = jax.random.uniform(
            jax.random.fold_in(key_rounds, round_index),
            (2, retry_proposals, capacity),
            minval=low,
            maxval=1.0,
        )
        retried, retry_log_v = propose(
            words, jnp.take(d, rejected, mode="clip"), jnp.take(c, rejected, mode="clip")
        )
        return (
            round_index + 1,
            done.at[rejected].set(retried, mode="drop"),
            log_v.at[rejected].set(retry_log_v, mode="drop"),
        )

    _, _, log_v = jax.lax.while_loop(lambda loop: ~jnp.all(loop[1]), retry, (0, done, log_v))
    boost = jnp.log(1.0 - 0.5 * (first_words[2, 0] - low)) / alpha
    return (jnp.log(d) + log_v + boost).reshape(concentration.shape)


if variant == "mean":
    networks.Beta._sample_n = lambda self, key, n: jnp.broadcast_to(self.mean(), (n, *self.batch_shape))
elif variant == "noloop":
    networks.log_gamma_sample = no_loop
elif variant == "words":
    networks.log_gamma_sample = words_only
elif variant == "sigmoid":

    def sample_n(self, key, n):
        shape = (n, *self.batch_shape)
        concentrations = jnp.stack([jnp.broadcast_to(self.alpha, shape), jnp.broadcast_to(self.beta, shape)])
        log_1, log_0 = networks.log_gamma_sample(key, concentrations)
        return jax.nn.sigmoid(log_1 - log_0)

    networks.Beta._sample_n = sample_n
elif variant == "onecall":
    networks.log_gamma_sample = one_call
elif variant == "barrier":
    networks.log_gamma_sample = with_barriers()
problem = make_problem("bandit", {"num_arms": 10})
shape = Shape(hidden_size=32, task_embedding_size=32, episodes_per_update=4)
trainer = Trainer(METHODS["ts"](problem, shape), total_env_steps=2**31 - 1, eval_every=10)
hparams = stack_hparams([{}] * 3)
keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(3))
options = ExecutionPolicy.for_backend().jit_compiler_options
state = init_runs(jax.jit(trainer.init, compiler_options=options), keys, hparams, one_at_a_time=True)
compiled = (
    jax.jit(jax.vmap(trainer.evaluate), compiler_options=options).lower(state.params, hparams, keys).compile()
)
jax.block_until_ready(compiled(state.params, hparams, keys))
best = float("inf")
for _ in range(5):
    started = time.perf_counter()
    jax.block_until_ready(compiled(state.params, hparams, keys))
    best = min(best, time.perf_counter() - started)
print(json.dumps({"variant": variant, "evaluate_ms": round(best * 1e3, 1)}))
