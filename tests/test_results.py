"""Configuration labels (curves.npz, summary.json): distinct, and read back exactly."""

import pytest

from importjax.sweeps.results import config_label, parse_config_label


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
