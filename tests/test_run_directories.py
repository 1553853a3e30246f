"""Run directories that are never left partial, damaged ones diagnosed, one writer per run, the stall
watchdog."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from importjax.cli.main import main
from importjax.io.directory import new_directory, writer_lock
from importjax.io.runner import RunOptions, run_sweep
from importjax.paper.reproduction import Reproduction, reproduce
from importjax.sweeps.spec import SweepSpec
from importjax.sweeps.sweep import Sweep

from tiny import TINY_ENV, TINY_GRID, tiny_cli_args

TINY = tiny_cli_args(evals_per_chunk=1)


def fail_after(chunks: int):
    """A progress callback that raises once `chunks` chunks are done: a fault in the middle of a run."""

    def progress(sweep, chunk, elapsed):
        if chunk >= chunks:
            raise RuntimeError("injected failure")

    return progress


def tiny_sweep(total_env_steps: int, out: Path) -> tuple[Sweep, Path, dict]:
    """`run_sweep`'s sweep, directory and config of a tiny run."""
    spec = SweepSpec("bandit", TINY_ENV, ("import",), 2, total_env_steps, TINY_GRID, 5, 10, 1)
    return Sweep.create(spec), out, {"command": "sweep", **spec.to_json()}


def test_a_failure_before_the_first_checkpoint_leaves_nothing(tmp_path):
    out = tmp_path / "deep" / "run"
    options = RunOptions(checkpoint_every=2, progress=fail_after(1))  # fails after chunk 1, unsaved
    with pytest.raises(RuntimeError, match="injected"):
        run_sweep(*tiny_sweep(400, out), options=options)
    assert not list(tmp_path.iterdir())


def test_a_failure_later_leaves_a_run_that_resume_finishes(tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="injected"):
        run_sweep(*tiny_sweep(800, out), options=RunOptions(progress=fail_after(2)))
    assert f"continue with: importjax resume {out}" in capsys.readouterr().err
    assert (out / "config.json").is_file() and not (out / "summary.json").exists()
    main(["resume", str(out), "--quiet"])
    assert json.loads((out / "summary.json").read_text())["total_env_steps"] == 800


def stopped_run(directory: Path, **grid) -> Path:
    """A tiny run stopped after its first checkpoint."""
    spec = SweepSpec("bandit", TINY_ENV, ("import",), 2, 800, {**TINY_GRID, **grid}, 5, 10, 1)
    config = {"command": "sweep", **spec.to_json()}
    assert run_sweep(Sweep.create(spec), directory, config, options=RunOptions(stop_after=1)) is None
    return directory


def snapshot(directory: Path) -> dict[str, bytes]:
    files = sorted(p for p in directory.rglob("*") if p.is_file())
    return {str(p.relative_to(directory)): p.read_bytes() for p in files}


def refused(capsys, argv: list[str], names: str) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert names in err and "Traceback" not in err


@pytest.mark.parametrize("damage", ["not json {", "[1, 2]", '{"command": "sweep", "env": "pong"}'])
def test_a_damaged_config_json_is_named_and_nothing_changes(tmp_path, capsys, damage):
    out = stopped_run(tmp_path / "run")
    (out / "config.json").write_text(damage)
    before = snapshot(out)
    for argv in (["resume", str(out)], ["report", str(out)]):
        refused(capsys, argv, "config.json")
    refused(capsys, ["plot", str(out)], "config.json")
    refused(capsys, ["sweep", "--quiet", "--out", str(out), "--resume", *TINY], "config.json")
    assert snapshot(out) == before


def test_damaged_results_and_foreign_checkpoints_are_named_and_nothing_changes(tmp_path, capsys):
    out = stopped_run(tmp_path / "run")
    foreign = stopped_run(tmp_path / "foreign", hidden_size=[16])
    for step in (out / "checkpoints").iterdir():
        if step.name.isdigit():
            shutil.rmtree(step)
    for step in (foreign / "checkpoints").iterdir():
        if step.name.isdigit():
            os.rename(step, out / "checkpoints" / step.name)
    before = snapshot(out)
    refused(capsys, ["resume", str(out), "--quiet"], "checkpoints: no checkpoint matches this sweep")
    assert snapshot(out) == before
    done = tmp_path / "done"
    main(["sweep", "--methods", "import", *TINY, "--total-env-steps", "400", "--out", str(done)])
    summary = json.loads((done / "summary.json").read_text())
    no_env = {k: v for k, v in summary.items() if k != "env"}
    text_mean = {**summary, "methods": {"import": {**summary["methods"]["import"], "test_return_mean": "x"}}}
    damaged = [
        ("summary.json", '{"schema": 1}'),
        ("summary.json", '{"schema": 1, "methods": {"rnn": {}}}'),
        ("summary.json", json.dumps(no_env)),
        ("summary.json", json.dumps(text_mean)),
        ("curves.npz", "PK not a zip"),
    ]
    for name, damage in damaged:
        kept = (done / name).read_bytes()
        (done / name).write_text(damage)
        before = snapshot(done)
        for command in ("report", "plot"):
            refused(capsys, [command, str(done)], name)
        assert snapshot(done) == before
        (done / name).write_bytes(kept)


def test_one_writer_per_run_directory_and_a_crashed_writers_lock_is_free(tmp_path, capsys):
    out = stopped_run(tmp_path / "run")
    holder = textwrap.dedent(
        f"""
        import sys
        from importjax.io.directory import writer_lock
        with writer_lock({str(out)!r}):
            print("held", flush=True)
            sys.stdin.read()
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", holder], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout.readline().strip() == "held"
        before = snapshot(out)
        refused(capsys, ["resume", str(out), "--quiet"], f"is being written by process {process.pid}")
        assert {k: v for k, v in snapshot(out).items() if k != ".lock"} == {
            k: v for k, v in before.items() if k != ".lock"
        }
    finally:
        process.kill()  # a crash: the kernel releases its lock
        process.wait()
    with writer_lock(out):
        pass
    main(["resume", str(out), "--quiet"])
    assert (out / "summary.json").is_file()


WATCHED = """
import sys, time
from importjax.sweeps.backend import Watchdog
with Watchdog(0.5, lambda: "stalled", interval=0.1):
    if sys.argv[1] == "idle":
        time.sleep(10)
    else:
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            pass
print("finished")
"""


def test_the_watchdog_ends_an_idle_process_and_spares_a_busy_one():
    idle = subprocess.run([sys.executable, "-c", WATCHED, "idle"], capture_output=True, text=True, timeout=60)
    assert idle.returncode == 3 and idle.stderr.strip() == "stalled" and "finished" not in idle.stdout
    busy = subprocess.run([sys.executable, "-c", WATCHED, "busy"], capture_output=True, text=True, timeout=60)
    assert busy.returncode == 0 and busy.stdout.strip() == "finished"


@pytest.mark.slow  # a maze reproduction's chunk; a sweep's early failure is in the default suite
def test_a_reproduction_that_fails_before_its_first_checkpoint_leaves_nothing(tmp_path):
    out = tmp_path / "maze"

    def run_setting(sweep, directory, config, resume, options):
        options = dataclasses.replace(options, checkpoint_every=2, progress=fail_after(1))
        run_sweep(sweep, directory, config, resume, options)

    with pytest.raises(RuntimeError, match="injected"):
        reproduction = Reproduction("maze2d-a", "3200", 1, eval_episodes=10, eval_every=1)  # 4 chunks
        reproduce(reproduction, out, False, run_setting=run_setting)
    assert not out.exists()


def test_a_failed_new_run_removes_its_own_directory_only(tmp_path):
    sibling = tmp_path / "new" / "b" / "checkpoints" / "1"
    with pytest.raises(KeyboardInterrupt), new_directory(tmp_path / "new" / "a", resume=False):
        sibling.mkdir(parents=True)  # another run, started meanwhile in the same new parent
        raise KeyboardInterrupt
    assert sibling.is_dir() and not (tmp_path / "new" / "a").exists()


def test_an_interrupt_while_the_first_checkpoint_is_written_leaves_a_resumable_run(tmp_path, capsys):
    spec = SweepSpec("bandit", TINY_ENV, ("import",), 2, 800, TINY_GRID, 5, 10, 1)
    out = tmp_path / "run"

    def interrupt(sweep, chunk, elapsed):
        raise KeyboardInterrupt  # right after the first (asynchronous) save starts

    with pytest.raises(KeyboardInterrupt):
        options = RunOptions(progress=interrupt)
        run_sweep(Sweep.create(spec), out, {"command": "sweep", **spec.to_json()}, options=options)
    assert f"continue with: importjax resume {out}" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["1"]
    main(["resume", str(out), "--quiet"])
    assert (out / "summary.json").is_file()
