"""The interval estimates against rliable's own, and the verdicts read from them."""

import numpy as np
import pytest
from rliable import library, metrics

from importjax.io.report import intervals_markdown, plot_intervals
from importjax.sweeps import intervals
from importjax.sweeps.intervals import Interval, against_paper, verdict

RNG = np.random.default_rng(7)
X, Y = RNG.normal(1.0, 1.0, 10), RNG.normal(0.0, 1.0, 10)


def rliable_interval(scores, func, reps):
    np.random.seed(intervals.SEED)  # rliable's bootstraps draw from numpy's global generator
    points, bounds = library.get_interval_estimates(
        {"x": scores}, func, reps=reps, random_state=np.random.RandomState(intervals.SEED)
    )
    return float(np.ravel(points["x"])[0]), *np.ravel(bounds["x"])


def test_mean_interval_is_rliables_for_the_same_bootstrap_seed():
    ours = intervals.mean_interval(X)
    theirs = rliable_interval(X.reshape(-1, 1), lambda s: np.array([np.mean(s)]), intervals.REPS)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)
    assert ours.low < X.mean() < ours.high
    assert intervals.mean_interval(X) == ours  # the same every time, whatever numpy's global state
    np.random.seed(123)
    assert intervals.mean_interval(X) == ours


def test_iqm_interval_is_rliables():
    scores = RNG.normal(size=(10, 3))
    ours = intervals.iqm_interval(scores)
    theirs = rliable_interval(scores, lambda s: np.array([metrics.aggregate_iqm(s)]), intervals.REPS)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)


def test_probability_of_improvement_is_rliables_ties_included():
    x, y = np.array([[1.0, 2], [3, 2], [3, 5]]), np.array([[3.0, 2], [0, 2], [1, 7], [3, 1]])
    assert intervals.probability_of_improvement(x, y) == pytest.approx(
        metrics.probability_of_improvement(x, y)
    )
    assert intervals.probability_of_improvement(y, y) == 0.5


def test_improvement_interval_is_rliables_for_the_same_bootstrap_seed(monkeypatch):
    monkeypatch.setattr(intervals, "REPS", 300)  # rliable's Mann-Whitney form takes seconds per 1,000
    ours = intervals.improvement_interval(X, Y)
    theirs = rliable_interval([X.reshape(-1, 1), Y.reshape(-1, 1)], metrics.probability_of_improvement, 300)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)


@pytest.mark.parametrize(
    ("interval", "expected"),
    [
        (Interval(0.6, 0.45, 0.8), "level"),  # straddles 0.5
        (Interval(0.5, 0.5, 0.5), "level"),
        (Interval(0.8, 0.55, 0.95), "ahead"),
        (Interval(0.2, 0.05, 0.45), "behind"),
    ],
)
def test_verdict_by_where_the_interval_lies_against_one_half(interval, expected):
    assert verdict(interval) == expected


def test_against_the_paper_by_where_its_mean_falls():
    cell = Interval(10.0, 9.0, 11.0)
    assert against_paper(9.5, cell) == "within the paper's range"
    assert against_paper(12.0, cell) == "below"
    assert against_paper(8.0, cell) == "above"


def test_intervals_table_compares_every_method_with_import():
    cells = {"import": X, "rnn": Y, "ti": X + 0.01, "ts": np.full(10, np.nan)}
    table = intervals_markdown(cells, "bandit")
    rows = {line.split(" | ")[0].strip("| "): line for line in table.splitlines() if line.startswith("| ")}
    assert rows["RNN"].endswith("| ahead |")
    assert rows["TI"].endswith("| level |")
    assert "diverged" in rows["TS"]
    assert rows["IMPORT(β>0)"].endswith("| — | — |")


def test_interval_figure_draws_the_methods_with_finite_cells(tmp_path):
    from PIL import Image

    plot_intervals(tmp_path / "intervals.png", {"import": X, "rnn": Y, "ts": np.full(10, np.nan)}, "bandit")
    image = Image.open(tmp_path / "intervals.png")
    assert image.format == "PNG" and image.width > 400
