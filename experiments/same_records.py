"""How many evaluation records two runs share (method, config, seed, env steps), and how many of those
have equal validation and test returns: `python experiments/same_records.py DIR_A DIR_B`.

A run directory's `curves.csv` is read, or its `partial/curves.csv` for an unfinished run (written by
`importjax report DIR`). Two runs of one command that differ only in budget train the same way up to
the smaller budget, so every shared record should be equal.
"""

import argparse
import csv
from pathlib import Path

KEY_FIELDS = ("method", "config", "seed", "env_steps")


def records(directory: Path) -> dict[tuple[str, ...], tuple[str, str]]:
    path = directory / "curves.csv"
    if not path.is_file():
        path = directory / "partial" / "curves.csv"
    with path.open() as rows:
        return {
            tuple(row[field] for field in KEY_FIELDS): (row["val_return"], row["test_return"])
            for row in csv.DictReader(rows)
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    args = parser.parse_args()
    first, second = records(args.first), records(args.second)
    shared = sorted(set(first) & set(second), key=lambda key: (*key[:3], int(key[3])))
    equal = sum(first[key] == second[key] for key in shared)
    last = max((int(key[3]) for key in shared), default=0)
    print(f"{len(shared)} shared records (up to {last:,} env steps), {equal} equal")


if __name__ == "__main__":
    main()
