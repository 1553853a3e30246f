"""The env families, halfcheetah's cases marked slow, and the random actions and batched params that
the task process and gymnax API tests share."""

import jax
import jax.numpy as jnp
import pytest

import envs_jax

FAMILIES = list(envs_jax.FAMILIES)
# brax compiles (and in eager mode runs) halfcheetah's step slowly: these cases run with -m slow, and
# tests/test_envs_brax.py checks its step against brax's in the default suite.
FAMILIES_BRAX_SLOW = [
    pytest.param(family, marks=pytest.mark.slow) if family.startswith("halfcheetah") else family
    for family in FAMILIES
]


def random_actions(env, key: jax.Array, num: int) -> jax.Array:
    """`num` uniform actions of the env's action space (arms, moves or torques)."""
    return jax.vmap(env.action_space().sample)(jax.random.split(key, num))


def batched(params, num: int, **fields):
    """params with a leading batch axis of size `num`, some fields replaced by arrays."""
    params = jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (num,)), params)
    return params.replace(**{k: jnp.asarray(v) for k, v in fields.items()})
