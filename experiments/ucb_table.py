"""UCB and SW-UCB on the six bandit settings of the paper's Table 1, tuned on validation tasks.

K in {5, 10, 20} x mu_max in {0.9, 0.5}, mu_min = 0.1, rho = 0.05, T = 100, 3 seeds. The bandit
baselines do not learn, so total_env_steps=1 gives a single evaluation (100 validation and 100 test
tasks per seed); the configuration with the best mean validation return is reported on test tasks.

    python -m experiments.ucb_table            # writes experiments/results/studies/ucb_table.md
"""

from __future__ import annotations

import argparse
import pathlib
import time

import importjax

UCB_C = [0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0]
WINDOW = [5, 10, 15, 20, 25, 35, 50, 75, 100]
# Table 1 of the paper: (K, mu_max) -> (UCB, SW-UCB) mean test return.
PAPER = {
    (5, 0.9): (64.67, 62.17),
    (10, 0.9): (52.03, 50.8),
    (20, 0.9): (37.61, 33.02),
    (5, 0.5): (31.12, 30.06),
    (10, 0.5): (22.84, 22.11),
    (20, 0.5): (15.63, 14.63),
}
TOLERANCE = 2.5
RESULTS = pathlib.Path(__file__).parent / "results" / "studies" / "ucb_table.md"


def run_setting(k: int, mu_max: float, seeds: int) -> dict:
    result = importjax.sweep(
        "bandit",
        {"num_arms": k, "mu_max": mu_max, "mu_min": 0.1, "rho": 0.05},
        methods=["ucb", "sw-ucb"],
        seeds=seeds,
        total_env_steps=1,
        grid={"ucb_c": UCB_C, "window": WINDOW},
    )
    return result.summary()["methods"]


def fmt(mean, std) -> str:
    return f"{mean:.2f} ({std:.2f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--out", type=pathlib.Path, default=RESULTS)
    args = parser.parse_args()

    start = time.time()
    lines = [
        "| setting | UCB ours | UCB paper | within ±2.5 | SW-UCB ours | SW-UCB paper "
        "| UCB best c | SW-UCB best c / window |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (k, mu_max), (ucb_paper, sw_paper) in PAPER.items():
        t0 = time.time()
        summary = run_setting(k, mu_max, args.seeds)
        ucb, sw = summary["ucb"], summary["sw-ucb"]
        ok = abs(ucb["test_return_mean"] - ucb_paper) <= TOLERANCE
        ucb_cfg, sw_cfg = ucb["best_config"], sw["best_config"]
        ucb_ours = fmt(ucb["test_return_mean"], ucb["test_return_std"])
        sw_ours = fmt(sw["test_return_mean"], sw["test_return_std"])
        lines.append(
            f"| K={k}, mu_max={mu_max} | {ucb_ours} | {ucb_paper} "
            f"| {'yes' if ok else 'no'} | {sw_ours} | {sw_paper} "
            f"| {ucb_cfg['ucb_c']:g} | {sw_cfg['ucb_c']:g} / {sw_cfg['window']:g} |"
        )
        print(lines[-1], f"({time.time() - t0:.1f}s)", flush=True)
    elapsed = time.time() - start
    table = "\n".join(
        [
            "# UCB and SW-UCB on Table 1 (mu_min = 0.1, rho = 0.05, T = 100)",
            "",
            f"{args.seeds} seeds, 100 test tasks per seed; mean (std over seeds) test return of the "
            "configuration with the best mean validation return.",
            f"Grid: ucb_c in {UCB_C}; window in {WINDOW}.",
            "",
            *lines,
            "",
            f"Wall time: {elapsed:.0f} s.",
            "",
        ]
    )
    print()
    print(table)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)


if __name__ == "__main__":
    main()
