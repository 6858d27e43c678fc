"""Atomic file writes: write beside the target, then rename over it (atomic on POSIX), so that a
reader never sees half a file and an interrupted write leaves the old file (or none) in place.

The file gets the mode ``open(path, "w")`` would give it (0o666 less the umask, e.g. 0644 under
umask 022, 0600 under 077): the temporary file is created with ``os.open(..., 0o666)`` and the
kernel applies the umask (and a default ACL) itself, so nothing reads or changes the
process-global umask.

A write replaces only what it owns (issue 23, item 1): a symlink (or a chain of them) is followed
and the file it ends at is written, atomically in that file's folder, so the link stays a link; a
directory, FIFO, socket or device node is refused (:func:`write_target`) before anything is
written, never renamed over. An OSError of the write itself (a full disk, a read-only file system,
no permission) becomes an :class:`~cobot7_env.errors.UnwritablePathError` naming the path and the
OS's reason, and the temporary file is removed.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path

from .errors import Cobot7Error, not_a_regular_file, unwritable_path

_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)

#: What a path holds that a write must not replace, by its ``st_mode`` test.
_NOT_FILES = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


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


def write_target(path: str | os.PathLike, arg: str | None = None) -> Path:
    """The file a write to ``path`` (given as option ``arg``, if any) replaces: ``path`` itself or,
    for a symlink, the file its chain of links ends at (which may not exist yet: a dangling link's
    target is created). Raises an UnwritablePathError naming ``path`` where that is a directory, a
    FIFO, a socket or a device, or cannot be looked at (a symlink loop, a file as a parent folder)."""
    path = Path(path)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target
    except OSError as exc:  # ELOOP, ENOTDIR, EACCES on a parent
        raise unwritable_path(path, exc, arg) from exc
    for test, kind in _NOT_FILES:
        if test(mode):
            raise not_a_regular_file(path, kind, arg, target if target != path else None)
    return target


def check_out_file(path: str | os.PathLike, arg: str | None = None) -> Path:
    """Check, before any work, that the file ``path`` (option ``arg``) can be written: it is a
    regular file, a link to one or absent (:func:`write_target`), and its folder can be made and
    takes a new file. Returns ``path``; an UnwritablePathError naming ``path`` if not."""
    target = write_target(path, arg)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        os.unlink(_create_temp(target.parent, ".write-test.", ".tmp"))
    except OSError as exc:
        raise unwritable_path(path, exc, arg) from exc
    return Path(path)


def check_out_dir(path: str | os.PathLike, arg: str | None = None) -> Path:
    """Make the folder ``path`` (and its parents) and create and remove a file in it, so that an
    unwritable output folder (read-only, no permission, a file in the way) fails at once as one
    error naming ``arg``, not after the work. Returns ``path``."""
    path = ensure_dir(path, arg)
    try:
        os.unlink(_create_temp(path, ".write-test.", ".tmp"))
    except OSError as exc:
        raise unwritable_path(path, exc, arg) from exc
    return path


def ensure_dir(path: str | os.PathLike, arg: str | None = None) -> Path:
    """``path`` as a folder, made with its parents if missing; an UnwritablePathError naming it
    if that is not possible (read-only file system, no permission, a file in the way)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise unwritable_path(path, exc, arg) from exc
    return path


def _of_the_write(exc: OSError, tmp: Path) -> bool:
    """An OSError of writing the temporary file (or renaming it), not of something the block read:
    it names no file (``write``, ``close``: ENOSPC) or the temporary one."""
    if isinstance(exc, Cobot7Error) or exc.errno is None:
        return False
    return exc.filename is None or os.fspath(exc.filename) == os.fspath(tmp)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside the file ``path`` writes (:func:`write_target`); on success
    it replaces that file, on error it is removed.

    The temporary name keeps ``path``'s suffix, for writers that add one when it is missing (SB3's
    ``save`` appends ``.zip``, ``np.save`` ``.npy``). The file exists (empty) when the block
    starts, with the umask's mode; a writer that opens it for writing keeps that mode.
    """
    path = Path(path)
    target = write_target(path)
    ensure_dir(target.parent)
    try:
        tmp = _create_temp(target.parent, f".{target.name}.", f".tmp{target.suffix}")
    except OSError as exc:  # read-only, no permission: name the user's path, not the temporary one
        raise unwritable_path(path, exc) from exc
    try:
        try:
            yield tmp
            write_target(path)  # again: a FIFO made while the block ran is not replaced either
            os.replace(tmp, target)
        except OSError as exc:
            if _of_the_write(exc, tmp):
                raise unwritable_path(path, exc) from exc
            raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
    return Path(path)
