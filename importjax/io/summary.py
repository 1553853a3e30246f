"""summary.json: per method, the paper's selection (its appendix C); the file's writer and checked reader.

Schema (`schema`: 1): `env` (the family's name and options), `total_env_steps`, `num_seeds`, and
`methods`, per method: `best_config` (the selected configuration's hyperparameters, or null when every
configuration diverged), `test_return_mean` and `test_return_std` (over seeds, population std, of the
test return at each seed's best validation evaluation), `val_return_best_mean` (the selection's score)
and `diverged_configs`; and, for a run that checkpoints, `checkpoint`: the checkpoint (its chunk
count) that holds the parameters and records it reports, the one `importjax.load(DIR).policy()` reads.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from importjax.errors import RunDirectoryError
from importjax.io.files import read_json, write_json

FILE = "summary.json"
CHECKPOINT_FIELD = "checkpoint"


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    write_json(path, summary)


def read_summary(path: Path) -> dict[str, Any]:
    """A summary.json, checked for the fields tables and plots read."""
    summary = read_json(path)
    methods = summary.get("methods")
    if not isinstance(methods, dict) or not all(isinstance(m, dict) for m in methods.values()):
        raise RunDirectoryError(f"{path}: no 'methods' table; allowed: a summary.json importjax wrote")
    number = (int, float, type(None))
    wanted = {"env": dict, "total_env_steps": int}
    if CHECKPOINT_FIELD in summary:  # a run that keeps no checkpoint records none
        wanted[CHECKPOINT_FIELD] = int
    entry_wanted = {
        "best_config": (dict, type(None)), "test_return_mean": number, "test_return_std": number,
        "val_return_best_mean": number, "diverged_configs": list,
    }  # fmt: skip
    fields = [(key, summary.get(key), kind) for key, kind in wanted.items()] + [
        (f"methods.{method}.{key}", entry.get(key), kind)
        for method, entry in methods.items()
        for key, kind in entry_wanted.items()
    ]
    for field, value, kind in fields:
        if not isinstance(value, kind) or isinstance(value, bool):
            raise RunDirectoryError(
                f"{path}: {field} is {json.dumps(value)[:40]}; allowed: a summary.json importjax wrote"
            )
    return summary
