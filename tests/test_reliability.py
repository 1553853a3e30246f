"""Reliability: exact resume after SIGKILL, SIGTERM or SIGINT, corrupted checkpoints, isolated divergence,
atomic writes."""

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import importjax
from importjax.cli.main import main
from importjax.io.checkpoints import checkpoint_manager, restore_latest
from importjax.io.directory import RunDirectory
from importjax.io.report import write_atomic
from importjax.sweeps.sweep import Sweep

from tiny import tiny_cli_args

SWEEP = ["sweep", "--methods", "import", *tiny_cli_args(evals_per_chunk=1)]


def finished_steps(out: Path) -> list[int]:
    root = out / "checkpoints"
    return sorted(int(p.name) for p in root.iterdir() if p.name.isdigit()) if root.is_dir() else []


@pytest.mark.slow
def test_sigkill_at_a_random_moment_then_resume_equals_an_uninterrupted_run(tmp_path):
    budget = ["--total-env-steps", "16000"]  # 400 updates, 80 chunks, a checkpoint after each
    reference, killed = tmp_path / "reference", tmp_path / "killed"
    main([*SWEEP, *budget, "--out", str(reference)])
    process = subprocess.Popen(
        [sys.executable, "-m", "importjax.cli.main", *SWEEP, *budget, "--out", str(killed)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while not finished_steps(killed) and process.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(random.Random(os.getpid()).uniform(0.0, 1.0))  # somewhere later, maybe mid-write
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (killed / "summary.json").exists(), "the run finished before it could be killed"
    main([*SWEEP, *budget, "--out", str(killed), "--resume"])
    for name in ("summary.json", "curves.npz", "table.md"):
        assert (reference / name).read_bytes() == (killed / name).read_bytes()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("signals") / "reference"
    main([*SWEEP, *SIGNAL_BUDGET, "--out", str(out)])
    return out


SIGNAL_BUDGET = ["--total-env-steps", "1200"]  # 30 updates, 6 chunks, a checkpoint after each


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_and_sigint_stop_at_a_checkpoint_and_resume_equals_an_uninterrupted_run(
    tmp_path, uninterrupted, signum, status
):
    stopped = tmp_path / "stopped"
    process = subprocess.Popen(
        [sys.executable, "-m", "importjax.cli.main", *SWEEP, *SIGNAL_BUDGET, "--out", str(stopped)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # As a batch script's `importjax sweep ... &` starts: with SIGINT ignored.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    deadline = time.time() + 300
    while not finished_steps(stopped) and process.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    process.send_signal(signum)
    err = process.communicate(timeout=300)[1]
    assert process.returncode == status, err
    assert not (stopped / "summary.json").exists(), "the run finished before it could be stopped"
    assert finished_steps(stopped) and f"continue with: importjax resume {stopped}" in err
    main(["resume", str(stopped), "--quiet"])
    for name in ("summary.json", "curves.npz", "table.md"):
        assert (uninterrupted / name).read_bytes() == (stopped / name).read_bytes(), name


def test_corrupted_latest_checkpoint_falls_back_to_the_previous_one(tmp_path, capsys):
    budget = ["--total-env-steps", "2000"]
    out = tmp_path / "run"
    main([*SWEEP, *budget, "--out", str(out)])
    expected = {name: (out / name).read_bytes() for name in ("summary.json", "curves.npz")}
    latest = out / "checkpoints" / str(finished_steps(out)[-1])
    for path in latest.rglob("*"):
        if path.is_file() and path.stat().st_size > 0:
            path.write_bytes(b"\0garbage" * 8)
    (out / "summary.json").unlink()
    main([*SWEEP, *budget, "--out", str(out), "--resume"])
    assert "unreadable" in capsys.readouterr().err
    assert {name: (out / name).read_bytes() for name in expected} == expected
    # The damaged one is set aside, its chunk saved again, and the older readable one kept beside it.
    assert (out / "checkpoints" / f"unreadable-{latest.name}").is_dir()
    assert finished_steps(out)[-1] == int(latest.name) and len(finished_steps(out)) == 2
    (out / "summary.json").unlink()
    main([*SWEEP, *budget, "--out", str(out), "--resume"])
    assert "unreadable" not in capsys.readouterr().err
    assert {name: (out / name).read_bytes() for name in expected} == expected


def test_results_so_far_read_the_steps_a_run_still_going_has_now(tmp_path):
    out = tmp_path / "run"
    main([*SWEEP, "--total-env-steps", "2000", "--out", str(out)])
    (out / "summary.json").unlink()  # as if still going
    run = RunDirectory.load(out)
    sweep = Sweep.create(run.spec, check_memory=False)
    sweep.start()
    manager = checkpoint_manager(out, read_only=True)  # lists the two steps there are now
    # The run goes on: it writes two newer checkpoints and removes the two listed.
    for step in finished_steps(out):
        (out / "checkpoints" / str(step)).rename(out / "checkpoints" / str(step + 100))
    try:
        assert restore_latest(manager, sweep) > 0
    finally:
        manager.close()


def test_a_diverging_config_is_reported_and_the_others_are_untouched():
    kwargs = dict(
        env_options={"num_arms": 3, "max_steps_in_episode": 10, "rho": 0.2},
        methods=["import"],
        seeds=2,
        total_env_steps=2000,
        eval_every=5,
        eval_episodes=10,
        evals_per_chunk=2,
    )
    grid = {"episodes_per_update": [4], "hidden_size": [8], "task_embedding_size": [4]}
    # η = 1e38 overflows float32 at the first update; η = 1e3 merely saturates the tanh units
    # (Adam and clipping bound every step), so it does not diverge.
    with_bad = importjax.sweep("bandit", grid={**grid, "lr": [1e-3, 1e38, 3e-3]}, **kwargs)
    without = importjax.sweep("bandit", grid={**grid, "lr": [1e-3, 3e-3]}, **kwargs)
    bad, good = with_bad.methods["import"], without.methods["import"]
    assert bad.diverged[1].all() and not bad.diverged[[0, 2]].any()
    assert np.isnan(bad.val_return[1][bad.valid[1]]).all()
    for field in ("val_return", "test_return", "env_steps"):
        np.testing.assert_array_equal(getattr(bad, field)[[0, 2]], getattr(good, field))
    summary = with_bad.summary()["methods"]["import"]
    assert [c["lr"] for c in summary["diverged_configs"]] == [1e38]
    assert summary["best_config"]["lr"] != 1e38
    json.dumps(summary, allow_nan=False)  # summary.json stays valid JSON


def test_an_interrupted_write_leaves_the_previous_file_intact(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    write_atomic(target, "previous")

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, "new and half written")
    assert target.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary file left behind
    shutil.rmtree(tmp_path / "none", ignore_errors=True)


def test_result_files_get_the_usual_permissions(tmp_path):
    target = tmp_path / "table.md"
    previous = os.umask(0o022)
    try:
        write_atomic(target, "| a |")
    finally:
        os.umask(previous)
    assert target.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
