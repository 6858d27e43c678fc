"""OS errors injected at the OS boundary, in-process (issue 23, item 2): a full disk (ENOSPC), a
read-only file system (EROFS) or no permission (EACCES, which root would not get from chmod) under
one folder, for the CLI tests of every command that writes.

:func:`inject` patches ``os.open``, ``io.open`` (``open``, ``Path.open``, zipfile), ``os.mkdir``,
``os.replace``, ``os.rename`` and ``os.write``. A full disk lets files and folders be made and fails
every write into them after storing half its bytes (as a disk that fills during the write does);
the other two refuse making, opening for writing and renaming anything there, as the kernel does.
Reads and everything outside the folder are untouched.
"""

from __future__ import annotations

import builtins
import errno
import io
import os
from pathlib import Path

#: The faults, by name (test ids) -> errno.
FAULTS = {"ENOSPC": errno.ENOSPC, "EROFS": errno.EROFS, "EACCES": errno.EACCES}
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC


def reason(code: int) -> str:
    """The OS's words for ``code`` (``"No space left on device"``), as an error line shows them."""
    return os.strerror(code)


class _FullFile:
    """A file open for writing on a disk that is full: ``write`` stores half, then ENOSPC."""

    def __init__(self, fh):
        self._fh = fh

    def write(self, data):
        self._fh.write(data[: len(data) // 2])
        self._fh.flush()
        raise OSError(errno.ENOSPC, reason(errno.ENOSPC))

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()

    def __iter__(self):
        return iter(self._fh)


def inject(monkeypatch, folder: str | os.PathLike, code: int) -> None:
    """Make ``folder`` (and everything under it) behave as a full disk (``errno.ENOSPC``), a
    read-only file system (``errno.EROFS``) or a folder without write permission (``errno.EACCES``)."""
    root = os.path.abspath(folder)
    real_open, real_io_open, real_mkdir = os.open, io.open, os.mkdir
    real_replace, real_rename, real_write = os.replace, os.rename, os.write

    def inside(path) -> bool:
        if isinstance(path, int):
            return False
        p = os.path.abspath(os.fsdecode(os.fspath(path)))
        return p == root or p.startswith(root + os.sep)

    def fail(path):
        raise OSError(code, reason(code), os.fsdecode(os.fspath(path)))

    def os_open(path, flags, mode=0o777, *, dir_fd=None):
        if inside(path) and flags & _WRITE_FLAGS and code != errno.ENOSPC:
            fail(path)
        return real_open(path, flags, mode, dir_fd=dir_fd)

    def io_open(file, mode="r", *args, **kwargs):
        writes = any(c in mode for c in "wax+")
        if inside(file) and writes and code != errno.ENOSPC:
            fail(file)
        fh = real_io_open(file, mode, *args, **kwargs)
        return _FullFile(fh) if inside(file) and writes else fh

    def mkdir(path, mode=0o777, *, dir_fd=None):
        if inside(path) and code != errno.ENOSPC:
            if os.path.lexists(path):
                raise FileExistsError(errno.EEXIST, reason(errno.EEXIST), os.fsdecode(os.fspath(path)))
            fail(path)
        return real_mkdir(path, mode, dir_fd=dir_fd)

    def move(real):
        def moved(src, dst, *args, **kwargs):
            if code != errno.ENOSPC and (inside(src) or inside(dst)):
                fail(src)
            return real(src, dst, *args, **kwargs)

        return moved

    def write(fd, data):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            target = ""
        if target and inside(target) and code == errno.ENOSPC:
            real_write(fd, bytes(data[: len(data) // 2]))
            raise OSError(errno.ENOSPC, reason(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "open", os_open)
    monkeypatch.setattr(io, "open", io_open)
    monkeypatch.setattr(builtins, "open", io_open)
    monkeypatch.setattr(os, "mkdir", mkdir)
    monkeypatch.setattr(os, "replace", move(real_replace))
    monkeypatch.setattr(os, "rename", move(real_rename))
    monkeypatch.setattr(os, "write", write)


def leftovers(folder: str | os.PathLike, before: dict[str, bytes] | None = None) -> list[str]:
    """What under ``folder`` was not there with the same bytes in ``before`` (a :func:`snapshot`):
    a half-written file, a temporary one. Empty folders do not count (a probe may leave one)."""
    before = before or {}
    now = snapshot(folder)
    return sorted(name for name, data in now.items() if before.get(name) != data)


def snapshot(folder: str | os.PathLike) -> dict[str, bytes]:
    """Every regular file under ``folder`` (relative name -> bytes)."""
    folder = Path(folder)
    if not folder.is_dir():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file() and not p.is_symlink()}
