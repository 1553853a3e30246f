"""REPRODUCTION.md and each results directory's README.md, written from the committed results alone
(summary.json, table.md, config.json), the paper's values in `importjax.paper.presets` and the facts of
`experiments/reproduction.toml`. No curves are read, so it runs in seconds and writes the same bytes.

    python -m experiments.reproduction                # writes REPRODUCTION.md
    python -m experiments.reproduction --dirs         # writes experiments/results/*/*/README.md
    python -m experiments.reproduction [--dirs] --check   # exit 1 where a file differs
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import re
import sys
from pathlib import Path

from experiments.reproduction_data import (
    BEST,
    FACTS,
    KEYS,
    LABELS,
    PAPER_TABLES,
    RESULTS,
    ROOT,
    TEXT,
    beyond,
    cell,
    claims,
    summary,
)
from experiments.reproduction_dirs import readme, table
from importjax.paper.presets import PRESETS
from importjax.systems.config import HParams, Shape

SHARED = {"episodes_per_update": [4]}  # every paper-table run's: named once, in the column's header
DEFAULTS = {
    f.name: f.default
    for cls in (HParams, Shape)
    for f in dataclasses.fields(cls)
    if f.default is not dataclasses.MISSING
}


def fmt(c: tuple[float, float]) -> str:
    return f"{c[0]:.2f}({c[1]:.2f})"


def separated(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return abs(a[0] - b[0]) > max(a[1], b[1])


def against_paper(ours: tuple[float, float], paper: tuple[float, float]) -> str:
    if not separated(ours, paper):
        return "level"
    return "above" if ours[0] > paper[0] else "below"


def ratio(ours: float, paper: float) -> float:
    return ours / paper if paper > 0 else paper / ours


def steps(directory: str) -> str:
    """The env steps per run its table.md names (an unfinished or cut run), else its summary's."""
    head = (RESULTS / directory / "table.md").read_text().splitlines()[0]
    match = re.search(r"(unfinished: [\d,]+ of [\d,]+|at [\d,]+) env steps", head)
    return (
        match.group(1).replace("unfinished: ", "") if match else f"{summary(directory)['total_env_steps']:,}"
    )


def paper_section() -> tuple[list[str], list[tuple[str, float, str]]]:
    out, verdicts = [], []
    for name, directories in PAPER_TABLES:
        preset = PRESETS[name]
        out += [f"### {preset.title}", ""]
        rows = []
        for setting, directory in zip(preset.settings, directories, strict=True):
            for method in preset.methods:
                if method not in setting.paper:
                    continue
                ours, paper = cell(directory, method), setting.paper[method]
                verdict, r = against_paper(ours, paper), ratio(ours[0], paper[0])
                verdicts.append((method, r, verdict))
                rows.append([setting.name, LABELS[method], fmt(paper), fmt(ours), f"{r:.2f}", verdict])
        out += table(["setting", "method", "paper", "ours", "ours/paper", "verdict"], rows)
        out += [
            f"Ours from `experiments/results/{'/'.join(directories[0].split('/')[:2])}`"
            + ("" if name != "table1" else " (and the other five `table1-k*-mu*-pooled-4e7`)")
            + f", {steps(directories[0])} env steps per run, 3 seeds.",
            "",
        ]
        out += [TEXT[name], ""] if name in TEXT else []
    return out, verdicts


def side(ref: tuple[str, str] | float, directory: str, method: str) -> tuple[str, tuple[float, float]]:
    if isinstance(ref, float):
        return "", (ref, 0.0)
    where, other = ref
    if other == BEST:
        methods = summary(where)["methods"]
        other = max((m for m in methods if m not in (method, "informed")), key=lambda m: cell(where, m)[0])
    return LABELS[other], cell(where, other)


def compare(a_dir: str, a_method: str, ref, sign: int) -> str:
    """`sign` +1: the claim says a ≥ b; 0: the claim says not separated."""
    a = cell(a_dir, a_method)
    name, b = side(ref, a_dir, a_method)
    relation = "≈" if not separated(a, b) else (">" if a[0] > b[0] else "<")
    against = relation == ">" if sign == 0 else relation != "≈" and (a[0] - b[0]) * sign < 0
    other = f"{name} {b[0]:.2f}" if name else f"{b[0]:g}"
    return f"{LABELS[a_method]} {a[0]:.2f} {relation} {other}" + (", against the claim" if against else "")


def claims_section() -> list[str]:
    rows = []
    for claim, comparisons in claims():
        sides = [c[1] for c in comparisons] + [c[3][0] for c in comparisons if isinstance(c[3], tuple)]
        dirs = sorted({re.sub(r"/(rho|R|K|scenario)_[^/]*$", "", d) for d in sides})
        text = "; ".join(
            (f"{label}: " if label else "") + compare(d, m, ref, s) for label, d, m, ref, s in comparisons
        )
        rows.append([claim, text, ", ".join(f"`{d}`" for d in dirs)])
    return table(["claim of the paper", "ours, by the rule", "results (experiments/results/)"], rows)


def standing(lines: list[list[str]], reference: str) -> list[str]:
    """Per setting, where the reference stands against each row's method, in words, from the verdicts."""
    words = {"behind": "ahead of", "not separated": "level with", "ahead": "behind"}
    out = []
    for setting, group in itertools.groupby(lines, key=lambda line: line[0]):
        rows = list(group)
        parts = [
            f"{w} {', '.join(ms)}" for v, w in words.items() if (ms := [r[1] for r in rows if r[4] == v])
        ]
        out.append(f"- {setting}: {reference} {'; '.join(parts)}.")
    return out + [""]


def beyond_section() -> list[str]:
    out = []
    for title, reference, rows in beyond():
        lines = []
        for label, directory, method, ref in rows:
            c, shown, verdict, where = cell(directory, method), "—", "—", f"`{directory}`"
            if ref:
                r = cell(*ref)
                shown = fmt(r)
                verdict = "not separated" if not separated(c, r) else ("ahead" if c[0] > r[0] else "behind")
                where += "" if ref[0] == directory else f" against `{ref[0]}`"
            lines.append([label, LABELS[method], fmt(c), shown, verdict, steps(directory), where])
        out += [f"### {title}", ""]
        if all(ref == (directory, "import") for _, directory, _, ref in rows):
            out += wide(lines, reference) + standing(lines, reference)
            continue
        header = ["setting", "method", "ours", reference or "—", "verdict", "env steps per run", "results"]
        out += table(header, lines)
    return out + [TEXT["beyond"], ""]


def wide(lines: list[list[str]], reference: str) -> list[str]:
    """One row per setting: the reference's cell, then every other method's, when all share a directory."""
    groups = [list(g) for _, g in itertools.groupby(lines, key=lambda line: line[0])]
    header = ["setting", reference, *(line[1] for line in groups[0]), "env steps per run", "results"]
    rows = [[g[0][0], g[0][3], *(line[2] for line in g), g[0][5], g[0][6]] for g in groups]
    return table(header, rows)


def trained(directory: str) -> list[dict]:
    """The sweep configs a cell's runs trained under: its own, its reproduction setting's, or its pool's."""
    path = RESULTS / directory / "config.json"
    if path.exists():
        return [json.loads(path.read_text())]
    words = FACTS["runs"][directory]["command"].split()
    _, *pooled = [word for word in words if word.startswith("experiments/")]  # the first: the pool itself
    return [json.loads((ROOT / d / "config.json").read_text()) for d in pooled]


def grid_text(configs: list[dict]) -> str:
    """Per method, its configurations over the pooled configs and the values each grid key took; a key
    that some of a method's configs leave out stands at its default there (HParams' or Shape's)."""
    grids: dict[str, list[dict]] = {}
    for config in configs:
        for method in config["methods"]:
            grids.setdefault(method, []).append(config.get("grid") or {})
    groups: dict[str, list[str]] = {}
    for method, method_grids in grids.items():
        if method in ("ucb", "sw-ucb"):
            continue
        keys = sorted({k for g in method_grids for k in g if g[k] != SHARED.get(k)})
        points = {
            point
            for g in method_grids
            for point in itertools.product(*(g[k] if k in g else [DEFAULTS[k]] for k in keys))
        }
        values = [sorted({point[i] for point in points}) for i in range(len(keys))]
        text = ", ".join(
            f"{KEYS.get(k, k)} ∈ {{{', '.join(f'{v:g}' for v in vs)}}}"
            for k, vs in zip(keys, values, strict=True)
        )
        count = f"{len(points)} configuration{'s' if len(points) > 1 else ''}"
        groups.setdefault(f"{count}, {text}", []).append(LABELS[method])
    return "; ".join(f"{', '.join(ms)}: {g}" for g, ms in groups.items())


def budgets_section() -> list[str]:
    rows = []
    for name, directories in PAPER_TABLES:
        preset = PRESETS[name]
        for _, directory in zip(preset.settings, directories, strict=True):
            configs = trained(directory)
            ours = steps(directory)
            paper = "" if ours == f"{preset.paper_env_steps:,}" else f" (paper: {preset.paper_env_steps:,})"
            every = ", ".join(str(e) for e in sorted({c.get("eval_every") for c in configs}, key=str))
            rows.append([f"`{directory}`", ours + paper, every, grid_text(configs)])
    header = ["results", "env steps", "eval every", "grid trained (M = 4 episodes per update)"]
    intervals = {row[2] for row in rows}
    if len(intervals) == 1:  # one interval for every run: said once, below the table
        header, rows = [h for i, h in enumerate(header) if i != 2], [[*r[:2], r[3]] for r in rows]
    same: dict[tuple[str, ...], list[str]] = {}  # directories that ran the same budget and grid: one row
    for row in rows:
        same.setdefault(tuple(row[1:]), []).append(row[0])
    rows = [[", ".join(directories), *rest] for rest, directories in same.items()]
    once = (
        f" Each of these runs evaluates every {next(iter(intervals))} updates." if len(intervals) == 1 else ""
    )
    out = table(header, rows)
    out += [
        f"Env steps are the paper's unless stated.{once} UCB and SW-UCB select their constants on "
        "validation; other keys take the quick grid's values.",
        "",
    ]
    budget = [
        ("quick", "studies/table1-quick/{s}"),
        ("4·10⁶", "studies/table1-4e6/{s}"),
        ("10⁷, 2 × 2 grid", "studies/table1-k{k}-mu{mu}-1e7"),
        ("4·10⁷, η 3·10⁻³", "selection/table1-4e7/{s}"),
        ("4·10⁷, η selected", "paper/table1-k{k}-mu{mu}-pooled-4e7"),
    ]
    rows = []
    for setting in PRESETS["table1"].settings:
        k, mu = setting.options["num_arms"], setting.options["mu_max"]
        s = f"K_{k}__mu_max_{mu}"
        rows.append(
            [setting.name, fmt(setting.paper["import"])]
            + [fmt(cell(p.format(s=s, k=k, mu=mu), "import")) for _, p in budget]
        )
    out += ["IMPORT(β>0) on Table 1 by budget (`experiments/results/*/table1-*`):", ""]
    return out + table(["setting", "paper"] + [b for b, _ in budget], rows)


def counts(verdicts: list[tuple[str, float, str]]) -> str:
    def line(vs: list) -> str:
        by = {v: sum(1 for _, _, x in vs if x == v) for v in ("level", "above", "below")}
        near = sum(1 for _, r, _ in vs if round(r, 2) >= 0.95)  # as the table shows it
        tally = f"{by['level']} level, {by['above']} above, {by['below']} below"
        return f"{len(vs)} cells: {tally}; {near} at ≥ 95 % of the paper"

    mine = [v for v in verdicts if v[0] == "import"]
    return f"All methods, {line(verdicts)}. IMPORT(β>0), {line(mine)}."


def reproduction() -> str:
    paper, verdicts = paper_section()
    out = [
        "# Reproduction of the paper's experiments",
        "",
        "Written by `python -m experiments.reproduction` from the committed `summary.json`, `table.md` and "
        "`config.json` files under `experiments/results/` and the paper's values in "
        "`importjax/paper/presets.py`; "
        "`--check` tells whether this file is current. Each results directory's `README.md` gives its "
        "command, code commit, wall time and machine.",
        "",
        "## Protocol",
        "",
        TEXT["protocol"],
        "",
        "**Differences from the paper:**",
        "",
    ]
    out += [f"- {d}" for d in TEXT["differences"]] + [""]
    out += ["## The paper's tables", "", counts(verdicts), ""] + paper
    out += [
        "## The paper's claims",
        "",
        "Each comparison applies the rule to the cells of the results named: > or < when they are separated, "
        '≈ when not; "best other" is the best other method there, the oracle aside.',
        "",
    ]
    out += claims_section() + [TEXT["mazes"], ""]
    out += ["## Beyond the paper", "", "Each row against its reference, by the same rule.", ""]
    out += beyond_section()
    out += ["## Budgets and grids run", ""] + budgets_section()
    return "\n".join(out).rstrip() + "\n"


def targets(dirs: bool) -> dict[Path, str]:
    if not dirs:
        return {ROOT / "REPRODUCTION.md": reproduction()}
    names = sorted(set(FACTS["runs"]) | set(FACTS["groups"]))
    return {RESULTS / name / "README.md": readme(name) for name in names}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dirs", action="store_true", help="the results directories' README.md files")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 where a file differs from what it writes"
    )
    args = parser.parse_args(argv)
    stale = []
    for path, text in targets(args.dirs).items():
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.relative_to(ROOT))
        else:
            path.write_text(text)
    for path in stale:
        print(f"{path} differs from what python -m experiments.reproduction writes", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
