"""Atomic file writes: write beside the target, then rename over it (atomic on POSIX), so that a
reader never sees half a file and an interrupted write leaves the old file (or none) in place.

The file gets the mode ``open(path, "w")`` would give it (0o666 less the umask, e.g. 0644 under
umask 022, 0600 under 077): the temporary file is created with ``os.open(..., 0o666)`` and the
kernel applies the umask (and a default ACL) itself, so nothing reads or changes the
process-global umask.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from .errors import unwritable_path

_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)


def _create_temp(folder: Path, prefix: str, suffix: str) -> Path:
    """Create (exclusively) and return an empty file ``folder/<prefix><random><suffix>``, mode
    0o666 & ~umask (what tempfile.mkstemp does, but mkstemp forces 0600)."""
    for _ in range(100):
        tmp = folder / f"{prefix}{secrets.token_hex(4)}{suffix}"
        try:
            os.close(os.open(tmp, _FLAGS, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(f"no free temporary name {prefix}*{suffix} in {folder}")


def ensure_dir(path: str | os.PathLike) -> Path:
    """``path`` as a folder, made with its parents if missing; an UnwritablePathError naming it
    if that is not possible (read-only file system, no permission, a file in the way)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise unwritable_path(path, exc) from exc
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success it replaces ``path``, on error it is removed.

    The temporary name keeps ``path``'s suffix, for writers that add one when it is missing (SB3's
    ``save`` appends ``.zip``, ``np.save`` ``.npy``). The file exists (empty) when the block
    starts, with the umask's mode; a writer that opens it for writing keeps that mode.
    """
    path = Path(path)
    ensure_dir(path.parent)
    try:
        tmp = _create_temp(path.parent, f".{path.name}.", f".tmp{path.suffix}")
    except OSError as exc:  # read-only, no permission: name the user's path, not the temporary one
        raise unwritable_path(path, exc) from exc
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
    return Path(path)
