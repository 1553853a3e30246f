"""Check REPRODUCTION.md against the committed results: its tables and numbers must come from files.

    python experiments/check_reproduction.py

1. Every "| Method | ..." table of REPRODUCTION.md whose section names a results directory holding a
   `table.md` (re-rendered from summary.json by `importjax report`; a test checks that they agree)
   must consist of rows of that table.md, unchanged.
2. Every decimal number in a table row of REPRODUCTION.md (the claims table included) must be one of
   the numbers of the committed results (means and stds of summary.json at the precision printed,
   every number of a table.md or outcomes*.md, the lowest and highest return of each curves.csv) or
   of the paper (`importjax.paper.presets`).
Prints what it checked; exits 1 listing every difference. Check 2 is by value, not by source: a wrong
number that happens to equal another committed number passes it.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

from importjax.paper.presets import PRESETS

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results"
NUMBER = re.compile(r"(?<![\w.·⁰-⁹])[-−]?\d+\.\d+(?![\w.])")
RESULTS_PATH = re.compile(r"experiments/results/([\w./-]+)")


def numbers_of_results() -> set[str]:
    """Every number the committed results print, as text ("−" and "-" alike)."""
    found: set[str] = set()
    for path in [*RESULTS.rglob("table.md"), *RESULTS.rglob("outcomes*.md"), *RESULTS.glob("*.md")]:
        found |= {n.replace("−", "-") for n in NUMBER.findall(path.read_text())}
    for path in RESULTS.rglob("summary.json"):
        for entry in json.loads(path.read_text())["methods"].values():
            for key in ("test_return_mean", "test_return_std", "val_return_best_mean"):
                if entry.get(key) is not None:
                    found |= {f"{entry[key]:.{digits}f}" for digits in (1, 2)}
    for path in RESULTS.rglob("curves.csv"):
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        for column in ("val_return", "test_return"):
            returns = [float(row[column]) for row in rows]
            found |= {f"{value:.2f}" for value in (min(returns), max(returns))}
    for preset in PRESETS.values():
        for setting in preset.settings:
            for mean, std in setting.paper.values():
                found |= {f"{value:.{digits}f}" for value in (mean, std) for digits in (1, 2)}
    return found | {f"-{n}" for n in found if n.startswith("0.0") and float(n) == 0}


def sections(text: str) -> list[tuple[str, list[str]]]:
    """(heading, lines) of each `## ` section."""
    parts: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("## "):
            parts.append((line[3:], []))
        elif parts:
            parts[-1][1].append(line)
    return parts


def table_rows(lines: list[str]) -> list[list[str]]:
    """The data rows of each markdown table in `lines`."""
    tables, current = [], None
    for line in lines:
        if line.startswith("|"):
            if current is None:
                current = []
                tables.append(current)
            current.append(line)
        else:
            current = None
    return [table[2:] for table in tables if len(table) > 2]


def check(document: Path) -> tuple[list[str], int, int]:
    """(differences, tables checked row by row, numbers checked)."""
    known, problems, tables_checked, numbers_checked = numbers_of_results(), [], 0, 0
    for heading, lines in sections(document.read_text()):
        directories = [RESULTS / p.rstrip("/.") for line in lines for p in RESULTS_PATH.findall(line)]
        rendered = next((d / "table.md" for d in directories if (d / "table.md").is_file()), None)
        for rows in table_rows(lines):
            header = lines[lines.index(rows[0]) - 2]
            committed_lines = rendered.read_text().splitlines() if rendered is not None else []
            if header in committed_lines:  # a table as `importjax report` renders it (others compose)
                committed = set(committed_lines)
                tables_checked += 1
                for row in rows:
                    if row not in committed:
                        problems.append(f"{heading}: row not in {rendered.relative_to(ROOT)}: {row}")
            for row in rows:
                for number in NUMBER.findall(row):
                    numbers_checked += 1
                    if number.replace("−", "-") not in known:
                        problems.append(f"{heading}: {number} is in no committed result ({row[:60]}...)")
    return problems, tables_checked, numbers_checked


def main() -> int:
    problems, tables, numbers = check(ROOT / "REPRODUCTION.md")
    for problem in problems:
        print(problem)
    print(
        f"REPRODUCTION.md: {tables} tables checked row by row, {numbers} numbers, {len(problems)} differences"
    )
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
