"""The `importjax` command line: one parser (tyro) over the commands, one line per error, exit codes.

Exit codes (`importjax.errors`): 0 done; 1 an unexpected error (a traceback); 2 refused input (one line,
nothing changed); 3 the stall watchdog stopped a wedged run; 4 a process group lost a member; 5 a file
could not be written (a full disk: one line naming it; the files before it are kept); 130 interrupted;
143 SIGTERM.
"""

from __future__ import annotations

import functools
import io
import signal
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import tyro

from envs_jax.domains import DomainError
from importjax.cli import commands, confirm
from importjax.cli.flags import check_given_once, one_line
from importjax.errors import (
    INTERRUPTED_EXIT,
    PEER_LOST_EXIT,
    TERMINATED_EXIT,
    USAGE_EXIT,
    WRITE_FAILED_EXIT,
    WriteError,
)
from importjax.sweeps.backend import configure_cpu_runtime
from importjax.sweeps.distributed import PeerLostError, ProcessGroupError, leave

COMMANDS = {
    "sweep": commands.sweep,
    "reproduce": commands.reproduce,
    "resume": commands.resume,
    "confirm": confirm.confirm,
    "report": commands.report,
    "plot": commands.plot,
    "rollout": commands.rollout,
}


def enable_compilation_cache() -> None:
    """Compiled programs persist across invocations (a rerun or resume skips most compile time), in
    ~/.cache/importjax/xla unless jax's own cache is configured already (`JAX_COMPILATION_CACHE_DIR`,
    or a caller's `jax.config`), which is then left as it is."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return
    cache = Path.home() / ".cache" / "importjax" / "xla"
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def main(argv: list[str] | None = None) -> None:
    configure_cpu_runtime()
    enable_compilation_cache()
    # A scheduler's SIGTERM unwinds like an exception, so a run stopped before its first checkpoint is
    # removed and a later one says how to resume. SIGINT does the same as Ctrl-C (KeyboardInterrupt):
    # set here because Python keeps it ignored in a background job of a non-interactive shell (a batch
    # script's `importjax sweep ... &`), where `kill -INT` or `scancel --signal=INT` would do nothing.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(TERMINATED_EXIT))
    signal.signal(signal.SIGINT, signal.default_int_handler)
    stderr, parsing = sys.stderr, io.StringIO()

    def after_parsing(command: Callable) -> Callable:
        @functools.wraps(command)
        def run(*args: Any, **kwargs: Any) -> None:
            sys.stderr = stderr  # the arguments parsed: what follows writes to the real stderr
            command(*args, **kwargs)

        return run

    try:
        check_given_once(sys.argv[1:] if argv is None else argv)
        sys.stderr = parsing  # tyro's usage errors are boxed over many lines: keep them for one_line
        try:
            tyro.extras.subcommand_cli_from_dict(
                {name: after_parsing(command) for name, command in COMMANDS.items()},
                prog="importjax",
                args=argv,
            )
        except SystemExit as exit_info:
            if sys.stderr is parsing and exit_info.code not in (0, None) and parsing.getvalue().strip():
                print(one_line(parsing.getvalue()), file=stderr)
                raise SystemExit(USAGE_EXIT) from None
            raise
        finally:
            sys.stderr = stderr
    except (DomainError, ProcessGroupError) as error:
        print(f"importjax: error: {error}", file=sys.stderr)
        exit_with(USAGE_EXIT)
    except (PeerLostError, WriteError) as error:  # exit codes: this module's docstring
        print(f"importjax: error: {error}", file=sys.stderr)
        status = PEER_LOST_EXIT if isinstance(error, PeerLostError) else WRITE_FAILED_EXIT
        exit_with(status, at_once=getattr(error, "background", False))  # a failed save's threads print
    except KeyboardInterrupt:
        print("importjax: interrupted", file=sys.stderr)
        exit_with(INTERRUPTED_EXIT)
    except SystemExit as exit_info:
        if exit_info.code not in (0, None):
            exit_with(exit_info.code if isinstance(exit_info.code, int) else 1)
        raise
    except Exception:
        import jax

        if jax.distributed.is_initialized():  # a member of a group leaves at once (see `exit_with`)
            traceback.print_exc()
            leave(1)
        raise


def exit_with(status: int, at_once: bool = False) -> None:
    """Exit with `status`; a member of a process group, or `at_once`, leaves now (`distributed.leave`)."""
    import jax

    if at_once or jax.distributed.is_initialized():
        leave(status)
    raise SystemExit(status) from None


if __name__ == "__main__":
    main()
