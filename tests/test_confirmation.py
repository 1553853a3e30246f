"""`importjax confirm`: the selected configuration of every method, retrained exactly on fresh seeds."""

import json
import shutil

import numpy as np
import pytest

import importjax
from importjax.cli.main import main
from importjax.errors import SweepError

from tiny import TINY_ENV, tiny_grid

METHODS = ("import", "rnn")


def tiny(out=None, seeds=2, grid=None, **kwargs):
    return importjax.sweep(
        "bandit", TINY_ENV, methods=list(METHODS), seeds=seeds, total_env_steps=800,
        grid={**tiny_grid(METHODS), "lr": [1e-3, 3e-2]} if grid is None else grid,
        eval_every=5, eval_episodes=10, evals_per_chunk=2, out=out, **kwargs,
    )  # fmt: skip


@pytest.fixture(scope="module")
def selection(tmp_path_factory):
    out = tmp_path_factory.mktemp("confirm") / "selection"
    tiny(out)
    return out


def test_confirmation_retrains_each_selected_configuration_on_the_next_seeds(selection):
    summary = json.loads((selection / "summary.json").read_text())["methods"]
    confirmed = importjax.confirm(selection, seeds=2)[str(selection) + "-confirmed"]
    config = json.loads((selection.parent / "selection-confirmed" / "config.json").read_text())
    assert config["command"] == "confirm" and config["first_seed"] == 2 and config["seeds"] == 2
    selected = {name: {k: [v] for k, v in summary[name]["best_config"].items()} for name in METHODS}
    assert config["method_grids"] == selected
    # Each selected configuration on 4 seeds from 0: its seeds 2-3 are the confirmation's, bit for bit.
    four = tiny(seeds=4, grid={}, method_grids=selected)
    for name in METHODS:
        assert confirmed.summary()["methods"][name]["best_config"] == summary[name]["best_config"]
        ours, theirs = confirmed.methods[name], four.methods[name]
        np.testing.assert_array_equal(ours.val_return[0], theirs.val_return[0, 2:])
        np.testing.assert_array_equal(ours.test_return[0], theirs.test_return[0, 2:])


def test_confirmation_refuses_seeds_of_the_selection_and_an_existing_out(selection, tmp_path, capsys):
    with pytest.raises(SweepError, match="--first-seed: seeds 1..2 overlap the selection's 0..1"):
        importjax.confirm(selection, seeds=2, first_seed=1, out=tmp_path / "c")
    assert not (tmp_path / "c").exists()
    (tmp_path / "taken").mkdir()
    for args, said in [
        ([str(selection), "--out", str(tmp_path / "taken")], "exists"),
        ([str(tmp_path / "taken")], "holds no config.json"),  # not a run directory
        ([str(selection), "--seeds", "0"], "--seeds"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main(["confirm", "--quiet", *args])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and said in err and len(err.strip().splitlines()) == 1, err


def test_confirmation_refuses_an_unfinished_run(selection, tmp_path):
    shutil.copytree(selection, tmp_path / "run")
    (tmp_path / "run" / "summary.json").unlink()  # a run stopped before its results
    with pytest.raises(SweepError, match="has not finished"):
        importjax.confirm(tmp_path / "run")
    assert not (tmp_path / "run-confirmed").exists()


@pytest.mark.parametrize(
    ("method_grids", "said"),
    [
        ({"ti": {"lr": [1e-3]}}, "method_grids: 'ti' is not a method of the sweep; allowed: import, rnn"),
        ({"rnn": {"beta": [1.0]}}, "method_grids.rnn.beta: read by none of the methods rnn"),
        ({"rnn": {"lr": [-1.0]}}, "method_grids.rnn.lr: got -1.0"),
        ({"rnn": [1e-3]}, "method_grids.rnn: got [0.001], allowed: a mapping"),
    ],
)
def test_a_method_grid_is_checked_as_the_grid_is(method_grids, said):
    with pytest.raises(SweepError, match="^" + said.replace("[", r"\[").replace(".", r"\.")):
        importjax.SweepSpec("bandit", TINY_ENV, METHODS, method_grids=method_grids)


def test_a_method_grid_replaces_the_grid_for_its_method_only():
    spec = importjax.SweepSpec(
        "bandit", TINY_ENV, METHODS, grid={"lr": [1e-3, 3e-3]}, method_grids={"rnn": {}}
    )
    plans = importjax.Sweep.create(spec).plans
    assert [c["lr"] for c in plans["import"].configs] == [1e-3, 3e-3]
    assert len(plans["rnn"].configs) == 1
    assert importjax.SweepSpec.from_json(json.loads(json.dumps(spec.to_json()))) == spec
