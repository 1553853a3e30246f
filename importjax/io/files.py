"""Run files on disk: atomic writes, JSON objects, free space, and one-line errors that name the file."""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from importjax.errors import RunDirectoryError, WriteError

MB = 10**6


def reason(error: BaseException) -> str:
    """The error's type and the first sentence of its message."""
    text = str(error).splitlines()[0].split(". ")[0] if str(error) else ""
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def write_failure(path: Path, error: BaseException | None, needed: int | None = None) -> WriteError:
    """The one-line `WriteError` of a write to `path` that failed (`error`) or would not fit (`needed`
    bytes, more than are free)."""
    free = free_bytes(path)
    parts = (
        [os.strerror(error.errno) if isinstance(error, OSError) and error.errno else reason(error)]
        if error
        else []
    )
    if free is not None:
        parts.append(
            f"{free / MB:.1f} MB free" + (f", it needs about {needed / MB:.1f} MB" if needed else "")
        )
    return WriteError(f"{path}: not written ({'; '.join(parts)}); the files written before it are kept")


def free_bytes(path: Path) -> int | None:
    """Free bytes of the file system holding `path` (or its nearest existing parent)."""
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return None


def free_mb(path: Path) -> int:
    """`free_bytes` in MB, as an int32 (the most a group's gather carries; unknown counts as plenty)."""
    free = free_bytes(path)
    return 2**31 - 1 if free is None else min(free // MB, 2**31 - 1)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write to a temporary file beside `path`, then rename it over `path`: a failure (`WriteError`)
    leaves the previous file, if any, as it was."""
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise write_failure(path, error) from None
        raise


def write_json(path: Path, document: Any) -> None:
    write_atomic(path, json.dumps(document, indent=2, sort_keys=False) + "\n")


def read_json(path: Path) -> dict[str, Any]:
    """A run file's JSON object, or one line naming the file."""
    try:
        document = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RunDirectoryError(
            f"{path}: unreadable ({reason(error)}); allowed: a file importjax wrote"
        ) from None
    if not isinstance(document, dict):
        raise RunDirectoryError(f"{path}: holds a {type(document).__name__}; allowed: a JSON object")
    return document


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A compressed .npz of `arrays` whose bytes depend on the arrays only (np.savez stamps the time)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            entry = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            entry.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(entry, "w") as file:
                np.lib.format.write_array(file, array, allow_pickle=False)
    return buffer.getvalue()
