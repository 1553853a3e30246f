"""`importjax reproduce`: a preset's settings, one run directory each, and the table beside the paper's."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import jax

from importjax.errors import RunDirectoryError, SweepError
from importjax.io.directory import (
    CONFIG_FILE,
    SETTINGS_KEY,
    RunDirectory,
    check_new,
    check_resumable,
    group_context,
    new_directory,
    sweep_config,
)
from importjax.io.files import write_atomic, write_json
from importjax.io.report import run_table, table_markdown
from importjax.io.runner import RunOptions, run_sweep
from importjax.io.summary import FILE as SUMMARY_FILE
from importjax.io.summary import read_summary
from importjax.paper.presets import PRESETS, Preset
from importjax.sweeps.distributed import primary
from importjax.sweeps.spec import check_positive_int
from importjax.sweeps.sweep import Sweep

# Drives one setting's sweep: (sweep, directory, config, resume, options), as `run_sweep`.
RunSetting = Callable[[Sweep, Path, dict, bool, RunOptions], object]


def slug(name: str) -> str:
    """A setting's name as a directory name."""
    return "".join(c if c.isalnum() or c in "-." else "_" for c in name).strip("_")


def valid_budget(budget: object) -> bool:
    """quick, paper, or a positive number of env steps (as a string)."""
    return isinstance(budget, str) and (
        budget in ("quick", "paper") or (budget.isdigit() and int(budget) > 0)
    )


def _positive_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


# A reproduction directory's config.json: each field of `Reproduction`, checked when it is read.
CONFIG_CHECKS = {
    "preset": lambda v: isinstance(v, str) and v in PRESETS,
    "budget": valid_budget,
    "seeds": _positive_int,
    "eval_episodes": _positive_int,
    "eval_every": _positive_int,
    "grid": lambda v: isinstance(v, dict) and all(isinstance(x, list) and x for x in v.values()),
}


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """What `importjax reproduce` was given: a reproduction directory's config.json."""

    preset: str
    budget: str = "quick"  # quick, paper, or a number of env steps
    seeds: int = 3
    eval_episodes: int | None = None  # None: the preset's
    eval_every: int | None = None  # None: the preset's
    grid: dict[str, list[float]] | None = None  # None: the budget's
    test_curve: bool = False  # the test return at every evaluation (SweepSpec.test_curve)

    def __post_init__(self):
        if self.preset not in PRESETS:
            raise SweepError(f"preset: got {self.preset!r}, allowed: {', '.join(PRESETS)}")
        if not valid_budget(self.budget):
            raise SweepError(
                f"--budget: got {self.budget!r}, allowed: quick, paper or a positive number of env steps"
            )
        if self.eval_every is not None:
            check_positive_int("--eval-every", self.eval_every)
        preset = PRESETS[self.preset]
        set_field = object.__setattr__  # frozen: the preset's defaults filled in once, here
        set_field(
            self, "eval_episodes", preset.eval_episodes if self.eval_episodes is None else self.eval_episodes
        )
        set_field(self, "eval_every", preset.eval_every if self.eval_every is None else self.eval_every)
        set_field(self, "grid", preset.budget(self.budget)[1] if self.grid is None else self.grid)

    @property
    def table(self) -> Preset:
        return PRESETS[self.preset]

    @classmethod
    def of(cls, run: RunDirectory) -> Reproduction:
        """The reproduction a directory's config.json records, or one line naming the field it holds wrong."""
        for key, ok in CONFIG_CHECKS.items():
            if key not in run.config or not ok(run.config[key]):
                raise RunDirectoryError(
                    f"{run.path / CONFIG_FILE}: inconsistent ({key}: {run.config.get(key)!r}); allowed: a "
                    "config.json importjax wrote"
                )
        added = {"test_curve": run.config.get("test_curve", False)}  # absent: made before it existed
        if not isinstance(added["test_curve"], bool):
            raise RunDirectoryError(
                f"{run.path / CONFIG_FILE}: inconsistent (test_curve: {added['test_curve']!r}); allowed: a "
                "config.json importjax wrote"
            )
        return cls(**{key: run.config[key] for key in CONFIG_CHECKS}, **added)

    def config(self) -> dict:
        """Its config.json: what was given, where it runs, and its settings' directories in table order."""
        settings = [slug(s.name) for s in self.table.settings]
        return {"command": "reproduce", **dataclasses.asdict(self), SETTINGS_KEY: settings, **group_context()}


def reproduce(
    reproduction: Reproduction,
    out: Path,
    resume: bool,
    options: RunOptions = RunOptions(),
    run_setting: RunSetting = run_sweep,
) -> str:
    """Run every setting of the preset not finished yet in `out`, then write and return its table.md.

    Every setting's spec is validated (and its plan's memory checked) before anything runs; `options`
    apply to each setting's run, whose title is the setting's name.
    """
    preset, config = reproduction.table, reproduction.config()
    specs = {
        s.name: preset.spec(s, reproduction.budget, reproduction.seeds, reproduction.eval_episodes,
                            reproduction.eval_every, reproduction.grid, reproduction.test_curve)
        for s in preset.settings
    }  # fmt: skip
    out = check_resumable(out, config).path if resume else check_new(out)
    finished = {s.name for s in preset.settings if (Path(out) / slug(s.name) / SUMMARY_FILE).is_file()}
    sweeps = {name: Sweep.create(spec) for name, spec in specs.items() if name not in finished}
    with new_directory(out, resume, f"importjax resume {out}"):
        if not resume and primary():
            write_json(out / CONFIG_FILE, config)
        context = {k: v for k, v in config.items() if k not in (*group_context(), SETTINGS_KEY)}
        for setting in preset.settings:
            if setting.name not in sweeps:
                continue  # finished before an interruption
            directory = out / slug(setting.name)
            setting_config = sweep_config(specs[setting.name], **context, setting=setting.name)
            again = resume and directory.exists()
            check_resumable(directory, setting_config) if again else check_new(directory)
            setting_options = dataclasses.replace(options, title=setting.name, resume_hint=None)
            run_setting(sweeps[setting.name], directory, setting_config, again, setting_options)
            # Free this setting's compiled programs: XLA's CPU JIT keeps memory mappings per executable,
            # and a whole table's worth of them exhausts the process's map count.
            jax.clear_caches()
        return render_reproduction(RunDirectory(Path(out), config, "reproduction", None))


def render_reproduction(run: RunDirectory) -> str:
    """Write table.md of a reproduction directory (`reproduction_table`) and of its finished settings;
    returns the reproduction's."""
    table = reproduction_table(run)
    if primary():
        for setting in (s for s in run.settings() if s.finished):
            write_atomic(
                setting.path / "table.md", run_table(setting.summary(), setting.curves(), setting.setting)
            )
        write_atomic(run.path / "table.md", table)
    return table


def reproduction_table(run: RunDirectory) -> str:
    """A reproduction's table.md: its settings' summary.json files, beside the paper."""
    preset = Reproduction.of(run).table
    summaries, paper = {}, {}
    for setting in preset.settings:
        path = run.path / slug(setting.name) / SUMMARY_FILE
        if path.is_file():
            summaries[setting.name] = read_summary(path)
            paper[setting.name] = setting.paper
    return table_markdown(summaries, paper if any(paper.values()) else None, preset.title)
