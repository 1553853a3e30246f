"""What REPRODUCTION.md compares: the results directories of the paper's tables, its claims and the
comparisons beyond it, as (directory, method) cells of the committed summary.json files."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results"
FACTS = tomllib.loads((ROOT / "experiments" / "reproduction.toml").read_text())
TEXT = FACTS["text"]
LABELS = {
    "ucb": "UCB",
    "sw-ucb": "SW-UCB",
    "ts": "TS",
    "rnn": "RNN",
    "ti": "TI",
    "import-b0": "IMPORT(β=0)",
    "import": "IMPORT(β>0)",
    "informed": "Informed (oracle)",
    "import-head-from-informed": "IMPORT, φ from π_μ only",
}
# The paper's tables: per setting of the preset, the results directory of the largest budget run.
T1 = {(k, mu): f"paper/table1-k{k}-mu{mu}-pooled-4e7" for mu in (0.9, 0.5) for k in (5, 10, 20)}
T2 = {rho: f"paper/table2-1e7/rho_{rho}" for rho in (0.0, 0.05, 0.1)}
T3 = {rho: f"paper/table3-6e6/rho_{rho}" for rho in (0.01, 0.05)}
T4 = {(r, rho): f"paper/table4-1e7/R_{r}__rho_{rho}" for r in (10, 100) for rho in (0.0, 0.1)}
PAPER_TABLES = (("table1", list(T1.values())), ("table2", list(T2.values())))
PAPER_TABLES += (("table3", list(T3.values())), ("table4", list(T4.values())))
M2A, M2B = "paper/maze2d-a-grid-2e6", "paper/maze2d-b-5e6/scenario_B"
B6I, B6O = (
    "studies/ablations/maze2d-b-import-entropy1e-2-6seeds-5e6",
    "studies/ablations/maze2d-b-others-entropy1e-2-6seeds-5e6",
)
M3A, M3B = "paper/maze3d-a-all-at-3.7e6", "paper/maze3d-b-all-at-1.75e6"
BEST = "best other"
KEYS = {
    "episodes_per_update": "M",
    "lr": "η",
    "entropy_coef": "λ_h",
    "beta": "β",
    "critic_coef": "λ_c",
}  # the best mean of the other methods of that directory, the oracle left out


def summary(directory: str) -> dict:
    return json.loads((RESULTS / directory / "summary.json").read_text())


def cell(directory: str, method: str) -> tuple[float, float]:
    entry = summary(directory)["methods"][method]
    return entry["test_return_mean"], entry["test_return_std"]


def claims() -> list[tuple[str, list[tuple[str, str, str, object, int]]]]:
    """(claim, [(label, directory, method, the other side: (directory, method) or a number, sign)])."""
    t1 = [("K=10", T1[10, 0.9]), ("K=20", T1[20, 0.9])]
    return [
        (
            "Bandits, μ_max 0.9: IMPORT ≥ TI ≥ RNN",
            [(k, d, m, (d, o), 1) for k, d in t1 for m, o in (("import", "ti"), ("ti", "rnn"))],
        ),
        (
            "Bandits K = 20, μ_max 0.9: IMPORT beats UCB",
            [("", T1[20, 0.9], "import", (T1[20, 0.9], "ucb"), 1)],
        ),
        (
            "Bandits μ_max 0.5: IMPORT best",
            [(f"K={k}", T1[k, 0.5], "import", (T1[k, 0.5], BEST), 1) for k in (5, 10, 20)],
        ),
        (
            "Bandits: IMPORT(β>0) ≥ IMPORT(β=0)",
            [(f"K={k}, μ_max {mu}", d, "import", (d, "import-b0"), 1) for (k, mu), d in T1.items()],
        ),
        ("CartPole ρ > 0: IMPORT best", [(f"ρ={r}", T2[r], "import", (T2[r], BEST), 1) for r in (0.05, 0.1)]),
        ("CartPole ρ = 0: IMPORT best", [("ρ=0", T2[0.0], "import", (T2[0.0], BEST), 1)]),
        (
            "CartPole: IMPORT(β>0) ≥ IMPORT(β=0)",
            [(f"ρ={r}", d, "import", (d, "import-b0"), 1) for r, d in T2.items()],
        ),
        ("Acrobot: IMPORT best, far ahead", [(f"ρ={r}", d, "import", (d, BEST), 1) for r, d in T3.items()]),
        (
            "CartPole-task: IMPORT best on unseen tasks",
            [(f"R={r}, ρ={rho}", d, "import", (d, BEST), 1) for (r, rho), d in T4.items()],
        ),
        (
            "Maze2d A: IMPORT learns faster than TI and RNN (at 2·10⁶)",
            [("", M2A, "import", (M2A, o), 1) for o in ("ti", "rnn")],
        ),
        (
            "Maze2d B: IMPORT solves B, a bit faster than the others (5·10⁶, quick grid)",
            [("", M2B, "import", (M2B, o), 1) for o in ("ts", "rnn", "ti")],
        ),
        (
            "the same at λ_h = 10⁻², 6 seeds (5·10⁶)",
            [("", B6I, "import", (B6O, o), 1) for o in ("ts", "rnn", "ti")],
        ),
        (
            "Maze3d A: IMPORT learns faster than TI and RNN; TS struggles (at 3.7·10⁶)",
            [("", M3A, "import", (M3A, o), 1) for o in ("ti", "rnn", "ts")],
        ),
        (
            "Maze3d B: no method solves it (each against 0, at 1.75·10⁶)",
            [("", M3B, m, 0.0, 0) for m in ("ts", "rnn", "ti", "import")],
        ),
    ]


def _against(directory: str, reference: str = "import") -> list:
    methods = summary(directory)["methods"]
    return [(m, (directory, reference)) for m in methods if m != reference]


def beyond() -> list[tuple[str, str, list[tuple[str, str, str, tuple[str, str] | None]]]]:
    """(title, reference, [(setting, directory, method, the (directory, method) it is compared with)])."""
    pol = "studies/ablations/maze2d-a-informed-policy/"
    head, imp = pol + "import-head-from-informed-entropy1e-2", pol + "import-entropy1e-2-lambda0.5-0.75"
    oracle = {
        "Maze2d A": "studies/ablations/maze2d-a-informed-grid-2e6",
        "Maze3d A": "studies/ablations/maze3d-a-informed-entropy1e-2-lr3e-4-3e6",
        "Maze3d B": "studies/maze3d-b-oracle-3e6-partial",
    }
    learner = {
        "Maze2d A": M2A,
        "Maze3d A": "selection/maze3d-a-import-6e6-partial",
        "Maze3d B": "selection/maze3d-b-import-6e6",
    }
    m32 = [f"table2-1e6/rho_{r}" for r in (0.0, 0.05, 0.1)] + [f"table3-1e6/rho_{r}" for r in (0.01, 0.05)]
    m32 += [f"table4-1e6/R_{r}__rho_{rho}" for r in (10, 100) for rho in (0.0, 0.1)]
    sanity = (
        "studies/sanity/acrobot-oracle-default-physics",
        "studies/sanity/cartpole-oracle-default-physics",
        "studies/sanity/pendulum-oracle-default-physics",
        "studies/halfcheetah-vel-oracle-fixed-1e7",
    )
    acrobot = "studies/acrobot-import-rho0.01-6e6"
    changed = (
        ("λ_h 10⁻³", "entropy1e-3"),
        ("λ_h 10⁻¹", "entropy0.1"),
        ("η 10⁻³", "lr1e-3"),
        ("L = 20", "l20"),
    )
    pendulum = [(f"ρ={r}", f"studies/pendulum-1e7/rho_{r}") for r in (0.0, 0.05)]
    h32, h16_32 = "studies/maze3d-a-hs32-6e6-partial", "studies/maze3d-a-hs16-32-at-2.9e6"
    cheetah = [
        (f"{name} ρ={r}", f"studies/{family}-1.3e6/rho_{r}")
        for family, name in (("halfcheetah-dir", "direction"), ("halfcheetah-vel", "velocity"))
        for r in (0.0, 0.05)
    ]
    return [
        (
            "Pendulum, physics as μ (Gaussian actions, T = 200)",
            "IMPORT(β>0)",
            [(label, d, m, ref) for label, d in pendulum for m, ref in _against(d)],
        ),
        (
            "HalfCheetah (brax), μ in the reward only, r_{t−1} observed (Gaussian actions, T = 200)",
            "IMPORT(β>0)",
            [(label, d, m, ref) for label, d in cheetah for m, ref in _against(d)],
        ),
        (
            "Acrobot ρ = 0.01, IMPORT(β>0), one preset value changed (3 seeds, 6·10⁶)",
            "the preset's configuration",
            [("the preset's, at c3237c0", T3[0.01], "import", (acrobot, "import"))]
            + [
                (label, f"studies/acrobot-import-{name}-rho0.01-6e6", "import", (acrobot, "import"))
                for label, name in changed
                if (RESULTS / f"studies/acrobot-import-{name}-rho0.01-6e6").is_dir()
            ],
        ),
        (
            "IMPORT on the mazes against the informed oracle, told μ",
            "the oracle",
            [(maze, learner[maze], "import", (oracle[maze], "informed")) for maze in oracle],
        ),
        (
            "IMPORT with φ trained by π_μ only (`experiments/head_ablation.py`)",
            "IMPORT(β>0)",
            [
                ("Maze2d A, λ_h 10⁻²", head, "import-head-from-informed", (imp, "import")),
                (
                    "Maze2d B, λ_h selected",
                    "studies/ablations/maze2d-b-head-from-informed-5e6",
                    "import-head-from-informed",
                    ("studies/ablations/maze2d-b-import-5e6", "import"),
                ),
            ],
        ),
        (
            "Maze3d A, hidden size hs from the maze grid {16, 32} (3 seeds)",
            "IMPORT(β>0)",
            [
                ("hs 16 against hs 32", learner["Maze3d A"], "import", (h32, "import")),
                ("hs selected per method", h16_32, "ts", (h16_32, "import")),
            ],
        ),
        (
            "M = 4 against M = 32 episodes per update, IMPORT(β>0), 10⁶ steps",
            "M = 32",
            [
                (d.replace("-1e6/", " "), f"studies/{d}", "import", (f"studies/m32/{d}", "import"))
                for d in m32
            ],
        ),
        (
            "Learner sanity: the oracle on each family's reference physics (ρ = 0)",
            "",
            [(d.split("/")[-1].split("-")[0], d, "informed", None) for d in sanity],
        ),
    ]
