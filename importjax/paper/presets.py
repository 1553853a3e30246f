"""The paper's experiments as data: settings, methods, grids, budgets and the paper's own numbers."""

from __future__ import annotations

import dataclasses
from typing import Any

from importjax.sweeps.spec import SweepSpec

# The paper's Table 5 grid, shared by every environment; its batch size bs = 4 is M, episodes per update.
PAPER_GRID = {
    "episodes_per_update": [4],
    "lr": [1e-3, 3e-3],
    "entropy_coef": [1e-1, 1e-2, 1e-3],
    "critic_coef": [1.0, 1e-1, 1e-2],
    "beta": [1.0, 1e-1, 1e-2, 1e-3],
    "informed_fraction": [0.5, 0.75],
}
# The paper evaluates on 100 validation and 100 test episodes every 10 model updates (its appendix C).
PAPER_EVAL_EVERY = 10
# One configuration: the paper's M = 4 and η = 3e-3, the sweep's defaults otherwise. Per env step, M = 4
# learns faster than the sweep's default M = 32 (acrobot, ρ = 0.05, 4e5 steps: TI -268 vs -371, informed
# -288 vs -368).
QUICK_GRID = {"lr": [3e-3], "episodes_per_update": [4]}
# Table 1's configuration takes η = 1e-3: at η = 3e-3 every recurrent π_H on the bandits turns
# deterministic within 1e6 steps (IMPORT(β=0) then plays one arm: 21.77 and 23.32 at K = 5), and at the
# paper's 4e7 steps validation chose η = 1e-3 over 3e-3 for every learner at K = 10 and 20, μ_max = 0.9
# (IMPORT 61.53 against 59.40, and 34.63 against 18.28) and at K = 5, μ_max = 0.5 (REPRODUCTION.md).
BANDIT_QUICK_GRID = {**QUICK_GRID, "lr": [1e-3]}


@dataclasses.dataclass(frozen=True)
class Setting:
    name: str  # column of the table
    env: str
    options: dict[str, Any]
    paper: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)  # method -> (mean, std)


@dataclasses.dataclass(frozen=True)
class Preset:
    name: str
    title: str
    settings: tuple[Setting, ...]
    methods: tuple[str, ...]
    paper_env_steps: int
    quick_env_steps: int
    grid: dict[str, list[float]]  # the paper's grid for this table
    quick_grid: dict[str, list[float]] = dataclasses.field(default_factory=lambda: QUICK_GRID)
    algorithm: str = "a2c"  # the paper's: A2C, REINFORCE for the mazes
    eval_episodes: int = 100  # validation and test episodes per evaluation (the paper's 100)
    eval_every: int = PAPER_EVAL_EVERY  # model updates between evaluations

    def budget(self, budget: str | int) -> tuple[int, dict[str, list[float]]]:
        """(total env steps, grid) for `quick`, `paper`, or an env-step count (with the quick grid)."""
        if budget == "paper":
            return self.paper_env_steps, self.grid
        if budget == "quick":
            return self.quick_env_steps, self.quick_grid
        return int(budget), self.quick_grid

    def spec(
        self,
        setting: Setting,
        budget: str | int,
        seeds: int = 3,
        eval_episodes: int | None = None,
        eval_every: int | None = PAPER_EVAL_EVERY,
        grid: dict[str, list[float]] | None = None,
        test_curve: bool = False,
    ) -> SweepSpec:
        """The sweep of one setting at `budget`, evaluated every `eval_every` updates (the paper's 10;
        None: about 40 evaluations per run) on `eval_episodes` validation and
        test episodes (None: the preset's), over `grid` (None: the budget's); the test return at every
        evaluation with `test_curve`."""
        total_env_steps, budget_grid = self.budget(budget)
        grid = budget_grid if grid is None else grid
        return SweepSpec(
            env=setting.env,
            env_options=setting.options,
            methods=self.methods,
            seeds=seeds,
            total_env_steps=total_env_steps,
            grid=grid,
            eval_every=eval_every,
            eval_episodes=self.eval_episodes if eval_episodes is None else eval_episodes,
            algorithm=self.algorithm,
            test_curve=test_curve,
        )


def _bandit(k: int, mu_max: float, paper: dict[str, tuple[float, float]]) -> Setting:
    options = {"num_arms": k, "mu_max": mu_max, "mu_min": 0.1, "rho": 0.05}
    return Setting(f"K={k}, mu_max={mu_max}", "bandit", options, paper)


def _halfcheetah(family: str, what: str) -> Preset:
    """A brax locomotion family beyond the paper, at ρ = 0 and 0.05."""
    return Preset(
        family,
        f"Beyond the paper: {what} (brax, Gaussian actions, T = 200)",
        tuple(Setting(f"rho={rho}", family, {"rho": rho}) for rho in (0.0, 0.05)),
        ("ts", "rnn", "ti", "import-b0", "import", "informed"),
        paper_env_steps=1_300_000,  # the comparison's budget (HALFCHEETAH_GRID)
        quick_env_steps=500_000,
        grid=HALFCHEETAH_GRID,
        quick_grid=HALFCHEETAH_GRID,
        eval_episodes=16,
        eval_every=40,
    )


def _col(values: dict[str, list[tuple[float, float]]], i: int) -> dict[str, tuple[float, float]]:
    return {method: column[i] for method, column in values.items()}


TABLE1 = {
    "ucb": [(64.67, 0.38), (52.03, 1.13), (37.61, 1.5), (31.12, 0.21), (22.84, 0.97), (15.63, 0.74)],
    "sw-ucb": [(62.17, 0.74), (50.8, 1.21), (33.02, 0.19), (30.06, 1.36), (22.11, 0.69), (14.63, 0.57)],
    "ts": [(68.93, 0.7), (41.35, 0.98), (20.58, 1.86), (28.93, 1.23), (15.23, 0.28), (9.8, 0.64)],
    "rnn": [(73.39, 0.78), (54.21, 2.94), (30.51, 0.8), (31.63, 0.12), (21.19, 0.87), (11.81, 0.94)],
    "ti": [(73.01, 0.86), (58.81, 1.67), (32.22, 0.89), (31.9, 0.82), (21.46, 0.37), (12.78, 0.77)],
    "import-b0": [(72.66, 0.96), (57.62, 0.75), (31.36, 4.55), (30.76, 0.7), (21.53, 2.07), (11.41, 0.46)],
    "import": [(73.13, 0.62), (61.38, 0.62), (42.29, 3.08), (32.44, 1.12), (24.83, 0.87), (14.47, 2.05)],
}
TABLE2 = {
    "ts": [(93.54, 1.99), (85.33, 6.28), (91.34, 4.28)],
    "rnn": [(81.3, 12.7), (73.6, 6.3), (76.0, 4.1)],
    "ti": [(90.4, 0.5), (83.6, 2.4), (80.1, 2.2)],
    "import-b0": [(90.66, 6.6), (69.1, 9.1), (79.0, 2.5)],
    "import": [(96.4, 2.9), (93.4, 3.2), (97.2, 1.5)],
}
TABLE3 = {
    "rnn": [(-406.4, 30.1), (-459.0, 57.5)],
    "ti": [(-278.4, 45.0), (-223.6, 36.3)],
    "ts": [(-242.9, 4.9), (-190.4, 51.9)],
    "import": [(-112.2, 10.8), (-101.7, 11.1)],
}
TABLE4 = {
    "ts": [(72.2, 15.4), (44.9, 8.2), (89.8, 2.2), (49.2, 4.0)],
    "rnn": [(81.4, 9.7), (74.3, 8.4), (79.8, 9.4), (63.2, 6.0)],
    "ti": [(88.6, 4.4), (80.8, 5.0), (85.2, 7.5), (71.2, 8.4)],
    "import": [(77.1, 17.8), (89.4, 6.0), (90.1, 1.5), (88.3, 1.0)],
}

MAZE_GRID = {**PAPER_GRID, "hidden_size": [16, 32], "task_embedding_size": [4, 8]}
# REINFORCE on the sparse maze needs the small entropy bonus: maze2d A, 1e6 steps, IMPORT (η = 3e-3,
# β = 0.1, M = 4) reaches best validation returns 0.48 and 0.88 (2 seeds) with λ_h = 1e-3, 0.05 and 0.03
# with λ_h = 1e-2.
MAZE_QUICK_GRID = {**QUICK_GRID, "entropy_coef": [1e-3]}

# Beyond the paper: Pendulum with a Gaussian head. Its returns (−100…−1600 per episode of 200 steps)
# need reward_scale 0.1 for the critic to keep up; M = 16, λ_c = 0.5 and no entropy bonus: the informed
# oracle on Pendulum-v1's own physics reaches −158.5 in 2·10⁶ steps (experiments/results/studies/sanity/).
PENDULUM_QUICK_GRID = {
    "lr": [3e-3],
    "episodes_per_update": [16],
    "entropy_coef": [0.0],
    "critic_coef": [0.5],
    "reward_scale": [0.1],
}
PENDULUM_GRID = {
    **PENDULUM_QUICK_GRID,
    "lr": [1e-3, 3e-3],
    "entropy_coef": [0.0, 1e-3],
    "beta": [1e-1, 1e-2],
}

# Beyond the paper: brax's HalfCheetah families, one configuration for every method, chosen on the
# informed oracle at a fixed target of 1.5 m/s (experiments/results/studies/halfcheetah-vel-oracle-fixed-1e7):
# η = 1e-3 with initial log-std −1 reaches 80 % of its rise from standing still (−300) to 1e7 (−118.4)
# by 1.3e6 steps, the comparison's budget, as the oracle still improves at 1e7 and 36 runs of 1e7 a
# family are past these cores (1.3e6 took 64 min a family on a 2-core AMD EPYC); log-std 0 gets there
# only after 4.8e6, and η = 3e-3 ends lower (−161.1 and −265.3 at 1e7). 16 evaluation episodes every
# 40 updates, as brax's physics makes an episode about 1000× dearer.
HALFCHEETAH_GRID = {**PENDULUM_QUICK_GRID, "lr": [1e-3], "episodes_per_update": [4], "init_log_std": [-1.0]}

PRESETS = {
    p.name: p
    for p in (
        Preset(
            "table1",
            "Table 1: non-stationary bandits (rho = 0.05, T = 100)",
            tuple(
                _bandit(k, mu_max, _col(TABLE1, i))
                for i, (mu_max, k) in enumerate((m, k) for m in (0.9, 0.5) for k in (5, 10, 20))
            ),
            ("ucb", "sw-ucb", "ts", "rnn", "ti", "import-b0", "import", "informed"),
            paper_env_steps=40_000_000,
            quick_env_steps=300_000,
            grid=PAPER_GRID,
            quick_grid=BANDIT_QUICK_GRID,
        ),
        Preset(
            "table2",
            "Table 2: CartPole, stationary and non-stationary (T = 100)",
            tuple(
                Setting(f"rho={rho}", "cartpole", {"rho": rho}, _col(TABLE2, i))
                for i, rho in enumerate((0.0, 0.05, 0.1))
            ),
            ("ts", "rnn", "ti", "import-b0", "import", "informed"),
            paper_env_steps=10_000_000,
            quick_env_steps=300_000,
            grid=PAPER_GRID,
        ),
        Preset(
            "table3",
            "Table 3: Acrobot, non-stationary (T = 500)",
            tuple(
                Setting(f"rho={rho}", "acrobot", {"rho": rho}, _col(TABLE3, i))
                for i, rho in enumerate((0.01, 0.05))
            ),
            ("rnn", "ti", "ts", "import", "informed"),
            paper_env_steps=6_000_000,
            quick_env_steps=300_000,
            grid=PAPER_GRID,
        ),
        Preset(
            "table4",
            "Table 4: CartPole with task ids as mu (R training tasks)",
            tuple(
                Setting(
                    f"R={r}, rho={rho}", "cartpole-task", {"num_train_tasks": r, "rho": rho}, _col(TABLE4, i)
                )
                for i, (r, rho) in enumerate((r, rho) for r in (10, 100) for rho in (0.0, 0.1))
            ),
            ("ts", "rnn", "ti", "import", "informed"),
            paper_env_steps=10_000_000,
            quick_env_steps=300_000,
            grid=PAPER_GRID,
        ),
        *(
            Preset(
                f"{maze}-{s.lower()}",
                f"{maze.capitalize()}, scenario {s} (REINFORCE{', pixels' if maze == 'maze3d' else ''})",
                (Setting(f"scenario {s}", maze, {"scenario": s}),),
                ("ts", "rnn", "ti", "import"),
                paper_env_steps=10_000_000,
                quick_env_steps=300_000 if maze == "maze2d" else 50_000,
                grid=MAZE_GRID,
                quick_grid=MAZE_QUICK_GRID,
                algorithm="reinforce",
            )
            for maze in ("maze2d", "maze3d")
            for s in ("A", "B")
        ),
        Preset(
            "pendulum",
            "Beyond the paper: Pendulum, physics as mu (Gaussian actions, T = 200)",
            tuple(Setting(f"rho={rho}", "pendulum", {"rho": rho}) for rho in (0.0, 0.05)),
            ("ts", "rnn", "ti", "import-b0", "import", "informed"),
            paper_env_steps=10_000_000,
            quick_env_steps=2_000_000,
            grid=PENDULUM_GRID,
            quick_grid=PENDULUM_QUICK_GRID,
        ),
        _halfcheetah("halfcheetah-vel", "HalfCheetahVel, target velocity as mu"),
        _halfcheetah("halfcheetah-dir", "HalfCheetahDir, running direction as mu"),
    )
}
