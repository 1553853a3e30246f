"""The CLI's refusal of bad input: one line, exit status 2, before anything runs or is written."""

import json

import pytest

from importjax.cli.main import main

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
