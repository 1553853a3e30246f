"""Faults: a full disk or failed write at any file, a damaged checkpoint, grid keys nobody reads, the
memory limit of a cgroup, and the watchdog against a process blocked on its output."""

import errno
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from importjax.cli.main import main
from importjax.errors import SweepError, WriteError
from importjax.io.directory import sweep_config
from importjax.io.runner import RunOptions, run_sweep
from importjax.sweeps import resources
from importjax.sweeps.backend import ExecutionPolicy
from importjax.sweeps.spec import SweepSpec
from importjax.sweeps.sweep import Sweep

from tiny import TINY_ENV, TINY_GRID, tiny_cli_args

BUDGET = ["--total-env-steps", "800"]  # 20 updates, 4 chunks, a checkpoint after each
SWEEP = ["sweep", "--methods", "import", *tiny_cli_args(evals_per_chunk=1), *BUDGET]
SPEC = SweepSpec("bandit", TINY_ENV, ("import",), 2, 800, TINY_GRID, 5, 10, 1)
RESULTS = ("summary.json", "curves.npz", "table.md")


def steps(out: Path) -> list[int]:
    return sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit())


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference") / "run"
    main([*SWEEP, "--out", str(out)])
    return out


def same_results(a: Path, b: Path) -> bool:
    return all((a / name).read_bytes() == (b / name).read_bytes() for name in RESULTS)


@pytest.fixture
def disk(tmp_path) -> Path:
    """A 3 MB file system of 400 inodes (a tmpfs: needs root; skipped where mounting is not allowed)."""
    point = tmp_path / "disk"
    point.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m,nr_inodes=400", "tmpfs", str(point)],
                             capture_output=True)  # fmt: skip
    if mounted.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    yield point
    subprocess.run(["umount", "-l", str(point)], check=False)


def fill(point: Path, leave: int = 0) -> Path:
    """Take all but `leave` bytes of `point`'s file system; the filler file to delete to free them."""
    filler = point / "filler"
    with open(filler, "wb") as f, pytest.raises(OSError):
        while shutil.disk_usage(point).free > leave:
            f.write(b"\1" * min(2**16, max(shutil.disk_usage(point).free - leave, 4096)))
            f.flush()
        raise OSError(errno.ENOSPC, "full")
    return filler


def take_inodes(point: Path) -> Path:
    """Use every free inode of `point`'s file system (bytes stay free: Orbax's own write fails)."""
    folder = point / "inodes"
    folder.mkdir()
    with pytest.raises(OSError):
        for i in range(10**6):
            (folder / str(i)).touch()
    return folder


# The default suite runs one case of each fault; the others run with -m slow (the same mechanism).
@pytest.mark.parametrize("full", ["bytes", pytest.param("inodes", marks=pytest.mark.slow)])
def test_a_disk_full_after_a_checkpoint_stops_in_one_line_and_resume_equals_an_uninterrupted_run(
    disk, reference, full, capfd
):
    out, fillers = disk / "run", []

    def fill_after_the_first_chunk(sweep, chunk, seconds):
        if chunk == 1:
            for _ in range(300):  # once the first checkpoint has committed
                if (out / "checkpoints" / "1").is_dir():
                    break
                time.sleep(0.1)
            fillers.append(fill(disk) if full == "bytes" else take_inodes(disk))

    capfd.readouterr()
    with pytest.raises(WriteError) as stopped:
        config = sweep_config(SPEC, command="sweep")
        run_sweep(Sweep.create(SPEC), out, config, options=RunOptions(progress=fill_after_the_first_chunk))
    message = str(stopped.value)
    assert "\n" not in message and message.startswith(f"{out / 'checkpoints'}/"), message
    if full == "bytes":  # refused before Orbax writes: the space it needs is named
        assert "MB free, it needs about" in message, message
    else:
        assert "No space left on device" in message, message
    printed = capfd.readouterr().err.strip().splitlines()
    time.sleep(1)  # the failed save's own writes end (they may print: the CLI leaves at once)
    assert len(printed) <= 1, printed  # the resume hint; none of Orbax's tracebacks
    assert steps(out) == [1] and not (out / "summary.json").exists()  # the first checkpoint, intact
    for filler in fillers:
        shutil.rmtree(filler) if filler.is_dir() else filler.unlink()
    main(["resume", str(out), "--quiet"])
    assert same_results(reference, out)


def test_a_run_is_refused_in_one_line_where_its_first_checkpoint_would_not_fit(disk, capsys):
    fill(disk, leave=200_000)
    with pytest.raises(SystemExit) as refused:
        main([*SWEEP, "--out", str(disk / "run")])
    assert refused.value.code == 5  # WRITE_FAILED_EXIT
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(
        f"importjax: error: --out: {disk / 'run'} has 0 MB free, the run's first checkpoint"
    )
    assert not (disk / "run").exists()


@pytest.mark.parametrize(
    "name",
    [
        "curves.npz",
        *(
            pytest.param(n, marks=pytest.mark.slow)
            for n in ("table.md", "curves.png", "summary.json", "config.json")
        ),
    ],
)
def test_a_failed_results_write_stops_in_one_line_and_resume_equals_an_uninterrupted_run(
    tmp_path, reference, name, monkeypatch, capsys
):
    # The seam: os.replace, where every results file commits (io.files.write_atomic); a real full disk
    # cannot fail one chosen file. ENOSPC from write() takes the same path.
    replace = os.replace

    def no_space_for(source, target):
        if Path(target).name == name:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        replace(source, target)

    out = tmp_path / "run"
    monkeypatch.setattr(os, "replace", no_space_for)
    with pytest.raises(SystemExit) as stopped:
        main([*SWEEP, "--out", str(out)])
    monkeypatch.setattr(os, "replace", replace)
    assert stopped.value.code == 5
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) <= 2 and lines[-1].startswith(
        f"importjax: error: {out / name}: not written (No space"
    ), lines
    if name == "config.json":  # before any checkpoint: nothing is left behind
        assert not out.exists()
        return
    assert not (out / "summary.json").exists() and steps(out)  # the checkpoints are kept
    assert not [p for p in out.iterdir() if p.name.startswith(".") and p.name != ".lock"]  # no temporary
    main(["resume", str(out), "--quiet"])
    assert same_results(reference, out)


@pytest.mark.parametrize(
    "damage", ["truncated", *(pytest.param(d, marks=pytest.mark.slow) for d in ("missing shard", "foreign"))]
)
def test_a_damaged_newest_checkpoint_is_skipped_in_one_line(tmp_path, reference, damage, capsys):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    (out / "summary.json").unlink()
    newest, older = steps(out)[-1], steps(out)[-2]
    files = sorted(p for p in (out / "checkpoints" / str(newest) / "states").rglob("*") if p.is_file()
                   and "ocdbt" in str(p) and p.stat().st_size > 64)  # fmt: skip
    if damage == "truncated":
        files[0].write_bytes(files[0].read_bytes()[:10])
    elif damage == "missing shard":
        files[0].unlink()
    else:  # another sweep's checkpoint (another hidden size) in its place
        other = tmp_path / "other"
        main([*(a.replace("hidden_size=8", "hidden_size=4") for a in SWEEP), "--out", str(other)])
        shutil.rmtree(out / "checkpoints" / str(newest))
        shutil.copytree(other / "checkpoints" / str(steps(other)[-1]), out / "checkpoints" / str(newest))
    capsys.readouterr()
    main(["resume", str(out), "--quiet"])
    notes = [line for line in capsys.readouterr().err.splitlines() if "checkpoint" in line]
    assert len(notes) == 2, notes  # the skipped one, and where it was set aside
    assert notes[0].startswith(f"importjax: note: checkpoint {newest} is unreadable (")
    assert notes[0].endswith(f"); resuming from checkpoint {older}"), notes
    assert same_results(reference, out)


def test_grid_keys_no_method_reads_are_refused_naming_the_methods_that_do():
    with pytest.raises(SweepError) as refused:
        SweepSpec(methods=("rnn",), grid={"beta": [0.1]})
    assert str(refused.value) == (
        "grid.beta: read by none of the methods rnn; allowed: a key one of them reads (beta is read by "
        "ti, import)"
    )
    with pytest.raises(SweepError, match="grid.beta: read by none of the methods import-b0, ucb"):
        SweepSpec(methods=("import-b0", "ucb"), grid={"beta": [0.1]})  # IMPORT(β=0) fixes β
    SweepSpec(methods=("rnn", "import"), grid={"beta": [0.1]})  # read by one of them
    # A critic key under REINFORCE (which drops it) is accepted: the paper's one grid names it there.
    SweepSpec(methods=("rnn",), grid={"critic_coef": [0.5]}, algorithm="reinforce")


def cgroup(tmp_path: Path, **files: str) -> Path:
    for name, text in files.items():
        (tmp_path / name.replace("_", ".", 1)).write_text(text)
    return tmp_path


def test_the_memory_check_is_bounded_by_the_cgroup_limit(tmp_path, monkeypatch):
    for name in ("v2", "v1/memory", "none"):
        (tmp_path / name).mkdir(parents=True)
    v2 = cgroup(tmp_path / "v2", memory_max="300000000", memory_current="100000000",
                memory_stat="inactive_file 50000000\n")  # fmt: skip
    assert resources.cgroup_available(v2) == 250_000_000  # the page cache it may reclaim is not counted
    assert resources.available_bytes(v2) <= 250_000_000
    v1 = tmp_path / "v1"
    cgroup(v1 / "memory", **{"memory_limit_in_bytes": "2000", "memory_usage_in_bytes": "1000"})
    assert resources.cgroup_available(v1) == 1000
    unlimited = cgroup(tmp_path / "none", memory_max="max\n", memory_current="5\n")
    assert resources.cgroup_available(unlimited) is None
    runs = [run for _, run in Sweep.create(SPEC).group_runs]
    with pytest.raises(SweepError, match=r"memory: the plan needs about .* GiB \(estimate, per process\)"):
        resources.check_memory(runs, 1, cgroup=v1)
    monkeypatch.setenv("IMPORTJAX_CGROUP", str(v1))  # the variable names the cgroup of the CLI's checks
    with pytest.raises(SweepError, match="memory: the plan needs"):
        Sweep.create(SPEC)


def test_groups_run_one_at_a_time_in_a_process_group():
    assert ExecutionPolicy.for_backend("cpu", processes=1).concurrent_groups == len(os.sched_getaffinity(0))
    assert ExecutionPolicy.for_backend("cpu", processes=2).concurrent_groups == 1


WATCHED = """
import sys, threading
from importjax.sweeps.backend import Watchdog
with Watchdog(1.0, lambda: "wedged", interval=0.2):
    if sys.argv[1] == "write":
        sys.stderr.write("x" * 2**20)  # blocks until the reader reads: a full pipe is no wedge
        sys.stderr.flush()
    else:
        threading.Event().wait(10)  # parked at 0 % CPU: a wedge
"""


@pytest.mark.parametrize(("action", "status"), [("write", 0), ("wait", 3)])
def test_the_watchdog_tells_a_process_blocked_on_its_output_from_a_wedge(action, status):
    child = subprocess.Popen([sys.executable, "-c", WATCHED, action], stderr=subprocess.PIPE,
                             env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})  # fmt: skip
    time.sleep(6)  # nobody reads its stderr: a writer blocks on the full pipe
    _, err = child.communicate(timeout=60)
    assert child.returncode == status, err[-300:]
