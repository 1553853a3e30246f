"""The experiment scripts on a tiny run directory."""

import json
import re
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from importjax.cli.main import main
from importjax.io.curves import write_curves
from importjax.sweeps.results import MethodResult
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
        runpy.run_module("experiments.maze_outcomes", run_name="__main__")
        lines = (out / name).read_text().splitlines()
        assert [line.split(" | ")[0] for line in lines[2:]] == labels
        for line in lines[2:]:
            right, wrong, timeout, saw_sign = (float(c.strip(" %")) for c in line.split(" | ")[1:5])
            assert abs(right + wrong + timeout - 100) <= 2  # each episode ends one way (rounding)
            assert 0 <= saw_sign <= 100
    assert lines[2].split(" | ")[1:5] == lines[3].split(" | ")[1:5]  # one seed: its row is the mean


# A README's re-render lines: "- `COMMAND` re-renders `table.md`...", those of a collection's README with
# DIR for a directory below it, and where they hold for some only, a list of them after a colon.
RENDERS = re.compile(
    r"^- `((?:importjax|python -m experiments\.\w+) report experiments/results/\S+)` "
    r"re-renders `table\.md`(.*)$",
    re.M,
)


def rerender_command(directory: Path) -> str:
    """The command that the README nearest to `directory` (its own, else one above) names for it."""
    readme = next(p / "README.md" for p in [directory, *directory.parents] if (p / "README.md").is_file())
    name = directory.relative_to(readme.parent).as_posix()
    candidates = []
    for command, rest in RENDERS.findall(readme.read_text()):
        listed = re.findall(r"`([^`]+)`", rest.partition(": ")[2])
        if not listed or name in listed:
            candidates.append((bool(listed), command))
    assert candidates, f"{readme} names no command that re-renders {directory}"
    return max(candidates)[1].replace("DIR", name)  # a list naming it before the general line


def test_every_committed_result_renders_its_committed_table_by_its_readmes_command(tmp_path, monkeypatch):
    """The command each committed run directory's README names, run on a copy of the results with every
    table.md removed, writes its committed table.md again."""
    results = Path("experiments/results")
    copy = tmp_path / "results"
    shutil.copytree(results, copy)
    directories = sorted(c.parent for c in results.rglob("config.json"))
    for directory in directories:
        (copy / directory.relative_to(results) / "table.md").unlink()
    registered = dict(METHODS)
    for command in dict.fromkeys(rerender_command(d) for d in directories):
        program, *args = command.replace(str(results), str(copy)).split()
        try:
            if program == "importjax":
                main(args)
            else:  # python -m MODULE ...: a module registering its own methods, run as its README says
                module, *rest = args[1:]
                monkeypatch.setattr(sys, "argv", [module, *rest])
                runpy.run_module(module, run_name="__main__")
        finally:  # what a script registered is gone for the next command
            METHODS.clear()
            METHODS.update(registered)
    for directory in directories:
        rendered = copy / directory.relative_to(results) / "table.md"
        assert rendered.read_text() == (directory / "table.md").read_text(), directory
    assert len(directories) > 150


def test_reproduction_md_is_what_its_script_writes():
    done = subprocess.run(
        [sys.executable, "-m", "experiments.reproduction", "--check"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr


SCRIPT_TABLES = [("per-seed", "per_seed", slice(2, None)), ("plateau", "plateau", slice(1, -3))]


@pytest.mark.parametrize(("prefix", "script", "budgets_at"), SCRIPT_TABLES)
def test_committed_tables_of_the_scripts_are_what_they_write(
    prefix, script, budgets_at, tmp_path, monkeypatch, capsys
):
    committed = sorted(Path("experiments/results").rglob(f"{prefix}-*.md"))
    assert committed
    for i, table in enumerate(committed):
        out = tmp_path / str(i)
        out.mkdir()
        for name in ("summary.json", "curves.npz"):
            (out / name).write_bytes((table.parent / name).read_bytes())
        method = table.stem.removeprefix(f"{prefix}-")
        header = table.read_text().splitlines()[2].strip("| ").split(" | ")
        budgets = [cell.replace(",", "") for cell in header[budgets_at]]
        monkeypatch.setattr(sys, "argv", [script, str(out), "--method", method, "--at", *budgets])
        runpy.run_module(f"experiments.{script}", run_name="__main__")
        assert (out / table.name).read_text() == table.read_text() == capsys.readouterr().out


def test_plateau_finds_where_a_curve_stops_rising(tmp_path, monkeypatch, capsys):
    steps = np.arange(1, 101) * 10_000.0  # a rise from -300 to -100 by 400,000 steps, then flat
    rising = np.minimum(-300 + steps / 2_000, -100.0)
    curves = np.stack([rising, np.full_like(rising, -250.0)])[:, None, :]  # (C=2, S=1, E=100)
    configs = [{"lr": 1e-3, "gamma": 0.95}, {"lr": 3e-3, "gamma": 0.95}]
    result = MethodResult(
        "informed", configs, np.broadcast_to(steps, curves.shape), curves, curves,
        np.ones(curves.shape, bool), np.zeros((2, 1), bool),
    )  # fmt: skip
    write_curves(tmp_path / "curves.npz", {"informed": result})
    monkeypatch.setattr(sys, "argv", ["plateau.py", str(tmp_path), "--at", "200000", "1000000"])
    runpy.run_module("experiments.plateau", run_name="__main__")
    rows = [line.split(" | ") for line in capsys.readouterr().out.splitlines()[4:]]
    assert rows[0][0] == "| lr=0.001" and rows[1][0] == "| lr=0.003"  # only the key that differs
    assert [float(c) for c in rows[0][1:3]] == pytest.approx([-201.0, -100.0], abs=1.5)  # smoothed
    at_80, at_95 = (float(c.replace(",", "")) for c in rows[0][3:5])
    assert 300_000 < at_80 < at_95 < 420_000 and rows[0][5] == "+0.0 |"
    assert rows[1][5] == "+0.0 |"


def test_merge_runs_puts_each_method_of_separate_runs_in_one_table(tmp_path, monkeypatch, capsys):
    oracle = "experiments/results/studies/ablations/maze3d-a-informed-entropy1e-2-lr3e-4-3e6"
    import_ = "experiments/results/studies/maze3d-a-import-3e6"
    out = tmp_path / "merged"
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(out), oracle, import_])
    runpy.run_module("experiments.merge_runs", run_name="__main__")
    table = (out / "table.md").read_text().splitlines()
    rows = {line.split(" | ")[0]: line for line in table[2:]}
    for directory, label in ((oracle, "| Informed (oracle)"), (import_, "| IMPORT(β>0)")):
        assert rows[label] in Path(directory, "table.md").read_text().splitlines()  # its own cell
    assert (out / "curves.png").stat().st_size > 0
    assert f"`{import_}` | 3,000,000" in (out / "sources.md").read_text()
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(tmp_path / "twice"), import_, import_])
    with pytest.raises(SystemExit, match="'import' is in two directories"):
        runpy.run_module("experiments.merge_runs", run_name="__main__")


def test_merge_runs_until_a_common_budget_selects_as_the_shorter_run_did(tmp_path, monkeypatch, capsys):
    """IMPORT's 6e6 run cut at 3e6 gives the table of the 3e6 run whose records it repeats."""
    longer, shorter = (
        "experiments/results/selection/maze3d-a-import-6e6-partial",
        "experiments/results/studies/maze3d-a-import-3e6",
    )
    out = tmp_path / "at-3e6"
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(out), longer, "--until", "3000000"])
    runpy.run_module("experiments.merge_runs", run_name="__main__")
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
        runpy.run_module("experiments.merge_runs", run_name="__main__")


def test_head_ablation_stops_term_a_at_the_policy_head(monkeypatch):
    with monkeypatch.context():  # the registration is undone after the test
        monkeypatch.setattr("importjax.systems.methods.METHODS", dict(METHODS))
        cls = runpy.run_module("experiments.head_ablation")["ImportHeadFromInformed"]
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


POOLED_LR_RUN = "experiments/results/selection/table1-k10-mu0.9-lr1e-3-4e7"


@pytest.mark.parametrize("order", [1, -1])
def test_merge_runs_pool_selects_over_the_configurations_of_both_runs(order, tmp_path, monkeypatch, capsys):
    """Table 1's K = 10 bandit at η = 3·10⁻³ (the preset's run) and at η = 10⁻³ (a sweep), pooled in
    either order: each method is the run whose selected configuration validates better, with its cell."""
    runs = [Path("experiments/results/selection/table1-4e7/K_10__mu_max_0.9"), Path(POOLED_LR_RUN)][::order]
    out = tmp_path / "pooled"
    monkeypatch.setattr(sys, "argv", ["merge_runs.py", str(out), *map(str, runs), "--pool"])
    runpy.run_module("experiments.merge_runs", run_name="__main__")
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
        runpy.run_module("experiments.merge_runs", run_name="__main__")


def test_benchmarks_md_is_what_its_script_writes_from_the_log():
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.render", "--check"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_readme_stays_under_1200_words():
    assert len(Path("README.md").read_text().split()) < 1200
