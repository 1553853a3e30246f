"""The experiment scripts on a tiny run directory."""

import csv
import json
import runpy
import shutil
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from importjax.cli.main import main
from importjax.systems.config import HParams, Shape
from importjax.systems.methods import METHODS
from importjax.systems.problems import make_problem


def test_maze_outcomes_partition_the_test_episodes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "maze"
    main(
        [
            "sweep",
            "--env",
            "maze2d",
            "--methods",
            "import",
            "--seeds",
            "1",
            "--grid",
            "episodes_per_update=4",
            "--total-env-steps",
            "1600",
            "--eval-every",
            "2",
            "--eval-episodes",
            "10",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    capsys.readouterr()
    cases = (
        ([], "outcomes.md", ["| IMPORT(β>0)"]),
        (["--policy", "informed"], "outcomes-informed.md", ["| IMPORT(β>0)"]),
        (["--per-seed"], "outcomes.md", ["| IMPORT(β>0)", "| seed 0"]),
    )
    for extra, name, labels in cases:
        monkeypatch.setattr(sys, "argv", ["maze_outcomes.py", str(out), "--episodes", "50", *extra])
        runpy.run_path("experiments/maze_outcomes.py", run_name="__main__")
        lines = (out / name).read_text().splitlines()
        assert [line.split(" | ")[0] for line in lines[2:]] == labels
        for line in lines[2:]:
            right, wrong, timeout, saw_sign = (float(c.strip(" %")) for c in line.split(" | ")[1:5])
            assert abs(right + wrong + timeout - 100) <= 2  # each episode ends one way (rounding)
            assert 0 <= saw_sign <= 100
    assert lines[2].split(" | ")[1:5] == lines[3].split(" | ")[1:5]  # one seed: its row is the mean


def test_every_committed_result_rerenders_byte_identically(tmp_path, capsys):
    results = tmp_path / "results"
    shutil.copytree("experiments/results", results)
    directories = sorted(path.parent for path in results.rglob("config.json"))
    assert len(directories) > 20
    for directory in directories:
        main(["report", str(directory)])
    capsys.readouterr()
    for table in results.rglob("table.md"):
        committed = Path("experiments/results") / table.relative_to(results)
        assert table.read_bytes() == committed.read_bytes(), table


def test_reproduction_md_is_read_from_the_committed_results(tmp_path):
    check = runpy.run_path("experiments/check_reproduction.py")["check"]
    problems, tables, numbers = check(Path("REPRODUCTION.md"))
    assert problems == [] and tables >= 4 and numbers > 300
    text = Path("REPRODUCTION.md").read_text()
    doctored = tmp_path / "REPRODUCTION.md"
    doctored.write_text(
        text.replace("| 91.32(1.69) |", "| 91.33(1.69) |", 1).replace("IMPORT 0.61,", "IMPORT 0.613,")
    )
    problems, _, _ = check(doctored)
    assert len(problems) == 3  # the changed row, its number, and the claim's number


def test_maze3d_aliasing_check_finds_shared_frames_and_the_shortest_paths(monkeypatch, capsys):
    argv = ["maze3d_diagnostics.py", "--checks", "aliasing", "--width", "8", "--height", "6"]
    monkeypatch.setattr(sys, "argv", argv)
    runpy.run_path("experiments/maze3d_diagnostics.py", run_name="__main__")
    result = json.loads(capsys.readouterr().out)
    assert result["states"] == 676
    assert 100 < result["distinct_frames_mu=-1"] < 676  # frames facing a bare wall repeat
    assert result["shortest_path_mu=+1"]["steps"] == 16  # (0, -5) north: 10 forward, turn, 5 forward
    assert 0.5 < result["best_one_frame_accuracy"] < 1


def test_import_cells_seeds_average_to_the_committed_table_entry(monkeypatch, capsys):
    """The per-seed values the verdicts quote are the ones whose mean summary.json reports."""
    directory = Path("experiments/results/table2-1e6/rho_0.1")
    monkeypatch.setattr(sys, "argv", ["import_cells.py", str(directory)])
    runpy.run_path("experiments/import_cells.py", run_name="__main__")
    line = capsys.readouterr().out.strip()
    seeds = [float(part.split(" at ")[0]) for part in line.split("seeds ")[1].split(";")[0].split(", ")]
    entry = json.loads((directory / "summary.json").read_text())["methods"]["import"]
    assert len(seeds) == 3 and abs(sum(seeds) / 3 - entry["test_return_mean"]) < 0.06


def test_import_cells_every_config_lists_the_grid_and_repeats_the_selected_one(monkeypatch, capsys):
    """`--every-config` prints one line per configuration; the selected one's seeds are the cell's."""
    directory = Path("experiments/results/ablations/maze2d-a-informed-grid-2e6")
    argv = ["import_cells.py", str(directory), "--method", "informed", "--digits", "2", "--every-config"]
    monkeypatch.setattr(sys, "argv", argv)
    runpy.run_path("experiments/import_cells.py", run_name="__main__")
    cell, *configs = capsys.readouterr().out.strip().splitlines()
    assert len(configs) == 6  # entropy_coef × lr
    selected = [line for line in configs if "entropy_coef=0.01," in line and "lr=0.001," in line]
    assert len(selected) == 1
    assert selected[0].split("seeds ")[1] == cell.split("seeds ")[1].split(";")[0]


def test_import_cells_reaches_names_the_first_evaluation_at_or_above_the_return(monkeypatch, capsys):
    directory = Path("experiments/results/ablations/maze2d-a-informed-grid-2e6")
    for threshold, expected in ((0.2, "at "), (2.0, "never")):
        argv = ["import_cells.py", str(directory), "--method", "informed", "--reaches", str(threshold)]
        monkeypatch.setattr(sys, "argv", argv)
        runpy.run_path("experiments/import_cells.py", run_name="__main__")
        reached = capsys.readouterr().out.strip().split("curve reaches ")[1]
        assert reached.startswith(f"{threshold:g} {expected}")
        if expected == "at ":
            assert 0 < float(reached.split(" at ")[1]) < 2e6


def test_merge_runs_puts_each_method_of_separate_runs_in_one_table(tmp_path, monkeypatch, capsys):
    oracle = "experiments/results/ablations/maze3d-a-informed-entropy1e-2-lr3e-4-3e6"
    import_ = "experiments/results/maze3d-a-import-3e6"
    out = tmp_path / "merged"
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(out), oracle, import_])
    runpy.run_path("experiments/merge_runs.py", run_name="__main__")
    table = (out / "table.md").read_text().splitlines()
    rows = {line.split(" | ")[0]: line for line in table[2:]}
    for directory, label in ((oracle, "| Informed (oracle)"), (import_, "| IMPORT(β>0)")):
        assert rows[label] in Path(directory, "table.md").read_text().splitlines()  # its own cell
    assert (out / "curves.png").stat().st_size > 0
    assert f"`{import_}` | 3,000,000" in (out / "sources.md").read_text()
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(tmp_path / "twice"), import_, import_])
    with pytest.raises(SystemExit, match="'import' is in two directories"):
        runpy.run_path("experiments/merge_runs.py", run_name="__main__")


def test_merge_runs_until_a_common_budget_selects_as_the_shorter_run_did(tmp_path, monkeypatch, capsys):
    """IMPORT's 6e6 run cut at 3e6 gives the table of the 3e6 run whose records it repeats."""
    longer, shorter = (
        "experiments/results/maze3d-a-import-6e6-partial",
        "experiments/results/maze3d-a-import-3e6",
    )
    out = tmp_path / "at-3e6"
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(out), longer, "--until", "3000000"])
    runpy.run_path("experiments/merge_runs.py", run_name="__main__")
    title, *table = (out / "table.md").read_text().splitlines()
    assert table[1:] == Path(shorter, "table.md").read_text().splitlines()[2:]
    assert title.endswith("at 3,000,000 env steps per run |")
    merged = json.loads((out / "summary.json").read_text())["methods"]["import"]
    assert (
        merged["test_return_mean"]
        == json.loads(Path(shorter, "summary.json").read_text())["methods"]["import"]["test_return_mean"]
    )
    assert f"`{longer}` | 3,000,000" in (out / "sources.md").read_text()
    monkeypatch.setattr(
        sys, "argv", ["merge_runs.py", str(tmp_path / "beyond"), longer, "--until", "7000000"]
    )
    with pytest.raises(SystemExit, match="seed 0 .* has not reached --until 7,000,000 env steps"):
        runpy.run_path("experiments/merge_runs.py", run_name="__main__")


def test_informed_curve_reads_every_copy_and_the_latest_as_maze_outcomes(tmp_path, monkeypatch, capsys):
    out, copies = tmp_path / "maze", tmp_path / "copies"
    argv = ["sweep", "--env", "maze2d", "--methods", "import", "--seeds", "2"]
    argv += ["--grid", "episodes_per_update=4", "--total-env-steps", "3200"]
    argv += ["--eval-every", "2", "--evals-per-chunk", "2", "--eval-episodes", "10"]
    main([*argv, "--out", str(out), "--quiet"])
    shutil.copytree(out / "checkpoints", copies)  # the two newest chunks
    latest_copy = max(copies.iterdir(), key=lambda p: int(p.name))
    shutil.copytree(latest_copy, copies / "1000")  # the finished runs again: not written twice
    monkeypatch.syspath_prepend("experiments")
    argv = ["maze_outcomes.py", str(out), "--episodes", "40", "--policy", "informed"]
    monkeypatch.setattr(sys, "argv", argv)
    runpy.run_path("experiments/maze_outcomes.py", run_name="__main__")
    monkeypatch.setattr(sys, "argv", ["informed_curve.py", str(out), str(copies), "--episodes", "40"])
    runpy.run_path("experiments/informed_curve.py", run_name="__main__")
    capsys.readouterr()
    rows = list(csv.DictReader((out / "informed-curve.csv").open()))
    assert [(row["method"], row["seed"]) for row in rows] == [("import", "0"), ("import", "1")] * 2
    earlier, latest = rows[:2], rows[2:]
    for before, after in zip(earlier, latest, strict=True):
        assert 0 < int(before["updates"]) < int(after["updates"])
        assert int(before["env_steps"]) < int(after["env_steps"])
    for row in rows:
        right, wrong, time_out = (float(row[k]) for k in ("right_goal", "wrong_goal", "time_out"))
        assert abs(right + wrong + time_out - 1) < 1e-6
        assert abs(float(row["return"]) - (right - wrong)) < 2e-3
    mean_row = (out / "outcomes-informed.md").read_text().splitlines()[2]
    expected = [float(c.strip(" %")) for c in mean_row.split(" | ")[1:4]]
    fields = ("right_goal", "wrong_goal", "time_out")
    measured = [100 * np.mean([float(row[k]) for row in latest]) for k in fields]
    assert np.allclose(measured, expected, atol=0.51)  # the latest copy is what maze_outcomes reads
    for directory in (out, "experiments/results/maze3d-b-oracle-3e6-partial"):
        monkeypatch.setattr(sys, "argv", ["informed_speed.py", "-1", str(directory)])
        runpy.run_path("experiments/informed_speed.py", run_name="__main__")
    table = capsys.readouterr().out.splitlines()
    first = [int(row["updates"]) * 2 for row in earlier]  # λ·M = 2 π_μ episodes per update
    assert table[2].startswith("| import |") and table[2].count(";") == 1
    assert [int(cell.split(" (")[0]) for cell in table[2].split(" | ")[2].split("; ")] == first
    assert table[5].startswith("| informed | entropy_coef=0.01, lr=0.0003, episodes_per_update=4 |")
    assert table[5].split(" | ")[2].startswith("100 (")  # 25 updates × 4 episodes, the first evaluation


def test_head_ablation_stops_term_a_at_the_policy_head(monkeypatch):
    with monkeypatch.context():  # the registration is undone after the test
        monkeypatch.setattr("importjax.systems.methods.METHODS", dict(METHODS))
        cls = runpy.run_path("experiments/head_ablation.py")["ImportHeadFromInformed"]
    shape = Shape(hidden_size=8, task_embedding_size=4, episodes_per_update=4, informed_fraction=0.5)
    problem = make_problem("maze2d", {"max_steps_in_episode": 10})
    norms = {}
    for name, method in (("import", METHODS["import"](problem, shape)), ("ablation", cls(problem, shape))):
        params = method.init(jax.random.PRNGKey(0))
        terms_of = jax.jacrev(lambda p, m=method: m.loss_terms(p, HParams(), jax.random.PRNGKey(3))[0])
        terms = jax.jit(terms_of)(params)
        norms[name] = {
            term: {
                group: float(sum(jnp.abs(x).sum() for x in jax.tree.leaves(g))) for group, g in grads.items()
            }
            for term, grads in terms.items()
        }
    history, informed = "history_policy_gradient", "informed_policy_gradient"
    assert norms["import"][history]["policy_head"] > 0  # IMPORT: term A trains φ
    assert norms["ablation"][history]["policy_head"] == 0.0  # the ablation: it does not
    assert (
        norms["ablation"][history]["history_encoder"] > 0 and norms["ablation"][informed]["policy_head"] > 0
    )
    assert norms["ablation"][informed] == norms["import"][informed]  # π_μ's term is IMPORT's


POOLED_LR_RUN = "experiments/results/table1-k10-mu0.9-lr1e-3-4e7"


@pytest.mark.parametrize("order", [1, -1])
def test_merge_runs_pool_selects_over_the_configurations_of_both_runs(order, tmp_path, monkeypatch, capsys):
    """Table 1's K = 10 bandit at η = 3·10⁻³ (the preset's run) and at η = 10⁻³ (a sweep), pooled in
    either order: each method is the run whose selected configuration validates better, with its cell."""
    runs = [Path("experiments/results/table1-4e7/K_10__mu_max_0.9"), Path(POOLED_LR_RUN)][::order]
    out = tmp_path / "pooled"
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(out), *map(str, runs), "--pool"])
    runpy.run_path("experiments/merge_runs.py", run_name="__main__")
    capsys.readouterr()
    merged = json.loads((out / "summary.json").read_text())["methods"]
    parts = [json.loads((run / "summary.json").read_text())["methods"] for run in runs]
    learners = set(parts[0]) & set(parts[1])
    assert learners == {"rnn", "ti", "import-b0", "import"}
    for method in learners:
        best = max(parts, key=lambda part: part[method]["val_return_best_mean"])[method]
        assert merged[method]["best_config"] == best["best_config"]
        for key in ("test_return_mean", "test_return_std", "val_return_best_mean"):
            assert merged[method][key] == pytest.approx(best[key])
    assert merged["ucb"] == parts[order == -1]["ucb"]  # in one run only: taken as it is
    monkeypatch.setattr(
        sys, "argv", ["merge_runs.py", str(tmp_path / "twice"), POOLED_LR_RUN, POOLED_LR_RUN, "--pool"]
    )
    with pytest.raises(SystemExit, match="'rnn' configuration .* is in two directories"):
        runpy.run_path("experiments/merge_runs.py", run_name="__main__")
