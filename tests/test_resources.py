"""The disk a run asks for before it starts, against the bytes its checkpoint and curves.npz take."""

from pathlib import Path

import pytest

import importjax
from importjax.sweeps.resources import files_bytes
from importjax.systems.methods import METHODS

from tiny import TINY_ENV, tiny_grid


def written_bytes(out: Path) -> int:
    """The bytes of a finished run's newest checkpoint (the one its summary.json names) and curves.npz."""
    newest = max((p for p in (out / "checkpoints").iterdir() if p.name.isdigit()), key=lambda p: int(p.name))
    return (
        sum(f.stat().st_size for f in newest.rglob("*") if f.is_file()) + (out / "curves.npz").stat().st_size
    )


def estimated_bytes(out: Path) -> int:
    run = importjax.load(out)
    return files_bytes([group for _, group in importjax.Sweep.create(run.spec).group_runs])


def check_estimate(out: Path) -> None:
    estimate, written = estimated_bytes(out), written_bytes(out)
    assert 0.75 * written <= estimate <= 1.25 * written, (estimate, written)


@pytest.mark.slow
@pytest.mark.parametrize("method", list(METHODS))
def test_the_disk_estimate_is_within_a_quarter_of_what_a_run_writes(method, tmp_path):
    out = tmp_path / method
    spec = dict(env="bandit", env_options=TINY_ENV, methods=[method], seeds=2, total_env_steps=1200)
    importjax.sweep(
        **spec, grid=tiny_grid([method]), eval_every=2, eval_episodes=10, evals_per_chunk=4, out=out
    )
    check_estimate(out)
