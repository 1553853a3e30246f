"""The `importjax` command's entry point: joins a `jax.distributed` group, when the command line or the
JAX_* variables ask for one, before anything starts JAX's backend (importing the env families does)."""

from __future__ import annotations

import os
import sys

from importjax.cli.group import group_from_argv
from importjax.sweeps.distributed import ProcessGroupError


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] in (["--version"], ["-V"]):
        from importjax import __version__

        print(f"importjax {__version__}")
        return
    try:
        group = group_from_argv(argv)
        if group is not None:
            group.join()
    except ProcessGroupError as error:
        print(f"importjax: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    from importjax.cli.main import main as command

    try:
        command(argv)
    except BrokenPipeError:  # the reader of stdout went away (`importjax reproduce --help | head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
