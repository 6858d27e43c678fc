"""Who may write a run directory: the run's OS lock (one training process at a time, released
however the process ends), the removal of a killed run's temporary files, and the check that an
``--out`` is writable before any work starts."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

from cobot7_env.errors import Cobot7Error, occupied_path, unwritable_path

from . import integrity
from .integrity import Scan
from .runs import CHECKPOINT_PREFIX, CHECKPOINTS, MONITOR_DIR

# The OS lock: flock where there is fcntl (POSIX), else msvcrt's byte-range lock (Windows). Both
# bind the lock to the open file, so the OS drops it when the process ends, however it ends.
try:
    import fcntl
except ImportError:
    fcntl = None  # type: ignore[assignment]  # not POSIX
try:
    import msvcrt
except ImportError:
    msvcrt = None  # type: ignore[assignment]  # not Windows

if TYPE_CHECKING:
    from typing_extensions import Self  # typing.Self from Python 3.11

LOCK = ".lock"
#: The byte msvcrt locks: past the pid the holder writes, because a Windows lock is mandatory (a
#: locked byte cannot be read), and a second process must read the pid to name the holder.
MSVCRT_LOCKED_BYTE = 1 << 20


def _try_lock(fd: int) -> bool:
    """Take the exclusive lock on the open file ``fd`` without waiting; False if it is held."""
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True
    if msvcrt is not None:
        position = os.lseek(fd, 0, os.SEEK_CUR)
        os.lseek(fd, MSVCRT_LOCKED_BYTE, os.SEEK_SET)
        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:  # held: EACCES or EDEADLOCK
            return False
        finally:
            os.lseek(fd, position, os.SEEK_SET)
        return True
    raise Cobot7Error("cannot lock a run directory: this platform has neither fcntl (POSIX) nor msvcrt (Windows)")


def _unlock(fd: int) -> None:
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
    elif msvcrt is not None:
        position = os.lseek(fd, 0, os.SEEK_CUR)
        os.lseek(fd, MSVCRT_LOCKED_BYTE, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)
        os.lseek(fd, position, os.SEEK_SET)


def check_writable(arg: str, path: str | os.PathLike) -> Path:
    """Make the directory ``path`` (and its parents) and write and remove a file in it, so that an
    unwritable ``--out`` fails at once as one error naming ``arg``, not after the work."""
    import tempfile

    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".write-test.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise unwritable_path(path, exc, arg) from exc
    return path


class RunLock:
    """An exclusive OS lock on ``<run_dir>/.lock`` (``fcntl.flock``; on Windows ``msvcrt.locking``),
    held while a process trains the run.

    The OS releases it when the process ends, however it ends (``kill -9`` included), so a stale
    lock cannot exist; the file itself stays (its presence means nothing). A second process on the
    same run directory gets an :class:`~cobot7_env.errors.OccupiedPathError` naming the holder's pid.
    """

    def __init__(self, run_dir: str | os.PathLike, arg: str = "--out"):
        self.path = Path(run_dir) / LOCK
        self.fh = open(self.path, "a+")  # noqa: SIM115  (held open: the open file is the lock, until release())
        try:
            locked = _try_lock(self.fh.fileno())
        except BaseException:
            self.fh.close()
            raise
        if not locked:
            self.fh.seek(0)
            holder = self.fh.read().strip() or "?"
            self.fh.close()
            raise occupied_path(
                arg,
                run_dir,
                f"is being trained by another process (pid {holder}); wait for it to end or stop it (Ctrl-C) first",
            )
        try:
            self.fh.seek(0)
            self.fh.truncate()
            self.fh.write(f"{os.getpid()}\n")
            self.fh.flush()
        except OSError as exc:  # a full disk: one line naming the file, and no half-written pid left
            self.release()
            self.path.unlink(missing_ok=True)
            raise unwritable_path(self.path, exc, arg) from exc

    def release(self) -> None:
        if not self.fh.closed:
            if fcntl is None:
                _unlock(self.fh.fileno())  # Windows asks for the unlock before the close
            self.fh.close()  # closing the descriptor releases the flock

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def is_locked(run_dir: str | os.PathLike) -> bool:
    """True if a process holds the run's lock now."""
    path = Path(run_dir) / LOCK
    if not path.exists():
        return False
    with open(path) as fh:
        if not _try_lock(fh.fileno()):
            return True
        _unlock(fh.fileno())
    return False


#: The temporary names this program writes: :func:`cobot7_env.atomic.atomic_path`'s
#: ``.<name>.<random>.tmp<name's suffix>`` and :func:`check_writable`'s probe.
_ATOMIC_TEMP = re.compile(r"\.(?P<name>.+)\.[0-9A-Za-z]{1,16}\.tmp(?P<suffix>(\.[^.]*)?)")
_PROBE_TEMP = re.compile(r"\.write-test\.[0-9a-z_]{1,16}\.tmp")


def is_temporary(p: Path) -> bool:
    """A file of an interrupted atomic write or writability check (the names above, where the
    temporary one's suffix is its target's), not a user's ``.notes.tmp.txt``."""
    m = _ATOMIC_TEMP.fullmatch(p.name)
    ours = bool(m and Path(m["name"]).suffix == m["suffix"]) or bool(_PROBE_TEMP.fullmatch(p.name))
    return ours and p.is_file() and not p.is_symlink()


def remove_stale_files(run_dir: str | os.PathLike, found: Scan | None = None) -> list[Path]:
    """What a killed process left (call with the run's lock held): temporary files of interrupted
    atomic writes, and the files of the checkpoints whose writing a kill cut short
    (:attr:`cobot7_agents.integrity.Scan.cut_short`; ``found``: the run's scan, made here if not
    given). Nothing else: a complete checkpoint stays, whatever latest.json says. Returns the
    removed paths."""
    run_dir = Path(run_dir)
    removed = []
    for folder in (run_dir, run_dir / CHECKPOINTS, run_dir / MONITOR_DIR):
        if folder.is_dir():
            removed += [p for p in folder.iterdir() if is_temporary(p)]
    for steps in (found or integrity.scan(run_dir)).cut_short:
        removed += [p for p in (run_dir / CHECKPOINTS).glob(f"{CHECKPOINT_PREFIX}{steps}.*") if p.is_file()]
    for p in removed:
        p.unlink(missing_ok=True)
    return removed
