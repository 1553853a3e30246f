"""`importjax reproduce`: a preset's settings, one run directory each, and the table beside the paper's."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import jax

from importjax.distributed import primary
from importjax.presets import PRESETS, Preset
from importjax.report import table_markdown, write_atomic
from importjax.runs import (
    CONFIG_FILE,
    group_context,
    new_directory,
    prepare_directory,
    read_config,
    read_summary,
    run_sweep,
    sweep_config,
)
from importjax.spec import SweepError
from importjax.sweeps import Sweep

# Drives one setting's sweep: (sweep, directory, config, resume, title, resume hint: None, the
# reproduction gives it).
RunSetting = Callable[[Sweep, Path, dict, bool, str, str | None], object]


def slug(name: str) -> str:
    """A setting's name as a directory name."""
    return "".join(c if c.isalnum() or c in "-." else "_" for c in name).strip("_")


def check_preset(preset: str, budget: str) -> Preset:
    if preset not in PRESETS:
        raise SweepError(f"preset: got {preset!r}, allowed: {', '.join(PRESETS)}")
    if budget not in ("quick", "paper") and not (budget.isdigit() and int(budget) > 0):
        raise SweepError(f"--budget: got {budget!r}, allowed: quick, paper or a positive number of env steps")
    return PRESETS[preset]


def reproduce(
    preset: str,
    budget: str,
    seeds: int,
    eval_episodes: int | None,
    out: Path,
    resume: bool,
    run_setting: RunSetting | None = None,
    eval_every: int | None = None,
    grid: dict[str, list[float]] | None = None,
) -> str:
    """Run every setting of `preset` not finished yet in `out`, then write and return its table.md.

    Every setting's spec is validated before anything runs. `run_setting` drives one setting's sweep
    (default: `run_sweep` with checkpoints after every chunk). `grid` (default: the budget's) is
    recorded in config.json, so that a resume trains the grid the run began with.
    """
    spec = check_preset(preset, budget)
    eval_episodes = spec.eval_episodes if eval_episodes is None else eval_episodes
    eval_every = spec.eval_every if eval_every is None else eval_every
    # A reproduction made before config.json recorded its grid resumes with its settings' grid.
    legacy = resume and (Path(out) / CONFIG_FILE).is_file() and "grid" not in read_config(out)
    if grid is None:
        grid = (legacy and _settings_grid(Path(out), spec)) or spec.budget(budget)[1]
    config = {"command": "reproduce", "preset": preset, "budget": budget, "seeds": seeds}
    config["eval_episodes"] = eval_episodes
    config["eval_every"] = eval_every
    if not legacy:
        config["grid"] = grid
    config.update(group_context())
    specs = {s.name: spec.spec(s, budget, seeds, eval_episodes, eval_every, grid) for s in spec.settings}
    out = prepare_directory(out, config, resume)
    # Every setting planned (and its memory checked) before anything runs.
    sweeps = {s.name: Sweep.create(specs[s.name]) for s in spec.settings if not _finished(out, s.name)}
    with new_directory(out, resume, f"importjax resume {out}"):
        if not resume and primary():
            write_atomic(out / "config.json", json.dumps(config, indent=2) + "\n")
        run_setting = run_setting or _run_setting
        for setting in spec.settings:
            directory = out / slug(setting.name)
            if setting.name not in sweeps:
                continue  # finished before an interruption
            context = {k: v for k, v in config.items() if k not in group_context()}
            setting_config = sweep_config(specs[setting.name], **context, setting=setting.name)
            again = resume and directory.exists()
            prepare_directory(directory, setting_config, again)
            run_setting(sweeps[setting.name], directory, setting_config, again, setting.name, None)
            # Free this setting's compiled programs: XLA's CPU JIT keeps memory mappings per executable,
            # and a whole table's worth of them exhausts the process's map count.
            jax.clear_caches()
        return render_reproduction(out, preset)


def _settings_grid(out: Path, preset: Preset) -> dict[str, list[float]] | None:
    """The grid in the config.json of the first of `preset`'s settings begun in `out`, if any."""
    for setting in preset.settings:
        path = out / slug(setting.name) / CONFIG_FILE
        if path.is_file():
            return read_config(path.parent).get("grid")
    return None


def _finished(out: Path, setting: str) -> bool:
    return (Path(out) / slug(setting) / "summary.json").is_file()


def _run_setting(
    sweep: Sweep, directory: Path, config: dict, resume: bool, title: str, hint: str | None
) -> None:
    run_sweep(sweep, directory, config, resume, title=title, resume_hint=hint)


def render_reproduction(out: Path, preset: str) -> str:
    """table.md of a reproduction directory from its settings' summary.json files, beside the paper."""
    spec = PRESETS[preset]
    summaries, paper = {}, {}
    for setting in spec.settings:
        path = Path(out) / slug(setting.name) / "summary.json"
        if path.is_file():
            summaries[setting.name] = read_summary(path)
            paper[setting.name] = setting.paper
    table = table_markdown(summaries, paper if any(paper.values()) else None, spec.title)
    if primary():
        write_atomic(Path(out) / "table.md", table)
    return table
