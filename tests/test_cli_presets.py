"""The paper's presets: their grids and evaluation sizes, a reproduction end to end and its resume."""

import dataclasses
import json

import pytest

from importjax.cli.main import main
from importjax.io.directory import RunDirectory
from importjax.paper.presets import PRESETS
from importjax.paper.reproduction import Reproduction, reproduce, slug
from importjax.sweeps.sweep import Sweep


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


def test_a_reproduction_lists_its_settings_in_table_order(tmp_path):
    """config.json names the settings' directories (the run directory reads them without the presets);
    one without the list gives its settings by directory name."""

    def begin_setting(sweep, directory, config, resume, options):
        directory.mkdir()
        (directory / "config.json").write_text(json.dumps(config))

    out = tmp_path / "table4"
    reproduce(Reproduction("table4", "3200", 1), out, False, run_setting=begin_setting)
    names = [s.name for s in PRESETS["table4"].settings]
    assert [run.setting for run in RunDirectory.load(out).settings()] == names
    config = json.loads((out / "config.json").read_text())
    assert "settings" not in json.loads((out / config["settings"][0] / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({k: v for k, v in config.items() if k != "settings"}))
    by_name = sorted(names, key=slug)
    assert [run.setting for run in RunDirectory.load(out).settings()] == by_name != names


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
