"""A sweep over two processes (`jax.distributed`, CPU collectives over loopback) equals one process; a
process that stops is reported, not waited for; the run resumes with the same process count only."""

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from importjax.cli.group import group_from_argv
from importjax.io.curves import read_curves
from importjax.sweeps.distributed import ProcessGroup, ProcessGroupError

from tiny import TINY_ENV, TINY_GRID

# Three seeds of two methods: 6 runs, so 3 per process; two configs of IMPORT's entropy coefficient.
SWEEP = [
    "sweep",
    *("--env", "bandit", "--methods", "import", "ucb", "--seeds", "3"),
    "--env-option",
    *(f"{key}={value}" for key, value in TINY_ENV.items()),
    "--grid",
    *(f"{key}={values[0]}" for key, values in TINY_GRID.items()),
    "entropy_coef=0.01,0.001",
    *("--eval-every", "5", "--eval-episodes", "10", "--evals-per-chunk", "1", "--quiet"),
]
ENV = {**os.environ, "IMPORTJAX_STALL_SECONDS": "120", "IMPORTJAX_PEER_SECONDS": "10"}  # conftest's cache
COMMAND = [sys.executable, "-m", "importjax.cli.entry"]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_group(
    args: list[str], processes: int = 2, cwd: Path | None = None, environ: list[dict] | None = None
) -> list[subprocess.Popen]:
    """`importjax ARGS` as each process of a group on loopback, as the README's recipe runs it
    (`environ`: variables of each process, beside ENV's)."""
    address = f"127.0.0.1:{free_port()}"
    return [
        subprocess.Popen(
            [
                *COMMAND,
                *args,
                "--coordinator-address",
                address,
                "--num-processes",
                str(processes),
                "--process-id",
                str(i),
            ],
            env={**ENV, **(environ[i] if environ else {})},
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for i in range(processes)
    ]


def finish(group: list[subprocess.Popen], timeout: float = 420) -> list[tuple[int, str, str]]:
    results = []
    for process in group:
        try:
            out, err = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            for other in group:
                other.kill()
            raise
        results.append((process.returncode, out, err))
    return results


def run_one(args: list[str]) -> subprocess.CompletedProcess:
    """`importjax ARGS` as a single process."""
    return subprocess.run([*COMMAND, *args], env=ENV, capture_output=True, text=True, timeout=420)


def same_results(a: Path, b: Path) -> bool:
    """The same summary.json and records, bit for bit; the diagnostics to float rounding (a program
    partitioned over processes may sum a norm or an entropy in another order)."""
    if (a / "summary.json").read_bytes() != (b / "summary.json").read_bytes():
        return False
    first, second = read_curves(a / "curves.npz"), read_curves(b / "curves.npz")
    for method, result in first.items():
        other = second[method]
        if not all(
            np.array_equal(getattr(result, f), getattr(other, f))
            for f in ("env_steps", "val_return", "test_return", "valid")
        ):
            return False
        for name, values in result.diagnostics.items():
            np.testing.assert_allclose(other.diagnostics[name], values, rtol=1e-5, atol=1e-5)
    return True


@pytest.mark.slow  # five processes, 2-4 minutes; the default suite runs a group in the test below
def test_a_stopped_process_is_reported_then_the_group_resumes_to_the_single_process_result(tmp_path):
    budget = ["--total-env-steps", "4000"]  # 100 updates, 20 chunks
    rarely = ["--checkpoint-every", "100"]  # the group's first run checkpoints after every chunk
    one, two = tmp_path / "one", tmp_path / "two"
    group = start_group([*SWEEP, *budget, "--out", str(two)])
    single = subprocess.Popen([*COMMAND, *SWEEP, *budget, *rarely, "--out", str(one)], env=ENV, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.time() + 300
    while not any(p.name.isdigit() for p in (two / "checkpoints").glob("*")) and time.time() < deadline:
        assert all(p.poll() is None for p in group), [p.communicate() for p in group]
        time.sleep(0.1)
    # Process 1 stops answering (SIGSTOP: its sockets stay open, so collectives would wait for it
    # forever; a killed process's closed sockets fail the next collective at once, the easy case).
    group[1].send_signal(signal.SIGSTOP)
    stopped_at = time.time()
    status, _, err = finish(group[:1], timeout=120)[0]
    took = time.time() - stopped_at
    group[1].kill()
    group[1].wait()
    # The other stops within a bounded time (IMPORTJAX_PEER_SECONDS = 10 here), with one line.
    assert status == 4, err  # PEER_LOST_EXIT
    last = err.strip().splitlines()[-1]
    assert last.startswith("importjax: error: process 0 of 2: process 1 sent no heartbeat for 10 s"), err
    assert "--resume" in last
    assert took < 40, took
    assert (two / "config.json").is_file()  # the directory and its checkpoints are kept
    # Another process count is refused in one line, before anything compiles.
    refused = run_one(["resume", str(two)])
    assert refused.returncode == 2
    assert (
        refused.stderr.strip()
        .splitlines()[-1]
        .startswith("importjax: error: --num-processes: got 1, allowed: 2")
    ), refused.stderr
    # Both processes rerun with --resume: the run continues and ends as the uninterrupted single-process
    # run does, bit for bit (each run's program is the same on any device, and runs never mix).
    resumed = finish(start_group([*SWEEP, *budget, *rarely, "--out", str(two), "--resume"]))
    for status, _, err in resumed:
        assert status == 0, err
    assert "results in" in resumed[0][1] and "results in" not in resumed[1][1]  # process 0 reports
    assert single.wait(timeout=420) == 0, single.communicate()
    assert same_results(one, two)


def test_a_group_without_out_writes_one_directory_named_by_process_0(tmp_path):
    zones = [{"TZ": "UTC"}, {"TZ": "Asia/Tokyo"}]  # each process's clock would name another directory
    group = start_group([*SWEEP, "--total-env-steps", "400"], cwd=tmp_path, environ=zones)
    for status, _, err in finish(group):
        assert status == 0, err
    (made,) = (tmp_path / "runs").iterdir()  # not one per process, seconds apart
    assert re.fullmatch(r"bandit-\d{8}-\d{6}", made.name), made.name  # process 0's date and time
    assert (made / "summary.json").is_file() and any((made / "checkpoints").iterdir())


@pytest.mark.slow  # three group runs and one single-process run, about a minute
def test_a_checkpoint_one_process_cannot_read_is_skipped_by_every_process(tmp_path):
    budget = ["--total-env-steps", "400"]  # 2 chunks: checkpoints 1 and 2
    one, two = tmp_path / "one", tmp_path / "two"
    assert run_one([*SWEEP, *budget, "--out", str(one)]).returncode == 0
    for status, _, err in finish(start_group([*SWEEP, *budget, "--out", str(two)])):
        assert status == 0, err
    (two / "summary.json").unlink()
    shard = two / "checkpoints" / "2" / "states" / "ocdbt.process_1"
    shutil.rmtree(shard)  # process 1's shards of the newest checkpoint are gone; process 0's are intact
    resumed = finish(start_group(["resume", str(two)]))
    for process, (status, _, err) in enumerate(resumed):
        assert status == 0, err
        notes = [line for line in err.splitlines() if "importjax: note: checkpoint 2" in line]
        assert len(notes) == 1 and notes[0].endswith("resuming from checkpoint 1"), err
        if process == 0:
            assert "(process 1 of 2 cannot read it)" in notes[0], notes
    assert same_results(one, two)


COMPILING = """
import sys, time
from importjax.sweeps.distributed import PeerWatch, ProcessGroup
ProcessGroup(sys.argv[1], 2, int(sys.argv[2])).join()
import jax, jax.numpy as jnp
def f(x):
    for i in range(int(sys.argv[3])):
        x = jnp.sin(x) * jnp.cos(x + i) + jnp.tanh(x @ x.T)[:, :1]
    return x
with PeerWatch(1.0, "lost", interval=0.1):
    started = time.monotonic()
    if sys.argv[2] == "0":
        jax.jit(f).lower(jnp.ones((8, 1))).compile()  # the GIL is released while XLA compiles
    from jax.experimental import multihost_utils
    multihost_utils.sync_global_devices("compiled")  # process 1 watches process 0 all along
    print(f"{time.monotonic() - started:.1f}")
"""


@pytest.mark.slow  # a group of two compiling for longer than the peer timeout
def test_a_compile_longer_than_the_peer_timeout_is_no_lost_peer():
    address = f"127.0.0.1:{free_port()}"
    uncached = {k: v for k, v in ENV.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    command = [sys.executable, "-c", COMPILING, address]
    group = [subprocess.Popen([*command, str(i), "60"], env=uncached, text=True, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for i in range(2)]  # fmt: skip
    results = finish(group, timeout=300)
    for status, _, err in results:
        assert status == 0, err[-500:]
    assert min(float(out.split()[-1]) for _, out, _ in results) > 1.0  # longer than the 1 s timeout


@pytest.mark.parametrize(
    ("argv", "environ", "message"),
    [
        (["sweep", "--num-processes", "2"], {}, "--coordinator-address, --num-processes, --process-id: got"),
        (["sweep", "--num-processes", "two"], {}, "--num-processes: got 'two', allowed: an integer"),
        (["sweep", "--num-processes", "0", "--process-id", "0", "--coordinator-address", "h:1"], {},
         "--num-processes: got 0, allowed: an integer in [1, 4096]"),
        (["resume", "d", "--num-processes", "2", "--process-id", "2", "--coordinator-address", "h:1"], {},
         "--process-id: got 2, allowed: an integer in [0, 1]"),
        (["reproduce", "table1", "--num-processes", "2", "--process-id", "0", "--coordinator-address", "h"],
         {}, "--coordinator-address: got 'h', allowed: HOST:PORT"),
        (["sweep"], {"JAX_NUM_PROCESSES": "x"}, "JAX_NUM_PROCESSES: got 'x', allowed: an integer"),
    ],
)  # fmt: skip
def test_bad_group_options_are_refused_in_one_line(argv, environ, message):
    with pytest.raises(ProcessGroupError) as refusal:
        group_from_argv(argv, environ)
    assert str(refusal.value).startswith(message) and "\n" not in str(refusal.value)


def test_group_options_from_flags_or_variables():
    environ = {"JAX_COORDINATOR_ADDRESS": "h0:1234", "JAX_NUM_PROCESSES": "4", "JAX_PROCESS_ID": "3"}
    assert group_from_argv(["sweep"], environ) == ProcessGroup("h0:1234", 4, 3)
    flags = ["sweep", "--process-id=1", "--num-processes", "2", "--coordinator-address", "h1:99"]
    assert group_from_argv(flags, environ) == ProcessGroup("h1:99", 2, 1)
    assert group_from_argv(["sweep", "--seeds", "3"], {}) is None
    assert group_from_argv(["report", "--num-processes", "2"], environ) is None  # not a training command
    assert group_from_argv(["sweep", "--help", "--num-processes", "2"], {}) is None
    assert group_from_argv(["sweep", "--distributed"], {}) == ProcessGroup()  # jax detects the group
    partial = group_from_argv(["sweep", "--distributed"], {"JAX_COORDINATOR_ADDRESS": "h0:1"})
    assert partial == ProcessGroup("h0:1")  # jax's detection supplies the rest


def test_a_bad_group_option_is_refused_before_jax_starts():
    process = run_one(["sweep", "--num-processes", "2", "--process-id", "5", "--coordinator-address", "h:1"])
    assert process.returncode == 2
    assert process.stderr.strip() == "importjax: error: --process-id: got 5, allowed: an integer in [0, 1]"


@pytest.mark.slow  # a group of two and one process, TS (its sampler's loop reduces over the run axis)
def test_a_group_trains_two_ts_groups_as_one_process_does(tmp_path):
    """Two shape groups of TS (M = 4 and 8): under several processes the groups run one at a time
    (`ExecutionPolicy`), and the group's results are the single process's, byte for byte."""
    sweep = ["sweep", "--env", "bandit", "--methods", "ts", "--seeds", "3", "--env-option"]
    sweep += [*(f"{key}={value}" for key, value in TINY_ENV.items()), "--grid", "episodes_per_update=4,8"]
    sweep += ["hidden_size=8", "task_embedding_size=4", "--eval-every", "5", "--eval-episodes", "10"]
    sweep += ["--evals-per-chunk", "1", "--quiet", "--total-env-steps", "1200"]
    one, two = tmp_path / "one", tmp_path / "two"
    for status, _, err in finish(start_group([*sweep, "--out", str(two)])):
        assert status == 0, err
    single = subprocess.run([*COMMAND, *sweep, "--out", str(one)], env=ENV, capture_output=True, text=True)
    assert single.returncode == 0, single.stderr
    assert same_results(one, two)
