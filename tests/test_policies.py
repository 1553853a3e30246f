"""Policies and rollouts: test-time policies blind to the task, Thompson sampling and UCB by hand,
action sampling, evaluation on the val/test pools and rollouts' randomness."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.core import TEST, VAL
from importjax.systems.config import HParams, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem
from importjax.systems.rollout import evaluation_rollout, rollout

from tiny import TINY_ENV


def test_evaluation_scores_validation_then_test_episodes(monkeypatch):
    import importjax.systems.train as train

    class Returns:
        def __init__(self, splits):
            self.splits = splits

        def episode_returns(self):
            return self.splits.astype(jnp.float32)  # each episode scores its split's number

    monkeypatch.setattr(train, "evaluation_rollout", lambda env, params, *args: Returns(params.split))
    problem = make_problem("bandit", TINY_ENV)
    method = METHODS["rnn"](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4))
    trainer = train.Trainer(method, total_env_steps=100, eval_episodes=3)
    val, test = trainer.evaluate(method.init(jax.random.PRNGKey(0)), HParams(), jax.random.PRNGKey(1))
    assert (float(val), float(test)) == (VAL, TEST)


@pytest.mark.parametrize("name", ["import", "import-b0", "rnn", "ti", "ts", "varibad"])
def test_test_time_policies_do_not_read_the_task(name):
    problem = make_problem("bandit", {"num_arms": 3, "max_steps_in_episode": 10})
    method = METHODS[name](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4))
    params = method.init(jax.random.PRNGKey(0))
    behaviour = lambda p: method.test_policy(p, HParams())  # noqa: E731
    trajectory = method.collect(behaviour, params, jax.random.PRNGKey(1), 4)
    obs, prev_actions, tasks = trajectory.obs[3], trajectory.prev_actions[3], trajectory.tasks[3]
    other_tasks = jax.random.uniform(jax.random.PRNGKey(2), tasks.shape)

    def outputs(policy, task):
        _, step = policy.act(
            policy.initial_carry(4), obs, prev_actions, task, policy.draw(jax.random.PRNGKey(3), 4)
        )
        return step.policy_outputs

    test_policy = method.test_policy(params, HParams())
    np.testing.assert_array_equal(outputs(test_policy, tasks), outputs(test_policy, other_tasks))
    if "task_embedding" in method.groups:  # π_μ does read it: the check can fail
        informed = method.informed_policy(params)
        assert not np.allclose(outputs(informed, tasks), outputs(informed, other_tasks))


def test_thompson_sampling_draws_a_new_task_sample_at_every_step():
    problem = make_problem("bandit", {"num_arms": 3, "max_steps_in_episode": 10})
    method = METHODS["ts"](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4))
    params = method.init(jax.random.PRNGKey(0))
    policy = method.test_policy(params, HParams())
    trajectory = method.collect(lambda p: method.test_policy(p, HParams()), params, jax.random.PRNGKey(1), 4)
    keys = np.asarray(jax.random.key_data(trajectory.act_keys)).reshape(10, -1)
    assert len({tuple(k) for k in keys}) == 10  # a fresh key at every step
    encoded = policy.encode(trajectory.obs[0])
    memory_input = policy.memory_input(encoded, trajectory.prev_actions[0], trajectory.prev_rewards()[0])
    carry = policy.memory_step(policy.initial_carry(4), memory_input)
    first, second = (
        policy.readout(carry, encoded, trajectory.tasks[0], policy.draw(key, 4)).policy_outputs
        for key in jax.random.split(jax.random.PRNGKey(2))
    )
    assert not np.allclose(first, second)  # the key draws μ̃ from the belief: a sample, not its mean


def test_ucb_and_sliding_window_ucb_indices_by_hand():
    # 16 pulls of 2 arms: arm 0 paid 1 ten times, then arms 0 and 1 alternate, paying 0 and 0.5.
    # UCB1 (c = 0.1): arm 0 at 10/13 + 0.1·sqrt(log 16 / 13) = 0.82 beats arm 1 at
    # 0.5 + 0.1·sqrt(log 16 / 3) = 0.60.
    # SW-UCB over the last 6 pulls: arm 0 at 0 + 0.1·sqrt(log 6 / 3), arm 1 at 0.5 + the same: arm 1.
    problem = make_problem("bandit", {"num_arms": 2, "max_steps_in_episode": 20})
    pulls = np.zeros(20, np.int32) - 1
    pulls[:16] = [0] * 10 + [0, 1] * 3
    rewards = np.zeros(20, np.float32)
    rewards[:16] = [1.0] * 10 + [0.0, 0.5] * 3
    carry = (jnp.asarray(pulls)[None], jnp.asarray(rewards)[None], jnp.array([17]))
    hparams = HParams(ucb_c=0.1, window=6.0)
    chosen = {}
    for name in ("ucb", "sw-ucb"):
        policy = METHODS[name](problem, problem.shape()).test_policy({}, hparams)
        logits = policy.readout(carry, None, None, policy.draw(jax.random.PRNGKey(0), 1)).policy_outputs
        chosen[name] = int(jnp.argmax(logits[0]))
    assert chosen == {"ucb": 0, "sw-ucb": 1}


def test_evaluation_uses_validation_and_test_pools():
    problem = make_problem("cartpole", {"rho": 0.3, "max_steps_in_episode": 20})
    env = problem.env
    splits = jnp.array([1] * 5 + [2] * 5)
    method = METHODS["rnn"](problem, problem.shape())
    trajectory = rollout(
        env,
        problem.env_params.replace(split=splits),
        method.test_policy(method.init(jax.random.PRNGKey(1)), HParams()),
        jax.random.PRNGKey(0),
        10,
        problem.num_steps,
    )
    tasks = np.asarray(trajectory.tasks)  # (T, N, 5), with task changes inside the episodes
    val_pool, test_pool = np.asarray(env.val_pool), np.asarray(env.test_pool)

    def pool_rows(pool, seen):
        """Index in `pool` of every task in `seen` (-1 if absent)."""
        equal = np.all(seen[:, None, :] == pool[None, :, :], -1)
        return np.where(equal.any(1), equal.argmax(1), -1)

    val_rows = pool_rows(val_pool, tasks[:, :5].reshape(-1, 5))
    test_rows = pool_rows(test_pool, tasks[:, 5:].reshape(-1, 5))
    assert np.all(val_rows >= 0) and np.all(test_rows >= 0)  # every task comes from its split's pool
    assert len(set(val_rows)) > 5 and len(set(test_rows)) > 5  # resampled within the episodes
    assert np.all(pool_rows(test_pool, tasks[:, :5].reshape(-1, 5)) < 0)  # and never from the other


def test_inverse_cdf_action_sampling_matches_the_softmax():
    from importjax.networks.actions import Categorical

    logits = jnp.array([[0.0, 1.0, -1.0, 2.0], [0.0, -jnp.inf, -jnp.inf, -jnp.inf]])
    samples = jax.vmap(Categorical(4).sample, in_axes=(0, None))(
        jax.random.split(jax.random.PRNGKey(0), 40000), logits
    )
    frequencies = np.stack([np.bincount(np.asarray(samples[:, i]), minlength=4) / 40000 for i in range(2)])
    np.testing.assert_allclose(frequencies, np.asarray(jax.nn.softmax(logits)), atol=0.01)


def test_evaluating_through_the_observation_table_equals_encoding_every_frame():
    """Maze3d's evaluation encodes its 684 distinct frames once and gathers: the same policy outputs
    and returns as rendering and encoding each step's frames."""
    problem = make_problem("maze3d", {"width": 8, "height": 6, "max_steps_in_episode": 30, "rho": 0.1})
    method = METHODS["import"](problem, Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=2))
    params = method.init(jax.random.PRNGKey(0))
    policy = method.test_policy(params, HParams())
    args = (problem.env_params.replace(split=TEST), policy, jax.random.PRNGKey(3), 16, problem.num_steps)
    direct = jax.jit(lambda: rollout(problem.env, *args))()
    tabulated = jax.jit(lambda: evaluation_rollout(problem.env, *args))()
    np.testing.assert_allclose(tabulated.policy_outputs, direct.policy_outputs, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(tabulated.actions, direct.actions)
    np.testing.assert_array_equal(tabulated.episode_returns(), direct.episode_returns())
    assert tabulated.obs.shape == (problem.num_steps, 16)  # rows of the table, not frames


@pytest.mark.parametrize("family", ["bandit", "cartpole", "pendulum"])
def test_rollout_draws_before_its_loop_the_randoms_each_step_draws_from_its_own_key(family):
    """`rollout_together` draws every step's keys, action noise and env randoms before its scan; its
    trajectories are those of a step-by-step loop that draws each from the step's own key."""
    from importjax.systems.rollout import Policy, StepOutput, batch_params, rollout_together

    problem = make_problem(family, {"max_steps_in_episode": 12})
    env, head, steps = problem.env, problem.action_head, 12
    width = head.mean_size + head.log_std_size

    def policy(scale):  # its outputs depend on the observation, the memory and the key it is given
        def readout(carry, obs, task, key):
            noise = jax.random.normal(key, (obs.shape[0], width))
            return StepOutput(scale * (carry + noise + obs.sum(-1, keepdims=True)), carry[:, 0])

        return Policy(
            initial_carry=lambda n: jnp.zeros((n, width)),
            readout=readout,
            memory_input=lambda obs, prev_action, prev_reward: jnp.tanh(obs.mean(-1, keepdims=True)),
            memory_step=lambda carry, memory_input: 0.5 * carry + memory_input,
        )

    behaviours, rows, key = (
        [(policy(1.0), 3), (policy(-0.5), 2)],
        [slice(0, 3), slice(3, 5)],
        jax.random.PRNGKey(7),
    )
    got = jax.jit(lambda k: rollout_together(env, problem.env_params, behaviours, k, steps))(key)

    params = batch_params(problem.env_params, 5)
    key_reset, key_steps, _ = jax.random.split(key, 3)
    obs, state = jax.vmap(env.reset_env)(jax.random.split(key_reset, 5), params)
    carries, prev_action = [p.initial_carry(n) for p, n in behaviours], head.first_action(5)
    expected = []
    for key_step in jax.random.split(key_steps, steps):
        key_act, key_sample, key_env = jax.random.split(key_step, 3)
        task, outputs = jax.vmap(env.task)(state), []
        for i, ((p, _), r) in enumerate(zip(behaviours, rows, strict=True)):
            draw = p.draw(jax.random.fold_in(key_act, i), r.stop - r.start)
            carries[i], out = p.act(carries[i], obs[r], prev_action[r], task[r], draw)
            outputs.append(out.policy_outputs)
        prev_action = head.sample(key_sample, jnp.concatenate(outputs))
        step = jax.vmap(env.step_env)(
            jax.random.split(key_env, 5), state, head.env_action(prev_action), params
        )
        expected.append((prev_action, task, step[2]))
        obs, state = step[:2]
    for name, column in zip(["actions", "tasks", "rewards"], zip(*expected, strict=True), strict=True):
        together = jnp.concatenate([getattr(got[0], name), getattr(got[1], name)], 1)
        alive = jnp.concatenate([got[0].alive, got[1].alive], 1)
        reference = jnp.stack(column) * (alive if name == "rewards" else 1)
        # Integer actions match exactly; floats up to the jitted loop's rounding against eager steps.
        np.testing.assert_allclose(together, reference, rtol=1e-5, atol=1e-6, err_msg=name)
