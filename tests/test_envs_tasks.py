"""The task process of every family: task distributions, resampling rate, splits and pools."""

from __future__ import annotations

from functools import partial

import chex
import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax import core

from families import FAMILIES_BRAX_SLOW, batched, random_actions

SPLITS = ("train", "val", "test")


@partial(jax.jit, static_argnums=(0, 2))
def reset_tasks(env, params, num: int, seed: jax.Array):
    keys = jax.random.split(jax.random.PRNGKey(seed), num)
    states = jax.vmap(env.reset_env, in_axes=(0, None))(keys, params)[1]
    fields = {"task": env.task(states)}
    if hasattr(states, "dynamics"):
        fields["dynamics"] = states.dynamics
    return fields


def sample_tasks(env, params, num: int, seed: int = 0):
    """`num` task draws (the task fields of reset states: "task", and "dynamics" for cartpole-task),
    vmapped over keys; one compile per env."""
    return reset_tasks(env, params, num, jnp.uint32(seed))


def rows_in(rows: np.ndarray, table: np.ndarray) -> np.ndarray:
    """For each row of `rows`, whether it equals some row of `table` exactly."""
    rows, table = rows.reshape(len(rows), -1), table.reshape(len(table), -1)
    return (rows[:, None, :] == table[None, :, :]).all(-1).any(-1)


def binomial_ok(count: int, trials: int, p: float, sigmas: float = 5.0) -> bool:
    return abs(count - trials * p) <= sigmas * np.sqrt(trials * p * (1 - p)) + 1e-9


# ---------------------------------------------------------------------------------------------- bandit
@pytest.mark.parametrize(
    "num_arms, mu_max, mu_min", [(2, 0.9, 0.1), (5, 0.9, 0.1), (10, 0.6, 0.4), (5, 1.0, 0.0), (3, 0.5, 0.5)]
)
def test_bandit_one_arm_at_mu_max(num_arms, mu_max, mu_min):
    env, params = envs_jax.make("bandit", num_arms=num_arms, mu_max=mu_max, mu_min=mu_min)
    for split in SPLITS:  # split is a params field: the same compiled sampler serves all three
        check_bandit_tasks(
            env, params.replace(split=core.split_index(split)), split, num_arms, mu_max, mu_min
        )


def check_bandit_tasks(env, params, split, num_arms, mu_max, mu_min):
    tasks = np.asarray(sample_tasks(env, params, 4000)["task"])
    assert tasks.shape == (4000, num_arms)
    at_max = tasks == np.float32(mu_max)
    np.testing.assert_array_equal(at_max.sum(-1), 1)
    others = tasks[~at_max]
    assert (others >= 0).all() and (others <= np.float32(mu_min)).all()
    if split == "train":  # the best arm is uniform over the arms, the others fill [0, mu_min]
        counts = at_max.sum(0)
        p = 1 / num_arms
        assert all(binomial_ok(c, 4000, p) for c in counts), counts
        if mu_min > 0:
            assert others.min() < 0.05 * mu_min and others.max() > 0.95 * mu_min


def test_bandit_rewards_are_bernoulli_of_the_pulled_arm():
    env, params = envs_jax.make("bandit", num_arms=3, rho=0.0)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    state = state.replace(task=jnp.array([0.2, 0.9, 0.5]))
    keys = jax.random.split(jax.random.PRNGKey(1), 20000)
    step = jax.jit(jax.vmap(env.step_env, in_axes=(0, None, None, None)))
    for arm, mu in enumerate([0.2, 0.9, 0.5]):
        obs, _, reward, terminated, _ = step(keys, state, jnp.int32(arm), params)
        assert binomial_ok(int(reward.sum()), 20000, mu)
        np.testing.assert_array_equal(np.asarray(obs)[:, 0], np.asarray(reward))  # obs = previous reward
        assert not np.asarray(terminated).any()


# ------------------------------------------------------------------------------------- resampling rate
def rollout_fn(env, num_envs: int, num_steps: int):
    """jit(vmap over params(rho)) of a random-policy rollout with env.step (auto-reset)."""

    def rollout(key, params):
        key_reset, key_loop = jax.random.split(key)
        _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key_reset, num_envs), params)

        def body(carry, _):
            state, key = carry
            key, key_action, key_step = jax.random.split(key, 3)
            actions = random_actions(env, key_action, num_envs)
            _, new_state, _, terminated, truncated, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(key_step, num_envs), state, actions, params
            )
            out = {
                "changed": info["task_changed"],
                "done": terminated | truncated,
                "time_before": state.time,
                "time_after": new_state.time,
                "differs": _differs(env, state, new_state),
                "task_max": jnp.max(env.task(new_state), -1),
            }
            return (new_state, key), out

        return jax.lax.scan(body, (state, key_loop), None, length=num_steps)[1]

    return rollout


def _differs(env, before, after) -> jax.Array:
    """Whether any task field (the descriptor, and the dynamics of cartpole-task) changed, per env."""
    leaves = [env.task(before)], [env.task(after)]
    if hasattr(before, "dynamics"):
        leaves[0].append(before.dynamics)
        leaves[1].append(after.dynamics)
    return jnp.any(jnp.concatenate(leaves[0], -1) != jnp.concatenate(leaves[1], -1), -1)


RHOS = (0.02, 0.3, 0.9)


@pytest.mark.parametrize("family", FAMILIES_BRAX_SLOW)
def test_task_change_rate_equals_rho(family):
    env, params = envs_jax.make(family)
    num_envs, num_steps = 128, 150
    chex.clear_trace_counter()  # chex counts traces per function code, across parametrized cases
    rollout = jax.jit(jax.vmap(chex.assert_max_traces(rollout_fn(env, num_envs, num_steps), n=1), (None, 0)))
    out = jax.tree.map(np.asarray, rollout(jax.random.PRNGKey(0), batched(params, len(RHOS), rho=RHOS)))
    # Collisions: a new maze task equals the old one w.p. 1/2, a cartpole-task id w.p. 1/R.
    same = {
        "maze2d": 0.5,
        "maze3d": 0.5,
        "halfcheetah-dir": 0.5,  # a redraw of ±1 repeats the direction half the time
        "cartpole-task": 1 / env.num_train_tasks if family == "cartpole-task" else 0.0,
    }
    for i, rho in enumerate(RHOS):
        changed, done, differs = out["changed"][i], out["done"][i], out["differs"][i]
        # A change is reported on the steps an episode goes on after (a new episode's task is the reset's).
        assert not (changed & done).any()
        assert binomial_ok(int(changed.sum()), int((~done).sum()), rho), (rho, changed.mean())
        # Without an episode end, the task differs from the previous one only after a change...
        assert not (differs & ~changed & ~done).any()
        # ...and after a change it differs, up to collisions.
        kept = changed & ~done
        p_differ = 1 - same.get(family, 0.0)
        assert binomial_ok(int((differs & kept).sum()), int(kept.sum()), p_differ), (rho, family)
        # A task change never resets the episode: time keeps counting unless the episode ended.
        np.testing.assert_array_equal(out["time_after"][i][~done], out["time_before"][i][~done] + 1)
        np.testing.assert_array_equal(out["time_after"][i][done], 0)
    # The same compiled rollout serves new keys and new rho values without retracing.
    rollout(jax.random.PRNGKey(1), batched(params, len(RHOS), rho=(0.1, 0.2, 0.5)))


@pytest.mark.parametrize("family", FAMILIES_BRAX_SLOW)
def test_task_change_keeps_the_episode_going(family):
    """With rho = 1 the task changes at every step, yet the state evolves as with rho = 0."""
    env, params = envs_jax.make(family)
    key_reset, key_step = jax.random.split(jax.random.PRNGKey(3))
    _, state = env.reset(key_reset, params)
    step = jax.jit(env.step_env)
    still, moving = state, state
    for t in range(5):
        key = jax.random.fold_in(key_step, t)
        action = random_actions(env, jax.random.fold_in(key, 1), 1)[0]
        _, still, _, _, info_still = step(key, still, action, params.replace(rho=0.0))
        _, moving, _, _, info_moving = step(key, moving, action, params.replace(rho=1.0))
        assert bool(info_moving["task_changed"]) and not bool(info_still["task_changed"])
        assert int(moving.time) == t + 1
        moving = moving.replace(**{k: getattr(still, k) for k in ("task", "dynamics") if hasattr(still, k)})
        chex.assert_trees_all_equal(moving, still)


def test_bandit_never_terminates_and_truncates_at_100():
    env, params = gymnax.make("Bandit-importjax", num_arms=4, rho=0.5)
    assert params.max_steps_in_episode == 100

    def body(carry, key):
        state, _ = carry
        key_action, key_step = jax.random.split(key)
        action = jax.random.randint(key_action, (), 0, 4)
        obs, state, reward, terminated, truncated, info = env.step(key_step, state, action, params)
        return (state, obs), (terminated, truncated, state.time, obs, info["task_changed"])

    obs0, state = env.reset(jax.random.PRNGKey(0), params)
    np.testing.assert_array_equal(np.asarray(obs0), [0.0])
    keys = jax.random.split(jax.random.PRNGKey(1), 250)
    _, (terminated, truncated, time, obs, changed) = jax.jit(lambda s, k: jax.lax.scan(body, (s, obs0), k))(
        state, keys
    )
    assert not np.asarray(terminated).any()
    np.testing.assert_array_equal(np.flatnonzero(np.asarray(truncated)) + 1, [100, 200])
    np.testing.assert_array_equal(np.asarray(time)[:99], np.arange(1, 100))
    assert int(time[99]) == 0  # auto-reset
    assert obs.shape == (250, 1) and float(obs[99, 0]) == 0.0  # reset observation: no previous reward
    assert 0 < int(changed.sum()) < 250
    assert not np.asarray(changed)[np.asarray(truncated)].any()  # a new episode's task is the reset's


# ------------------------------------------------------------------------------------- splits & pools
CONTINUOUS = ["bandit", "cartpole", "cartpole-task", "acrobot", "pendulum"]


def pool_tasks(env, params, pool) -> np.ndarray:
    """The task (physics for cartpole-task) each element of a pool stands for, one row per element."""
    if isinstance(env, envs_jax.Bandit):
        arms = np.arange(env.num_arms)
        best = np.asarray(pool.best_arm)[:, None]
        return np.where(
            arms == best, np.float32(params.mu_max), np.asarray(pool.uniforms) * np.float32(params.mu_min)
        )
    return np.asarray(pool)


def drawn_tasks(env, params, num: int, seed: int) -> np.ndarray:
    fields = sample_tasks(env, params, num, seed)
    return np.asarray(fields["dynamics"] if "dynamics" in fields else fields["task"])


@pytest.mark.parametrize("family", CONTINUOUS)
def test_pools_are_fixed_disjoint_and_used(family):
    env, params = envs_jax.make(family)
    again, _ = envs_jax.make(family)
    val = pool_tasks(env, params, env.val_pool)
    test = pool_tasks(env, params, env.test_pool)
    assert len(val) == len(test) == envs_jax.POOL_SIZE == 100
    chex.assert_trees_all_equal(env.val_pool, again.val_pool)
    chex.assert_trees_all_equal(env.test_pool, again.test_pool)
    assert len(np.unique(val, axis=0)) == len(np.unique(test, axis=0)) == 100
    assert not rows_in(val, test).any()

    train = drawn_tasks(env, params, 4000, seed=5)  # one compiled sampler for train, val and test
    if family == "cartpole-task":
        train_pool = np.asarray(env.train_pool)
        assert rows_in(train, train_pool).all()
        train = train_pool
    assert not rows_in(train, val).any() and not rows_in(train, test).any()

    for split, pool in (("val", val), ("test", test)):
        drawn = drawn_tasks(env, params.replace(split=core.split_index(split)), 4000, seed=6)
        assert rows_in(drawn, pool).all(), split  # always a member of the split's pool...
        assert len(np.unique(drawn, axis=0)) == 100  # ...and every member gets drawn
    # Episodes also start from the pool: reset under `val` only yields val tasks.
    val_params = params.replace(split=core.VAL)
    keys = jax.random.split(jax.random.PRNGKey(7), 500)
    states = jax.vmap(env.reset, in_axes=(0, None))(keys, val_params)[1]
    started = np.asarray(states.dynamics if family == "cartpole-task" else states.task)
    assert rows_in(started, val).all()


@pytest.mark.parametrize("family", CONTINUOUS)
def test_resampled_tasks_stay_in_the_split(family):
    env, params = envs_jax.make(family, rho=0.5)
    rollout = jax.jit(rollout_with_tasks(env, 64, 60))
    for split in ("val", "test"):
        split_params = params.replace(split=core.split_index(split))
        pool = pool_tasks(env, params, env.val_pool if split == "val" else env.test_pool)
        out = rollout(jax.random.PRNGKey(8), split_params)
        assert rows_in(np.asarray(out).reshape(-1, pool.shape[1]), pool).all(), split


def rollout_with_tasks(env, num_envs, num_steps):
    def rollout(key, params):
        _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, num_envs), params)

        def body(state, key):
            actions = jnp.zeros((num_envs,), jnp.int32)
            state = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(key, num_envs), state, actions, params
            )[1]
            return state, state.dynamics if hasattr(state, "dynamics") else state.task

        return jax.lax.scan(body, state, jax.random.split(key, num_steps))[1]

    return rollout


@pytest.mark.parametrize("num_train_tasks", [10, 100])
def test_cartpole_task_descriptor(num_train_tasks):
    env, params = envs_jax.make("cartpole-task", num_train_tasks=num_train_tasks)
    train = sample_tasks(env, params, 5000)
    one_hot = np.asarray(train["task"])
    assert one_hot.shape == (5000, num_train_tasks)
    assert set(np.unique(one_hot)) == {0.0, 1.0}
    np.testing.assert_array_equal(one_hot.sum(-1), 1.0)
    ids = one_hot.argmax(-1)
    np.testing.assert_array_equal(np.asarray(train["dynamics"]), np.asarray(env.train_pool)[ids])
    assert len(np.unique(ids)) == num_train_tasks
    assert all(binomial_ok(c, 5000, 1 / num_train_tasks) for c in np.bincount(ids))
    train_pool = np.asarray(env.train_pool)
    assert len(np.unique(train_pool, axis=0)) == num_train_tasks
    assert (np.abs(train_pool) <= 1).all()
    for split in ("val", "test"):
        drawn = sample_tasks(env, params.replace(split=core.split_index(split)), 2000)
        np.testing.assert_array_equal(np.asarray(drawn["task"]), 0.0)
        assert not rows_in(np.asarray(drawn["dynamics"]), train_pool).any()
    # The training dynamics are the same across constructions.
    again, _ = envs_jax.make("cartpole-task", num_train_tasks=num_train_tasks)
    np.testing.assert_array_equal(np.asarray(again.train_pool), train_pool)


@pytest.mark.parametrize("family", ["cartpole", "acrobot", "pendulum"])
def test_continuous_tasks_fill_the_box(family):
    env, params = envs_jax.make(family)
    tasks = drawn_tasks(env, params, 5000, seed=9)
    assert (tasks >= -1).all() and (tasks <= 1).all()
    np.testing.assert_allclose(tasks.mean(0), 0.0, atol=5 * np.sqrt(1 / 3 / 5000))
    assert (tasks.min(0) < -0.99).all() and (tasks.max(0) > 0.99).all()


def test_maze_task_is_plus_or_minus_one():
    env, params = envs_jax.make("maze2d")
    tasks = np.asarray(sample_tasks(env, params, 4000)["task"])
    assert tasks.shape == (4000, 1) and set(np.unique(tasks)) == {-1.0, 1.0}
    assert binomial_ok(int((tasks > 0).sum()), 4000, 0.5)
    assert params.rho == 0.0
