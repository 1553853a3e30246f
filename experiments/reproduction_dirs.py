"""Each results directory's README.md: command, code commit, wall time, machine and the commit that
committed it, from its config.json and `experiments/reproduction.toml`."""

from __future__ import annotations

import json

from experiments.reproduction_data import FACTS, RESULTS
from importjax.sweeps.spec import SPEC_DEFAULTS

# Methods registered by a script of experiments/, not by importjax: that script runs and re-renders them.
SCRIPTS = {"import-head-from-informed": "experiments.head_ablation"}


def program(config: dict | None) -> str:
    """What runs a directory's commands: `importjax`, or the script that registers one of its methods."""
    scripts = [SCRIPTS[m] for m in (config or {}).get("methods", []) if m in SCRIPTS]
    return f"python -m {scripts[0]}" if scripts else "importjax"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows] + [""]


def command(directory: str, config: dict | None) -> str:
    fact = FACTS["runs"].get(directory, {})
    if "command" in fact:
        return fact["command"] if "`" in fact["command"] else f"`{fact['command']}`"
    if config is None:
        return "not recorded"
    if config["command"] == "reproduce":
        return (
            f"`importjax reproduce {config['preset']} --budget {config['budget']} --seeds {config['seeds']}`"
        )
    parts = [program(config), "sweep --env", config["env"]]
    if config.get("env_options"):
        parts += ["--env-option", " ".join(f"{k}={v}" for k, v in config["env_options"].items())]
    parts += ["--methods", " ".join(config["methods"]), "--seeds", str(config["seeds"])]
    if config["grid"]:
        parts += [
            "--grid",
            " ".join(f"{k}={','.join(f'{v:g}' for v in vs)}" for k, vs in config["grid"].items()),
        ]
    parts += ["--total-env-steps", str(config["total_env_steps"])]
    parts += [f"--eval-every {config['eval_every']}"] if config.get("eval_every") else []
    episodes = config.get("eval_episodes", SPEC_DEFAULTS["eval_episodes"])
    parts += [f"--eval-episodes {episodes}"] if episodes != SPEC_DEFAULTS["eval_episodes"] else []
    parts += [f"--algorithm {config['algorithm']}"] if config.get("algorithm") not in (None, "a2c") else []
    return "`" + " ".join(parts) + "`"


def readme(directory: str) -> str:
    path = RESULTS / directory / "config.json"
    config = json.loads(path.read_text()) if path.exists() else None
    if directory in FACTS["groups"]:
        rows = []
        for sub in sorted(p.name for p in (RESULTS / directory).iterdir() if p.is_dir()):
            name = f"{directory}/{sub}"
            fact, sub_config = FACTS["group_runs"].get(name, {}), RESULTS / name / "config.json"
            conf = json.loads(sub_config.read_text()) if sub_config.exists() else None
            rows.append(
                [
                    f"`{sub}`",
                    command(name, conf),
                    fact.get("code", "not recorded"),
                    fact.get("wall", "not recorded"),
                    f"{fact.get('committed', '?')}, {fact.get('date', '?')}",
                ]
            )
        by_script = {}
        for path in sorted((RESULTS / directory).rglob("config.json")):
            name = program(json.loads(path.read_text()))
            if name != "importjax":
                by_script.setdefault(name, []).append(f"`{path.parent.relative_to(RESULTS / directory)}`")
        renders = [f"- `importjax report experiments/results/{directory}/DIR` re-renders `table.md` of DIR"]
        renders += [
            f"- `{name} report experiments/results/{directory}/DIR` re-renders `table.md` of a DIR made with "
            f"a method that script registers, not importjax: {', '.join(dirs)}"
            for name, dirs in by_script.items()
        ]
        head = [
            f"# {directory}",
            "",
            FACTS["groups"][directory][:1].upper() + FACTS["groups"][directory][1:] + ".",
            "",
            "Machine: 2 cores, model not recorded. Walls on shared cores unless they say alone.",
            "",
        ]
        return (
            "\n".join(head + table(["directory", "command", "code", "wall", "committed"], rows) + renders)
            + "\n"
        )
    fact = FACTS["runs"][directory]
    lines = [
        f"# {directory}",
        "",
        fact["what"] + ".",
        "",
        f"- Command: {command(directory, config)}",
        f"- Code: {fact['code']}",
        f"- Wall time: {fact['wall']}",
        f"- Machine: {fact['machine']}",
        f"- Committed in {fact['committed']}, {fact['date']}",
    ]
    if config is not None and (RESULTS / directory / "table.md").exists():
        what = " and its settings'" if config["command"] == "reproduce" else ""
        outside = [f"`{m}`" for m in config.get("methods", []) if m in SCRIPTS]
        if outside:  # `importjax report` does not know a script's method
            what = f" ({', '.join(outside)}: a method that script registers, not importjax)"
        render = f"`{program(config)} report experiments/results/{directory}`"
        lines.append(f"- {render} re-renders `table.md`{what}")
    return "\n".join(lines) + "\n"
