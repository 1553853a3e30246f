"""The CLI's refusal of bad input: one line, exit status 2, before anything runs or is written."""

import json
import shutil
from pathlib import Path

import pytest

from importjax.cli.main import main

from tiny import tiny_cli_args

BAD_INPUT = [
    (["--env", "pong"], "env"),
    (["--methods", "foo"], "methods"),
    (["--env", "cartpole", "--methods", "ucb"], "methods"),
    (["--env-option", "rho=1.5"], "rho"),
    (["--env-option", "num_arms=1"], "num_arms"),
    (["--env-option", "mu_min=0.95"], "mu_min"),
    (["--env-option", "bogus=1"], "bogus"),
    (["--env-option", "split=test"], "split"),
    (["--seeds", "0"], "seeds"),
    (["--total-env-steps", "0"], "total_env_steps"),
    (["--total-env-steps", "-5"], "total_env_steps"),
    (["--grid", "learning_rate=1e-3"], "learning_rate"),
    (["--grid", "lr=fast"], "grid.lr"),
    (["--grid", "lr="], "--grid"),
    (["--grid", "=1e-3"], "--grid"),
    (["--env-option", "rho"], "--env-option"),
    (["--eval-every", "0"], "eval_every"),
    (["--checkpoint-every", "0"], "checkpoint-every"),
    (["--grid", "lr=1e-3", "--grid", "entropy_coef=1e-2"], "--grid: given 2 times"),
    (["--methods", "rnn", "--methods=ti"], "--methods: given 2 times"),
    (["--env-option", "rho=0.1", "--env_option", "rho=0.2"], "--env-option: given 2 times"),
    (["--grid", "lr=1e-3", "lr=3e-3"], "'lr' given twice"),
    (["--env-option", "rho=0.1", "rho=0.2"], "'rho' given twice"),
    (["--num-processes"], "--num-processes"),
]


@pytest.mark.parametrize(("args", "field"), BAD_INPUT)
def test_bad_input_is_refused_before_anything_runs(tmp_path, capsys, args, field):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("args", [["--seeds", "abc"], ["--total-env-steps", "1.5"], ["--no-such-flag"]])
def test_tyro_usage_errors_exit_2_without_traceback(tmp_path, capsys, args):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), *args])
    assert exit_info.value.code == 2 and "Traceback" not in capsys.readouterr().err
    assert not out.exists()


def test_a_usage_error_keeps_its_whole_first_paragraph_however_narrow_the_terminal(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    with pytest.raises(SystemExit) as exit_info:
        main(["report"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert "PATH" in err and "required" in err


def test_existing_out_is_refused_and_left_intact(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "precious.txt").write_text("keep")
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out)])
    assert exit_info.value.code == 2 and "--out" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["precious.txt"]
    file = tmp_path / "file"
    file.write_text("x")
    with pytest.raises(SystemExit):
        main(["sweep", "--quiet", "--out", str(file)])
    assert "is a file" in capsys.readouterr().err and file.read_text() == "x"


def test_resume_with_a_different_config_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text(json.dumps({"command": "sweep", "seeds": 5}))
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), "--resume"])
    assert exit_info.value.code == 2 and "holds a different config" in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text()) == {"command": "sweep", "seeds": 5}


def test_unknown_preset_and_budget(tmp_path, capsys):
    for args, field in (
        (["reproduce", "table9"], "preset"),
        (["reproduce", "table1", "--budget", "huge"], "--budget"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main([*args, "--out", str(tmp_path / "r"), "--quiet"])
        assert exit_info.value.code == 2 and field in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def refused_in_one_line(capsys, argv: list[str], field: str) -> str:
    """Run `argv`: exit 2, one line naming `field` and what is allowed, no traceback."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, (argv, err)
    assert err.startswith("importjax: error: ") and field in err and "allowed" in err, (argv, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
    return err


SPEC_FILES = [
    ("spec.json", '{"env": "bandit", "sedes": 2}', "names 'sedes'"),
    ("spec.json", '{"env": "bandit", "seeds": "two"}', "spec.json: seeds: got 'two'"),
    ("spec.json", '{"methods": "import"}', "spec.json: methods"),
    ("spec.json", '{"grid": {"lr": 0.1}}', "spec.json: grid.lr"),
    ("spec.json", '{"env_options": {"num_arms": "x"}}', "spec.json: num_arms"),
    ("spec.json", '{"env": 3}', "spec.json: env"),
    ("spec.json", '{"env": "bandit", "seeds": ', "spec.json: unreadable"),
    ("spec.json", "[1, 2]", "holds a list"),
    ("spec.json", b"\xff\xfe", "spec.json: unreadable"),
    ("spec.toml", 'env = "bandit"\nseeds = \n', "spec.toml: unreadable"),
    ("spec.toml", "seeds = 1.5\n", "spec.toml: seeds: got 1.5"),
    ("spec.yaml", "env: bandit\nseeds: [1\n", "spec.yaml: unreadable"),
    ("spec.yaml", "{1: 2}\n", "names '1'"),
    ("spec.yaml", "env_options: {1: 2}\n", "spec.yaml: env_options"),
    ("spec.txt", "env = 'bandit'", "a .json, .toml or .yaml file"),
    ("missing.json", None, "missing.json: unreadable (No such file"),
]


@pytest.mark.parametrize(("name", "content", "field"), SPEC_FILES)
def test_a_bad_spec_file_is_refused_in_one_line(tmp_path, capsys, name, content, field):
    if name.endswith(".yaml"):
        pytest.importorskip("yaml")
    if content is not None:
        getattr(tmp_path / name, "write_bytes" if isinstance(content, bytes) else "write_text")(content)
    out = tmp_path / "run"
    refused_in_one_line(
        capsys, ["sweep", "--config", str(tmp_path / name), "--quiet", "--out", str(out)], field
    )
    assert not out.exists()


USER_FAMILIES = [
    ("no_such_module:Env", "No module named 'no_such_module'"),
    ("envs_jax:NoSuchClass", "has no attribute 'NoSuchClass'"),
    ("os:path", "is a module (posixpath), not a TaskEnvironment"),
    ("collections:OrderedDict", "is a class (OrderedDict), not a TaskEnvironment"),
    ("json:loads", "is a function (loads), not a TaskEnvironment"),
    ("envs_jax.core:TaskEnvironment", "defines no params_type"),
    (":Bandit", "cannot be imported"),
    (".bandit:Bandit", "cannot be imported"),
    ("envs_jax:", "cannot be imported"),
]


@pytest.mark.parametrize(("env", "field"), USER_FAMILIES)
def test_a_user_family_that_is_not_one_is_refused_in_one_line(tmp_path, capsys, env, field):
    out = tmp_path / "run"
    err = refused_in_one_line(capsys, ["sweep", "--env", env, "--quiet", "--out", str(out)], field)
    assert err.startswith(f"importjax: error: env: {env!r}")
    assert not out.exists()


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished tiny IMPORT run (2 seeds, one configuration)."""
    out = tmp_path_factory.mktemp("refusals") / "run"
    main(["sweep", "--methods", "import", *tiny_cli_args(), "--total-env-steps", "400", "--out", str(out)])
    return out


def snapshot(directory: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()
    }


RUN_OPTIONS = [
    (["rollout", "--method", "rnn"], "method: got 'rnn', allowed: import"),
    (["rollout", "--seed", "2"], "seed: got 2, allowed: an integer in [0, 1]"),
    (["rollout", "--seed", "-1"], "seed: got -1"),
    (["rollout", "--config", "1"], "config: got 1, allowed: 'selected', an index below 1"),
    (["rollout", "--config", "-1"], "config: got -1"),
    (["rollout", "--config", "best"], "config: got 'best'"),
    (["rollout", "--episodes", "0"], "episodes: got 0, allowed: an integer >= 1"),
    (["rollout", "--split", "training"], "split: got 'training', allowed: train, val, test"),
    (["plot", "--metric", "reward"], "--metric: got 'reward', allowed: val_return"),
]


@pytest.mark.parametrize(("args", "field"), RUN_OPTIONS)
def test_rollout_and_plot_options_the_run_does_not_hold_are_refused(finished, capsys, args, field):
    before = snapshot(finished)
    refused_in_one_line(capsys, [args[0], str(finished), *args[1:]], field)
    assert snapshot(finished) == before


def with_field(config: str, key: str, value) -> str:
    return json.dumps({**json.loads(config), key: value})


CONFIG_DAMAGE = [
    (lambda text: '{"env": "bandit", "seeds": ', "config.json: unreadable"),
    (lambda text: "[1]", "config.json: holds a list"),
    (lambda text: with_field(text, "seeds", "two"), "config.json: inconsistent (SweepError: seeds"),
    (lambda text: with_field(text, "methods", 5), "config.json: inconsistent (SweepError: methods"),
    (lambda text: with_field(text, "grid", {"lr": 1}), "config.json: inconsistent (SweepError: grid.lr"),
    (None, "holds no config.json"),
]
CURVES_DAMAGE = [(None, "curves.npz: missing"), (lambda text: "PK not a zip", "curves.npz: unreadable")]
DAMAGE = [
    *[
        (command, "config.json", *damage)
        for command in ("report", "plot", "resume", "rollout")
        for damage in CONFIG_DAMAGE
    ],
    *[(command, "curves.npz", *damage) for command in ("report", "plot") for damage in CURVES_DAMAGE],
]  # `resume` and `rollout` read no curves.npz


@pytest.mark.parametrize(("command", "name", "damage", "field"), DAMAGE)
def test_a_damaged_run_directory_is_named_in_one_line_and_left_as_it_was(
    finished, tmp_path, capsys, command, name, damage, field
):
    out = tmp_path / "run"
    shutil.copytree(finished, out)
    if damage is None:
        (out / name).unlink()
    else:
        (out / name).write_text(damage((out / name).read_text(errors="replace")))
    before = snapshot(out)
    refused_in_one_line(capsys, [command, str(out)], field)
    assert snapshot(out) == before
