"""Configuration labels (curves.npz, summary.json): distinct, and read back exactly; curves.npz's
records read back as written."""

import dataclasses

import numpy as np
import pytest

from importjax.io import curves
from importjax.io.curves import read_curves, write_curves
from importjax.sweeps.results import MethodResult, config_label, parse_config_label


@pytest.mark.parametrize(
    "config, label",
    [
        ({"lr": 0.0003, "beta": 1, "entropy_coef": 0.001}, "beta=1,entropy_coef=0.001,lr=0.0003"),
        ({"lr": 2.5e-05, "window": 1000000}, "lr=2.5e-05,window=1e+06"),
    ],
)
def test_labels_are_the_short_form_where_it_is_exact(config, label):
    assert config_label(config) == label
    assert parse_config_label(label) == config


def test_values_that_differ_beyond_six_digits_get_distinct_labels():
    close = [{"lr": 0.1234567}, {"lr": 0.1234568}, {"lr": 0.1 + 0.2}, {"lr": 0.3}, {"window": 1234567}]
    labels = [config_label(config) for config in close]
    assert len(set(labels)) == len(labels)
    for config, label in zip(close, labels, strict=True):
        assert parse_config_label(label) == config


def long_run(evaluations: int) -> MethodResult:
    """One configuration, two seeds, the second stopped early: returns and an `entropy` diagnostic."""
    steps = np.arange(1, evaluations + 1, dtype=float)[None, None].repeat(2, 1)
    valid = np.ones(steps.shape, bool)
    valid[0, 1, evaluations // 2 :] = False
    return MethodResult(
        "import", [{"lr": 0.001}], steps, -steps, steps, valid, np.zeros((1, 2), bool),
        diagnostics={"entropy": steps / evaluations},
    )  # fmt: skip


def test_long_runs_keep_every_return_and_a_thinned_diagnostic_with_the_last(tmp_path, monkeypatch):
    monkeypatch.setattr(curves, "DIAGNOSTIC_EVALUATIONS", 4)
    write_curves(tmp_path / "curves.npz", {"import": long_run(10)})
    back = read_curves(tmp_path / "curves.npz")["import"]
    assert back.val_return.shape == (1, 2, 10) and (back.val_return[0, 0] == -np.arange(1, 11)).all()
    entropy = back.diagnostics["entropy"][0, 0]
    assert np.flatnonzero(np.isfinite(entropy)).tolist() == [0, 3, 6, 9]  # every 3rd, back from the last
    assert entropy[9] == 1.0 and entropy[3] == 0.4
    write_curves(tmp_path / "again.npz", {"import": back})  # written again: the same bytes
    assert (tmp_path / "again.npz").read_bytes() == (tmp_path / "curves.npz").read_bytes()


def test_runs_within_the_cap_keep_every_diagnostic(tmp_path):
    write_curves(tmp_path / "curves.npz", {"import": long_run(10)})
    entropy = read_curves(tmp_path / "curves.npz")["import"].diagnostics["entropy"]
    assert np.isfinite(entropy[0, 0]).all() and np.isfinite(entropy[0, 1, :5]).all()


def test_env_steps_are_stored_once_where_every_run_shares_them(tmp_path):
    stopped = long_run(10)  # its second seed stops early: the seed axis stays
    same = dataclasses.replace(stopped, valid=np.ones_like(stopped.valid))
    write_curves(tmp_path / "curves.npz", {"import": same, "ti": dataclasses.replace(stopped, method="ti")})
    with np.load(tmp_path / "curves.npz") as data:
        assert data["import.env_steps"].shape == (1, 1, 10) and data["ti.env_steps"].shape == (1, 2, 10)
    back = read_curves(tmp_path / "curves.npz")
    assert (back["import"].env_steps == same.env_steps).all()
    assert (back["ti"].env_steps[0, 1, :5] == np.arange(1, 6)).all()
