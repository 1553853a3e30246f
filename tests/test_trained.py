"""What a run trained, from Python as from the CLI: the run directory `importjax.sweep(out=...)` writes,
the selected policy it loads and acts with, its diagnostics, its monitors and its spec files."""

import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

import envs_jax
import importjax
from envs_jax.core import TEST
from importjax.cli.main import main
from importjax.io.curves import read_curves
from importjax.io.report import seed_series
from importjax.io.runner import RunOptions
from importjax.sweeps.results import config_label

from tiny import TINY_ENV, TINY_GRID

# The whole validation and test pools every evaluation: a policy's recorded test return is then its
# mean over the test pool, which a user's own loop estimates.
SPEC = dict(
    env="bandit", env_options=TINY_ENV, methods=("import", "rnn", "ucb"), seeds=2, total_env_steps=800,
    grid=TINY_GRID, eval_every=5, eval_episodes=100, evals_per_chunk=2,
)  # fmt: skip


# Every test of this file on one xdist worker (`--dist loadgroup`): the run is trained once.
pytestmark = pytest.mark.xdist_group("trained")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("trained") / "run"
    assert importjax.sweep(**SPEC, out=out, options=RunOptions(stop_after=1)) is None  # stopped
    importjax.sweep(**SPEC, out=out, resume=True)
    return out


def test_the_python_api_writes_the_run_directory_the_cli_writes(run_dir, tmp_path):
    cli = tmp_path / "cli"
    args = ["sweep", "--env-option", *(f"{k}={v}" for k, v in TINY_ENV.items()), "--methods", "import", "rnn"]
    args += ["ucb", "--seeds", "2", "--total-env-steps", "800", "--grid"]
    args += [f"{k}={v[0]}" for k, v in TINY_GRID.items()]
    args += ["--eval-every", "5", "--eval-episodes", "100", "--evals-per-chunk", "2", "--quiet"]
    main([*args, "--out", str(cli)])
    for name in ("summary.json", "curves.npz", "table.md"):
        assert (run_dir / name).read_bytes() == (cli / name).read_bytes(), name  # a resume changes nothing
    python, command = (json.loads((d / "config.json").read_text()) for d in (run_dir, cli))
    assert python == command


def test_the_selected_policy_reproduces_its_recorded_test_return(run_dir):
    run = importjax.load(run_dir)
    summary, curves = run.summary(), run.curves()
    for method in ("import", "rnn"):
        result = curves[method]
        best = [
            int(np.nanargmax(np.where(v, r, -np.inf)))
            for v, r in zip(result.valid[0], result.val_return[0], strict=True)
        ]
        recorded = [result.test_return[0, s, e] for s, e in enumerate(best)]
        evaluated = [run.evaluate(method, seed)[1] for seed in range(2)]
        np.testing.assert_allclose(evaluated, recorded, rtol=1e-6)
        assert np.mean(evaluated) == pytest.approx(summary["methods"][method]["test_return_mean"], rel=1e-6)


def test_the_selected_policy_acts_in_a_plain_gymnax_loop_and_under_vmap(run_dir):
    run = importjax.load(run_dir)
    policy = run.policy("import", seed=1)
    assert policy.config == run.summary()["methods"]["import"]["best_config"] and policy.seed == 1
    env, params = envs_jax.make("bandit", **TINY_ENV)
    params = params.replace(split=TEST)

    def episode(key):
        key, reset_key = jax.random.split(key)
        obs, state = env.reset(reset_key, params)

        def step(loop, key):
            obs, state, carry, prev_action, total = loop
            act_key, step_key = jax.random.split(key)
            action, carry = policy.act(act_key, carry, obs, prev_action)
            obs, state, reward, *_ = env.step(step_key, state, action, params)
            return (obs, state, carry, action, total + reward), None

        loop = (obs, state, policy.initial_carry(), policy.first_action(), 0.0)
        return jax.lax.scan(step, loop, jax.random.split(key, params.max_steps_in_episode))[0][-1]

    returns = np.asarray(jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(0), 2000)))
    recorded = run.evaluate("import", seed=1)[1]  # the mean over the 100 test tasks
    error = np.sqrt(returns.var() / 100 + returns.var() / len(returns))
    assert abs(returns.mean() - recorded) < 4 * error, (returns.mean(), recorded)
    assert (
        jnp.asarray(
            policy.act(jax.random.PRNGKey(1), policy.initial_carry(), jnp.ones(1), policy.first_action())[0]
        ).shape
        == ()
    )


def test_a_run_still_training_loads_with_its_records_so_far(run_dir, tmp_path, caplog):
    out = tmp_path / "run"
    assert importjax.sweep(**SPEC, out=out, options=RunOptions(stop_after=1)) is None
    run = importjax.load(out)
    so_far, finished = run.curves()["import"], importjax.load(run_dir).curves()["import"]
    assert not (out / "summary.json").exists() and 0 < so_far.env_steps.max() < SPEC["total_env_steps"]
    evals = so_far.val_return.shape[-1]  # the first chunk's evaluations, the finished run's first ones
    assert so_far.valid.all() and 0 < evals < finished.val_return.shape[-1]
    np.testing.assert_array_equal(so_far.val_return, finished.val_return[..., :evals])
    assert run.summary()["methods"].keys() == {"import", "rnn", "ucb"}
    assert run.policy("import").method == "import"
    assert "read only" not in caplog.text  # Orbax's note on a read-only manager is left out
    main(["report", str(out)])  # writes out/partial: the same results, not a run directory of its own
    with pytest.raises(importjax.SweepError, match=r"holds the results so far of .*; allowed: that run"):
        importjax.load(out / "partial")


def test_the_loader_refuses_what_the_run_does_not_hold_in_one_line(run_dir):
    run = importjax.load(run_dir)
    for call, field in (
        (lambda: run.policy("ti"), "method"), (lambda: run.policy("import", seed=2), "seed"),
        (lambda: run.policy("import", config=3), "config"), (lambda: run.policy(["import"]), "method"),
        (lambda: run.policy("import", seed="0"), "seed"), (lambda: run.policy("import", seed=-1), "seed"),
        (lambda: run.policy("import", config=-1), "config"), (lambda: run.policy("rnn", 0, 0.5), "config"),
        (lambda: run.evaluate("import", seed=True), "seed"), (lambda: run.evaluate(None), "method"),
        (lambda: run.evaluate("rnn", config="best"), "config"), (lambda: importjax.load(3), "directory"),
    ):  # fmt: skip
        with pytest.raises(importjax.SweepError, match=f"^{field}: .*allowed") as refusal:
            call()
        assert "\n" not in str(refusal.value)


def test_every_record_carries_the_methods_diagnostics(run_dir, capsys):
    curves = read_curves(run_dir / "curves.npz")
    shared = {"loss", "grad_norm", "entropy", "critic_loss", "train_return"}
    expected = {
        "import": shared | {"history_policy_gradient", "informed_policy_gradient", "embedding_distance",
                            "informed_train_return", "informed_val_return"},
        "rnn": shared | {"history_policy_gradient"},
        "ucb": set(),
    }  # fmt: skip
    for method, names in expected.items():
        assert set(curves[method].diagnostics) == names, method
    entropy = curves["import"].diagnostics["entropy"][curves["import"].valid]
    assert np.all((entropy > 0) & (entropy <= np.log(TINY_ENV["num_arms"]) + 1e-6))  # nats of 3 arms
    loss = curves["rnn"].diagnostics
    np.testing.assert_allclose(loss["loss"], loss["history_policy_gradient"], rtol=1e-5)  # its one term
    main(["plot", str(run_dir), "--metric", "entropy"])
    assert (run_dir / "curves-entropy.png").stat().st_size > 0
    with pytest.raises(SystemExit) as exit_info:
        main(["plot", str(run_dir), "--metric", "entropie"])
    assert exit_info.value.code == 2 and "allowed: val_return, " in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:  # its test return is held at new best validations only
        main(["plot", str(run_dir), "--metric", "test_return"])
    assert exit_info.value.code == 2 and "without --test-curve" in capsys.readouterr().err


def test_per_seed_curves_are_each_seeds_own_records(run_dir):
    summary, curves = json.loads((run_dir / "summary.json").read_text()), read_curves(run_dir / "curves.npz")
    result = curves["import"]
    c = [config_label(config) for config in result.configs].index(
        config_label(summary["methods"]["import"]["best_config"])
    )
    series = seed_series(summary, curves, "entropy")["import"]
    assert len(series) == result.valid.shape[1]
    for seed, run in enumerate(series):
        valid = result.valid[c, seed] & np.isfinite(result.diagnostics["entropy"][c, seed])
        np.testing.assert_array_equal(run[:, 0], result.env_steps[c, seed][valid])
        np.testing.assert_array_equal(run[:, 1], result.diagnostics["entropy"][c, seed][valid])
    main(["plot", str(run_dir), "--metric", "entropy", "--per-seed"])
    assert (run_dir / "curves-entropy-per-seed.png").stat().st_size > 0


def test_rollout_renders_the_selected_policy(run_dir, tmp_path):
    main(["rollout", str(run_dir), "--method", "import", "--episodes", "2", "--out", str(tmp_path / "strip")])
    strip = Image.open(tmp_path / "strip.png")  # the bandit's adaptation strip
    assert strip.size[0] > 100 and strip.size[1] > 100


def scalars(directory) -> dict[str, list[int]]:
    """Each scalar tag's steps in a TensorBoard run directory's event files (TFRecord framing)."""
    from tensorboardX.proto.event_pb2 import Event

    steps: dict[str, list[int]] = {}
    for path in sorted(directory.glob("events.out.tfevents.*")):
        data, at = path.read_bytes(), 0
        while at < len(data):
            length = int.from_bytes(data[at : at + 8], "little")
            event = Event.FromString(data[at + 12 : at + 12 + length])
            at += 16 + length
            for value in event.summary.value:
                steps.setdefault(value.tag, []).append(event.step)
    return steps


def test_tensorboard_and_offline_wandb_log_every_run(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.delenv("WANDB_MODE", raising=False)  # offline is the default
    out = tmp_path / "run"
    grid = [f"{k}={v[0]}" for k, v in TINY_GRID.items()]
    args = ["sweep", "--env-option", *(f"{k}={v}" for k, v in TINY_ENV.items()), "--methods", "import"]
    args += ["--seeds", "2", "--total-env-steps", "400", "--grid", *grid, "--eval-every", "5"]
    main([*args, "--eval-episodes", "4", "--quiet", "--tensorboard", "--wandb", "--out", str(out)])
    (label,) = [p.name for p in (out / "tensorboard" / "import").iterdir()]
    for seed in (0, 1):
        steps = scalars(out / "tensorboard" / "import" / label / f"seed_{seed}")
        assert {"entropy", "grad_norm", "embedding_distance", "val_return"} <= set(steps)
        assert steps["entropy"] == [200, 400]
    offline = list((out / "wandb").glob("wandb/offline-run-*/run-*.wandb"))
    assert len(offline) == 1 and offline[0].stat().st_size > 0


def test_a_spec_file_is_what_dump_config_prints(tmp_path, capsys):
    main(["sweep", "--env", "cartpole", "--grid", "lr=0.001,0.003", "--seeds", "2", "--dump-config"])
    dumped = json.loads(capsys.readouterr().out)
    (tmp_path / "spec.json").write_text(json.dumps(dumped))
    (tmp_path / "spec.toml").write_text('env = "cartpole"\nseeds = 2\n[grid]\nlr = [0.001, 0.003]\n')
    for name in ("spec.json", "spec.toml"):
        main(["sweep", "--config", str(tmp_path / name), "--dump-config"])
        assert json.loads(capsys.readouterr().out) == dumped
    for args, field in ((["--seeds", "5"], "--seeds"), ([], "spec.yml")):
        with pytest.raises(SystemExit) as exit_info:
            main(["sweep", "--config", str(tmp_path / ("spec.yml" if not args else "spec.json")), *args])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and field in err and len(err.strip().splitlines()) == 1


def test_a_policy_is_read_at_the_checkpoint_its_summary_names(run_dir, tmp_path, capsys):
    damaged = tmp_path / "run"
    shutil.copytree(run_dir, damaged)
    (damaged / "policies.npz").unlink()  # the policies then come from the checkpoints
    summary = json.loads((damaged / "summary.json").read_text())
    newest = damaged / "checkpoints" / str(summary["checkpoint"])
    assert newest.is_dir() and summary["checkpoint"] == max(
        int(p.name) for p in newest.parent.iterdir() if p.name.isdigit()
    )
    for file in (f for f in newest.rglob("*") if f.is_file()):
        file.write_bytes(np.random.default_rng(0).bytes(file.stat().st_size))
    recorded = importjax.load(run_dir).evaluate("import", 0)
    with pytest.raises(importjax.SweepError, match="unreadable .*allowed: `importjax resume") as refusal:
        importjax.load(damaged).evaluate("import", 0)
    assert str(refusal.value).startswith(str(newest)) and "\n" not in str(refusal.value)
    with pytest.warns(UserWarning, match="newest readable checkpoint's, older than summary.json's"):
        older = importjax.load(damaged, allow_older=True).evaluate("import", 0)
    assert older != recorded  # the previous checkpoint's best parameters, not those summary.json reports
    assert "resuming" not in capsys.readouterr().err  # reading resumes nothing
    main(["resume", str(damaged), "--quiet"])  # computes the damaged checkpoint again
    for name in ("summary.json", "curves.npz", "policies.npz"):
        assert (damaged / name).read_bytes() == (run_dir / name).read_bytes(), name
    assert importjax.load(damaged).evaluate("import", 0) == recorded


def test_a_user_loop_across_gymnax_auto_resets_matches_evaluate(run_dir):
    run = importjax.load(run_dir)
    policy = run.policy("import", seed=1)
    env, params = envs_jax.make("bandit", **TINY_ENV)
    params = params.replace(split=TEST)
    episodes, steps = 3, params.max_steps_in_episode

    def play(key):  # one gymnax loop of three episodes: env.step resets the env where one ends
        key, reset_key = jax.random.split(key)
        obs, state = env.reset(reset_key, params)

        def step(loop, key):
            obs, state, carry, prev_action, done = loop
            act_key, step_key = jax.random.split(key)
            action, carry = policy.act(act_key, carry, obs, prev_action, done=done)
            obs, state, reward, terminated, truncated, _ = env.step(step_key, state, action, params)
            return (obs, state, carry, action, terminated | truncated), (reward, terminated | truncated)

        loop = (obs, state, policy.initial_carry(), policy.first_action(), jnp.asarray(False))
        _, (rewards, ends) = jax.lax.scan(step, loop, jax.random.split(key, episodes * steps))
        return rewards.reshape(episodes, steps).sum(1), ends.reshape(episodes, steps)[:, -1]

    returns, ended = (
        np.asarray(x) for x in jax.jit(jax.vmap(play))(jax.random.split(jax.random.PRNGKey(3), 700))
    )
    assert ended.all()  # each episode ended at its last step, so the next one started after an auto-reset
    recorded = run.evaluate("import", seed=1)[1]
    for later in returns.T:  # every episode of the loop, those after a reset alike, is a fresh one's
        error = np.sqrt(later.var() / 100 + later.var() / len(later))
        assert abs(later.mean() - recorded) < 4 * error, (later.mean(), recorded)
    # `done` makes the step an episode's first, whatever memory and previous action it is given
    key, obs = jax.random.PRNGKey(4), jnp.ones(1)
    stale = jax.tree.map(lambda leaf: leaf + 1.0, policy.initial_carry())
    fresh = policy.act(key, policy.initial_carry(), obs, policy.first_action())
    reset = policy.act(key, stale, obs, jnp.asarray(2), done=True)
    assert all(
        np.array_equal(a, b) for a, b in zip(jax.tree.leaves(fresh), jax.tree.leaves(reset), strict=True)
    )


def test_the_disk_estimate_is_within_a_quarter_of_what_the_run_wrote(run_dir):
    from test_resources import check_estimate

    check_estimate(run_dir)  # its checkpoint and curves.npz, IMPORT's, RNN's and UCB's records


def test_the_selected_policies_load_from_policies_npz_without_checkpoints(run_dir, tmp_path):
    shipped = tmp_path / "run"
    shutil.copytree(run_dir, shipped)
    shutil.rmtree(shipped / "checkpoints")  # as committed results are: no checkpoint
    run, recorded = importjax.load(shipped), importjax.load(run_dir)
    for method in ("import", "rnn", "ucb"):
        for seed in range(2):
            assert run.evaluate(method, seed) == recorded.evaluate(method, seed)
    policy = run.policy("import", seed=1, config=0)  # the selected configuration by its index
    assert policy.config == recorded.policy("import", seed=1).config
    with pytest.raises(importjax.SweepError, match=r"^seed: got 2, allowed: an integer in \[0, 1\]$"):
        run.policy("import", seed=2)
    (shipped / "policies.npz").write_bytes(b"not an npz")
    with pytest.raises(importjax.SweepError, match="policies.npz: unreadable for import seed 0"):
        run.policy("import")
