"""Where each configuration of a method stops improving: its validation return, smoothed as the plots
are and averaged over seeds, at a few budgets; the env steps at which it first reaches 80 % and 95 % of
its rise from the first evaluation to its best; and its rise over the run's last fifth (near 0 once it
has stopped improving).

    python -m experiments.plateau RUN_DIR [--method informed] [--at 1000000 3000000 10000000]

RUN_DIR holds a curves.npz (a finished run's directory, or the partial/ that `importjax report` writes
for one still training). Only the keys that differ between configurations
are shown. Prints a Markdown table and writes it to RUN_DIR/plateau-METHOD.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from importjax.io.curves import read_curves
from importjax.io.files import write_atomic
from importjax.io.report import method_label
from importjax.sweeps.results import config_label
from importjax.sweeps.selection import smooth

FRACTIONS = (0.8, 0.95)


def reached(steps: np.ndarray, values: np.ndarray, fraction: float) -> float:
    """The first env step at which `values` has risen `fraction` of the way from its first to its best."""
    target = values[0] + fraction * (values.max() - values[0])
    return float(steps[np.argmax(values >= target)])


def plateau_table(directory: Path, method: str, budgets: list[int]) -> str:
    curves = read_curves(directory / "curves.npz")
    if method not in curves:
        raise SystemExit(
            f"plateau.py: error: --method: {method!r} is not in {directory}; allowed: {', '.join(curves)}"
        )
    result = curves[method]
    varied = sorted(k for k in result.configs[0] if len({str(c.get(k)) for c in result.configs}) > 1)
    header = ["configuration", *(f"{b:,}" for b in budgets), *(f"{f:.0%} of its rise at" for f in FRACTIONS),
              "rise over the last fifth"]  # fmt: skip
    lines = [f"{method_label(method)}: validation return, smoothed, mean over {result.val_return.shape[1]} "
             "seed(s)", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]  # fmt: skip
    for c, config in enumerate(result.configs):
        keep = result.valid[c].all(0)  # evaluations every seed counted
        steps, values = result.env_steps[c, 0, keep], smooth(result.val_return[c][:, keep]).mean(0)
        cells = [f"{values[np.abs(steps - b).argmin()]:.1f}" if b <= steps[-1] else "—" for b in budgets]
        cells += [f"{reached(steps, values, f):,.0f}" for f in FRACTIONS]
        cells.append(f"{values[-1] - values[np.abs(steps - 0.8 * steps[-1]).argmin()]:+.1f}")
        label = config_label({k: config[k] for k in varied}) or "the one configuration"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--method", default="informed")
    parser.add_argument("--at", nargs="+", type=int, default=[1_000_000, 3_000_000, 10_000_000])
    args = parser.parse_args()
    table = plateau_table(args.run_dir, args.method, args.at)
    write_atomic(args.run_dir / f"plateau-{args.method}.md", table)
    print(table, end="")


if __name__ == "__main__":
    main()
