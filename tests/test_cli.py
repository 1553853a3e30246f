"""The CLI end to end: run directory contents, exact resume, and refusal of bad input."""

import dataclasses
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
from importjax.io.directory import RunDirectory
from importjax.io.runner import RunOptions, run_sweep
from importjax.paper.presets import PRESETS
from importjax.paper.reproduction import Reproduction, reproduce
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
    for name in ("summary.json", "curves.npz", "table.md"):
        assert (direct / name).read_bytes() == (extended / name).read_bytes()
    run_cli("--total-env-steps", "2000", "--out", str(extended), "--resume")  # the sweep's own options
    for name in ("summary.json", "curves.npz", "table.md"):
        assert (direct / name).read_bytes() == (extended / name).read_bytes()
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


BAD_INPUT = [
    (["--env", "pong"], "env"),
    (["--methods", "foo"], "methods"),
    (["--env", "cartpole", "--methods", "ucb"], "methods"),
    (["--env-option", "rho=1.5"], "rho"),
    (["--env-option", "num_arms=1"], "num_arms"),
    (["--env-option", "mu_min=0.95"], "mu_min"),
    (["--env-option", "bogus=1"], "bogus"),
    (["--env-option", "split=test"], "split"),
    (["--seeds", "0"], "seeds"),
    (["--total-env-steps", "0"], "total_env_steps"),
    (["--total-env-steps", "-5"], "total_env_steps"),
    (["--grid", "learning_rate=1e-3"], "learning_rate"),
    (["--grid", "lr=fast"], "grid.lr"),
    (["--grid", "lr="], "--grid"),
    (["--grid", "=1e-3"], "--grid"),
    (["--env-option", "rho"], "--env-option"),
    (["--eval-every", "0"], "eval_every"),
    (["--checkpoint-every", "0"], "checkpoint-every"),
    (["--grid", "lr=1e-3", "--grid", "entropy_coef=1e-2"], "--grid: given 2 times"),
    (["--methods", "rnn", "--methods=ti"], "--methods: given 2 times"),
    (["--env-option", "rho=0.1", "--env_option", "rho=0.2"], "--env-option: given 2 times"),
    (["--grid", "lr=1e-3", "lr=3e-3"], "'lr' given twice"),
    (["--env-option", "rho=0.1", "rho=0.2"], "'rho' given twice"),
    (["--num-processes"], "--num-processes"),
]


@pytest.mark.parametrize(("args", "field"), BAD_INPUT)
def test_bad_input_is_refused_before_anything_runs(tmp_path, capsys, args, field):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("args", [["--seeds", "abc"], ["--total-env-steps", "1.5"], ["--no-such-flag"]])
def test_tyro_usage_errors_exit_2_without_traceback(tmp_path, capsys, args):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), *args])
    assert exit_info.value.code == 2 and "Traceback" not in capsys.readouterr().err
    assert not out.exists()


def test_a_usage_error_keeps_its_whole_first_paragraph_however_narrow_the_terminal(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    with pytest.raises(SystemExit) as exit_info:
        main(["report"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert "PATH" in err and "required" in err


def test_existing_out_is_refused_and_left_intact(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "precious.txt").write_text("keep")
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out)])
    assert exit_info.value.code == 2 and "--out" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["precious.txt"]
    file = tmp_path / "file"
    file.write_text("x")
    with pytest.raises(SystemExit):
        main(["sweep", "--quiet", "--out", str(file)])
    assert "is a file" in capsys.readouterr().err and file.read_text() == "x"


def test_resume_with_a_different_config_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text(json.dumps({"command": "sweep", "seeds": 5}))
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--quiet", "--out", str(out), "--resume"])
    assert exit_info.value.code == 2 and "holds a different config" in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text()) == {"command": "sweep", "seeds": 5}


def test_unknown_preset_and_budget(tmp_path, capsys):
    for args, field in (
        (["reproduce", "table9"], "preset"),
        (["reproduce", "table1", "--budget", "huge"], "--budget"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main([*args, "--out", str(tmp_path / "r"), "--quiet"])
        assert exit_info.value.code == 2 and field in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_report_and_plot_rerender(tmp_path, capsys):
    out = tmp_path / "run"
    run_cli("--total-env-steps", "800", "--out", str(out))
    (out / "table.md").unlink()
    (out / "curves.png").unlink()
    main(["report", str(out)])
    main(["plot", str(out)])
    assert (out / "table.md").is_file() and (out / "curves.png").is_file()
    shutil.rmtree(out)


def test_a_reproduction_resumes_with_the_grid_it_began_with(tmp_path, monkeypatch, capsys):
    """config.json records the grid: a resume trains it after the preset's grid has changed; a config.json
    without a well-formed grid is refused in one line."""
    grids = []

    def begin_setting(sweep, directory, config, resume, options):  # plans, records, trains nothing
        grids.append(sweep.spec.to_json()["grid"])
        directory.mkdir(exist_ok=True)
        (directory / "config.json").write_text(json.dumps(config))

    out = tmp_path / "maze"
    reproduce(Reproduction("maze2d-a", "3200", 1), out, False, run_setting=begin_setting)
    began = json.loads((out / "config.json").read_text())["grid"]
    assert began == PRESETS["maze2d-a"].budget("3200")[1] == grids[0]
    changed = dataclasses.replace(PRESETS["maze2d-a"], quick_grid={"lr": [1e-4], "episodes_per_update": [4]})
    monkeypatch.setitem(PRESETS, "maze2d-a", changed)
    reproduce(Reproduction.of(RunDirectory.load(out)), out, True, run_setting=begin_setting)
    assert grids == [began] * 2
    config = json.loads((out / "config.json").read_text())
    for grid in (None, "lr=1e-3"):
        (out / "config.json").write_text(json.dumps({**config, "grid": grid}))
        capsys.readouterr()
        with pytest.raises(SystemExit) as exit_info:
            main(["resume", str(out), "--quiet"])
        assert exit_info.value.code == 2 and f"inconsistent (grid: {grid!r})" in capsys.readouterr().err
    assert grids == [began] * 2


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


@pytest.mark.slow
def test_reproduce_a_preset_end_to_end(tmp_path, capsys):
    out = tmp_path / "maze"
    main(
        [
            "reproduce",
            "maze2d-a",
            "--budget",
            "3200",
            "--seeds",
            "1",
            "--eval-episodes",
            "10",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert "IMPORT(β>0)" in capsys.readouterr().out
    assert (out / "scenario_A" / "summary.json").is_file() and (out / "table.md").is_file()
    main(["report", str(out)])


def test_the_paper_budget_plans_the_papers_table5_grid():
    preset = PRESETS["table2"]
    sweep = Sweep.create(preset.spec(preset.settings[1], "paper"))
    configs = {name: plan.configs for name, plan in sweep.plans.items()}
    assert sweep.total_env_steps == 10**7 and sweep.spec.env_options == {"rho": 0.05}
    assert sweep.spec.eval_every == 10  # the paper's appendix C: every 10 model updates
    assert len(configs["import"]) == 2 * 3 * 3 * 4 * 2  # η, λ_h, λ_c, β, λ: the paper's 144
    assert len(configs["rnn"]) == 2 * 3 * 3
    assert all(c["episodes_per_update"] == 4 for cs in configs.values() for c in cs)  # bs = 4


def test_quick_budgets_use_the_papers_batch_size_and_the_mazes_a_small_entropy_bonus():
    assert PRESETS["table3"].budget("quick")[1] == {"lr": [3e-3], "episodes_per_update": [4]}
    assert PRESETS["table1"].budget("40000000")[1] == {"lr": [1e-3], "episodes_per_update": [4]}
    assert PRESETS["maze2d-b"].budget("50000") == (
        50000,
        {**PRESETS["table3"].budget("quick")[1], "entropy_coef": [1e-3]},
    )


def test_a_preset_sets_its_evaluation_size_unless_the_command_does():
    paper, brax = PRESETS["table3"], PRESETS["halfcheetah-vel"]
    assert paper.spec(paper.settings[0], "quick").eval_episodes == 100  # the paper's
    assert brax.spec(brax.settings[1], "quick").eval_episodes == 16
    assert brax.spec(brax.settings[1], "quick", eval_episodes=40).eval_episodes == 40
    assert brax.spec(brax.settings[1], "quick").env_options == {"rho": 0.05}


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
