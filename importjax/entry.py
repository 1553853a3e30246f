"""The `importjax` command's entry point: joins a `jax.distributed` group, when the command line or the
JAX_* variables ask for one, before anything starts JAX's backend (importing the env families does)."""

from __future__ import annotations

import os
import sys

from importjax.distributed import ProcessGroup, ProcessGroupError


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        group = ProcessGroup.from_argv(argv)
        if group is not None:
            group.join()
    except ProcessGroupError as error:
        print(f"importjax: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    from importjax.cli import main as command

    try:
        command(argv)
    except BrokenPipeError:  # the reader of stdout went away (`importjax reproduce --help | head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
