"""The CLI end to end: run directory contents, exact resume, a larger budget, re-rendering, the JAX cache."""

import json
import shutil
from pathlib import Path

import jax
import matplotlib.image
import numpy as np
import orbax.checkpoint as ocp
import pytest

from importjax.cli.main import enable_compilation_cache, main
from importjax.cli.monitor import ProgressBar
from importjax.io.curves import read_curves
from importjax.io.runner import RunOptions, run_sweep
from importjax.paper.presets import PRESETS
from importjax.sweeps.spec import SweepSpec
from importjax.sweeps.sweep import Sweep

from tiny import SUMMARY_METHOD_KEYS, TINY_ENV, TINY_GRID, tiny_cli_args

TINY = tiny_cli_args()


def run_cli(*args):
    main(["sweep", "--methods", "import", "ucb", *TINY, *args])


def test_sweep_writes_every_file_of_the_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    run_cli("--total-env-steps", "800", "--out", str(out), "--tensorboard")
    assert "IMPORT(β>0)" in capsys.readouterr().out
    assert list((out / "tensorboard").rglob("events.out.tfevents.*"))  # one TensorBoard run per run
    assert {p.name for p in out.iterdir()} >= {
        "config.json",
        "curves.npz",
        "summary.json",
        "table.md",
        "curves.png",
        "checkpoints",
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["schema"] == 1 and summary["total_env_steps"] == 800 and summary["num_seeds"] == 2
    assert set(summary["methods"]) == {"import", "ucb"}
    for entry in summary["methods"].values():
        assert set(entry) == SUMMARY_METHOD_KEYS
    curves = read_curves(out / "curves.npz")
    assert list(curves) == ["import", "ucb"]
    assert curves["import"].val_return.shape == (1, 2, 4)  # one configuration, 2 seeds, 4 evaluations
    assert curves["import"].valid.all() and curves["import"].env_steps[0, 0, -1] == 800
    image = matplotlib.image.imread(out / "curves.png")
    assert image.ndim == 3 and image.shape[0] > 100
    manager = ocp.CheckpointManager((out / "checkpoints").absolute())
    restored = manager.restore(manager.latest_step())
    assert "states" in restored and "records" in restored
    assert "| IMPORT(β>0) |" in (out / "table.md").read_text()


def test_progress_follows_the_slowest_run_and_rates_this_process_only(tmp_path):
    """UCB needs no chunks, so the bar is IMPORT's slowest run; after a resume, the steps made before
    it are the bar's `initial`, which tqdm's rate and ETA leave out."""
    spec = SweepSpec("bandit", TINY_ENV, ("import", "ucb"), 2, 800, TINY_GRID, 5, 10, 1)
    config, out, seen = {"command": "sweep", **spec.to_json()}, tmp_path / "run", []

    def record(bar):
        def progress(sweep, chunk, elapsed):
            bar(sweep, chunk, elapsed)
            seen.append((bar.bar.initial, bar.bar.n, sweep.env_steps_reached()["import"]))

        return progress

    first = RunOptions(progress=record(ProgressBar(800, "")), stop_after=1)
    assert run_sweep(Sweep.create(spec), out, config, options=first) is None
    ((first_initial, first_n, first_import),) = seen
    assert first_initial == first_n == first_import == 200  # one chunk: 5 updates of 4 episodes of 10 steps
    run_sweep(
        Sweep.create(spec),
        out,
        config,
        resume=True,
        options=RunOptions(progress=record(ProgressBar(800, ""))),
    )
    resumed = seen[1:]
    assert [n for _, n, _ in resumed] == [400, 600, 800] == [steps for _, _, steps in resumed]
    assert {initial for initial, _, _ in resumed} == {400}  # from the first chunk after the resume


def test_a_resumed_sweep_compiles_each_groups_chunk_once(tmp_path):
    spec = SweepSpec("bandit", TINY_ENV, ("import", "ucb"), 2, 800, TINY_GRID, 5, 10, 1)
    config, out, traced, seen = {"command": "sweep", **spec.to_json()}, tmp_path / "run", [], []

    def listen(event, duration, **_):
        if event == "/jax/core/compile/jaxpr_trace_duration":
            traced.append(event)

    def count(sweep, chunk, elapsed):
        seen.append(len(traced))

    assert run_sweep(Sweep.create(spec), out, config, options=RunOptions(stop_after=1)) is None
    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        run_sweep(Sweep.create(spec), out, config, resume=True, options=RunOptions(progress=count))
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    # IMPORT's chunk is traced for the restored state and serves the states its chunks return alike:
    # the chunks after the first trace nothing new.
    assert len(seen) == 3 and seen[0] > 0 and seen[0] == seen[1] == seen[2]


def test_resume_after_a_stop_equals_an_uninterrupted_run(tmp_path):
    full, stopped = tmp_path / "full", tmp_path / "stopped"
    run_cli("--total-env-steps", "2000", "--out", str(full))
    config = json.loads((full / "config.json").read_text())
    spec = SweepSpec.from_json(config)
    assert spec == SweepSpec("bandit", TINY_ENV, ("import", "ucb"), 2, 2000, TINY_GRID, 5, 10, 2)
    assert run_sweep(Sweep.create(spec), stopped, config, options=RunOptions(stop_after=1)) is None
    assert not (stopped / "summary.json").exists()
    main(["report", str(stopped)])  # the results so far go to partial/, the run stays resumable
    assert not (stopped / "summary.json").exists()
    partial, whole = read_curves(stopped / "partial" / "curves.npz"), read_curves(full / "curves.npz")
    assert partial["import"].valid.shape[-1] < whole["import"].valid.shape[-1]
    for method, result in partial.items():
        made = result.valid.shape[-1]
        for field in ("env_steps", "val_return", "test_return"):
            np.testing.assert_array_equal(getattr(result, field), getattr(whole[method], field)[..., :made])
    assert "unfinished" in (stopped / "partial" / "table.md").read_text()
    run_cli("--total-env-steps", "2000", "--out", str(stopped), "--resume")
    for name in ("summary.json", "curves.npz", "table.md"):
        assert (full / name).read_bytes() == (stopped / name).read_bytes()


def same_results(a, b, name: str) -> bool:
    """Whether two run directories hold the same `name`; summary.json but for the chunk count of the
    checkpoint it was read from, curves.npz but for the evaluations whose test pool was not played
    (an extended run's chunks are not a fresh run's)."""
    if name == "curves.npz":  # the test pool is played once per chunk: where depends on the chunks
        first, second = (read_curves(d / name) for d in (a, b))
        return all(
            np.array_equal(x.val_return, y.val_return)
            and np.array_equal(x.valid, y.valid)
            and np.array_equal(x.env_steps, y.env_steps)
            and np.array_equal(x.selection().test_at_best_val, y.selection().test_at_best_val)
            for x, y in zip(first.values(), second.values(), strict=True)
        )
    if name != "summary.json":
        return (a / name).read_bytes() == (b / name).read_bytes()
    first, second = (json.loads((d / name).read_text()) for d in (a, b))
    return {**first, "checkpoint": None} == {**second, "checkpoint": None}


def test_a_larger_budget_continues_a_finished_run_as_a_run_made_with_it(tmp_path, capsys, monkeypatch):
    direct, extended = tmp_path / "direct", tmp_path / "extended"
    run_cli("--total-env-steps", "2000", "--out", str(direct))
    # 600 steps: three evaluation periods of 5 updates × 4 episodes × 10 steps, ending inside a chunk of
    # two periods, so the last chunk's second period is frozen (its key too) before the extension.
    run_cli("--total-env-steps", "600", "--out", str(extended))
    before = (extended / "summary.json").read_text()
    for bad in (["--total-env-steps", "600"], ["--total-env-steps", "0"]):
        with pytest.raises(SystemExit) as exit_info:
            main(["resume", str(extended), "--quiet", *bad])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert "total" in err and "allowed" in err and len(err.strip().splitlines()) == 1
        assert (extended / "summary.json").read_text() == before
    # A check that fails after the budget's (here in run_sweep) leaves the directory as it was.
    files = {p.name: p.read_bytes() for p in extended.iterdir() if p.is_file()}
    monkeypatch.setenv("IMPORTJAX_STALL_SECONDS", "abc")
    with pytest.raises(SystemExit) as exit_info:
        main(["resume", str(extended), "--quiet", "--total-env-steps", "2000"])
    assert exit_info.value.code == 2 and "IMPORTJAX_STALL_SECONDS" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in extended.iterdir() if p.is_file()} == files
    assert not (extended / "budget-600").exists()
    monkeypatch.delenv("IMPORTJAX_STALL_SECONDS")
    main(["resume", str(extended), "--quiet", "--total-env-steps", "2000"])
    assert "note" not in capsys.readouterr().err  # the old budget ended at an evaluation
    for name in ("summary.json", "curves.npz", "table.md", "policies.npz"):
        assert same_results(direct, extended, name), name
    run_cli("--total-env-steps", "2000", "--out", str(extended), "--resume")  # the sweep's own options
    for name in ("summary.json", "curves.npz", "table.md", "policies.npz"):
        assert same_results(direct, extended, name), name
    assert (extended / "budget-600" / "summary.json").read_text() == before
    config = json.loads((extended / "config.json").read_text())
    assert config["total_env_steps"] == 2000 and config["extended_from"] == [600]


def test_a_larger_budget_names_the_runs_whose_old_budget_ended_between_evaluations(tmp_path, capsys):
    out = tmp_path / "extended"
    # 700 steps end IMPORT's runs after 18 updates (720 steps), 3 updates into their fourth period.
    run_cli("--total-env-steps", "700", "--out", str(out))
    capsys.readouterr()
    main(["resume", str(out), "--quiet", "--total-env-steps", "2000"])
    err = capsys.readouterr().err
    assert "note: 2 of 2 runs stopped between two evaluations" in err and len(err.strip().splitlines()) == 1
    assert json.loads((out / "config.json").read_text())["extended_from"] == [700]
    assert json.loads((out / "summary.json").read_text())["total_env_steps"] == 2000


def test_a_larger_budget_is_refused_for_a_reproduction_and_without_a_fixed_eval_interval(tmp_path, capsys):
    reproduction = tmp_path / "reproduction"
    reproduction.mkdir()
    document = {"command": "reproduce", "preset": "table2", "budget": "quick", "seeds": 3}
    document.update(eval_episodes=100, eval_every=10, grid=PRESETS["table2"].budget("quick")[1])
    (reproduction / "config.json").write_text(json.dumps(document))
    auto = tmp_path / "auto"
    main(["sweep", "--methods", "import", *[a for a in TINY if a not in ("--eval-every", "5")],
          "--total-env-steps", "400", "--out", str(auto)])  # fmt: skip
    capsys.readouterr()
    for directory, reason in ((reproduction, "reproduction"), (auto, "eval_every")):
        files = sorted(p.name for p in directory.iterdir())
        with pytest.raises(SystemExit) as exit_info:
            main(["resume", str(directory), "--quiet", "--total-env-steps", "4000"])
        assert exit_info.value.code == 2 and reason in capsys.readouterr().err
        assert sorted(p.name for p in directory.iterdir()) == files


def test_report_and_plot_rerender(tmp_path, capsys):
    out = tmp_path / "run"
    run_cli("--total-env-steps", "800", "--out", str(out))
    (out / "table.md").unlink()
    (out / "curves.png").unlink()
    main(["report", str(out)])
    main(["plot", str(out)])
    assert (out / "table.md").is_file() and (out / "curves.png").is_file()
    shutil.rmtree(out)


def test_resume_report_and_plot_read_config_json_once(tmp_path, monkeypatch):
    out = tmp_path / "run"
    run_cli("--total-env-steps", "800", "--out", str(out))
    read, real = [], Path.read_text

    def counting(path, *args, **kwargs):
        if path.name == "config.json":
            read.append(path)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", counting)
    for command in (
        ["report", str(out)],
        ["plot", str(out)],
        ["resume", str(out), "--quiet", "--total-env-steps", "1600"],
    ):
        read.clear()
        main(command)
        assert read == [out / "config.json"], command


def test_the_cli_keeps_a_configured_jax_cache_and_otherwise_uses_its_own(tmp_path, monkeypatch):
    configured = jax.config.jax_compilation_cache_dir
    min_seconds = jax.config.jax_persistent_cache_min_compile_time_secs
    assert configured  # conftest's, through JAX_COMPILATION_CACHE_DIR
    enable_compilation_cache()
    assert jax.config.jax_compilation_cache_dir == configured  # a user's (or the suite's) is left as it is
    monkeypatch.setenv("HOME", str(tmp_path))
    try:
        jax.config.update("jax_compilation_cache_dir", None)
        enable_compilation_cache()
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / ".cache" / "importjax" / "xla")
    finally:
        jax.config.update("jax_compilation_cache_dir", configured)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", min_seconds)
