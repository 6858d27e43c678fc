"""Silencing the C-level output of an engine, safely from any number of threads at once.

A file descriptor is the process's, not a thread's: two threads that each save fd 1, point it at
``/dev/null`` and put "their" saved copy back interleave into leaving it on ``/dev/null`` (the
second saves the first's ``/dev/null``). :func:`quiet_fds` is the one helper that swaps the
standard descriptors: one process-wide lock, and a count per descriptor of the callers inside.
The first caller in saves the descriptor (``os.dup``) and points it at ``/dev/null``; the last one
out puts the saved one back (``os.dup2``: the same open file, offset and flags) and closes the
copies. While any caller is inside, every thread's C-level writes to that descriptor are dropped
(the price of silencing a descriptor, which is the process's); Python's ``sys.stdout`` is flushed
first, so nothing written before is lost.

The working directory is the process's too: FMPy's ``FMU2Slave`` changes into the FMU's binaries
folder to load its library and back into the folder it read before, so two in threads can leave
the process in a removed temporary folder. :func:`same_cwd` runs such a call under a process-wide
lock and puts the working directory back after it.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator

_LOCK = threading.Lock()
#: fd -> [callers inside, the saved original, the /dev/null descriptor put in its place]
_SILENCED: dict[int, list[int]] = {}
_STREAMS = {1: "stdout", 2: "stderr"}
_CWD_LOCK = threading.RLock()


def _flush(fd: int) -> None:
    stream = getattr(sys, _STREAMS.get(fd, ""), None)
    if stream is not None:
        with contextlib.suppress(Exception):  # a closed or replaced stream: nothing to flush
            stream.flush()


def _enter(fd: int) -> bool:
    """Count one caller in on ``fd`` (silencing it if first); False if ``fd`` is not open."""
    with _LOCK:
        entry = _SILENCED.get(fd)
        if entry is not None:
            entry[0] += 1
            return True
        _flush(fd)
        try:
            saved = os.dup(fd)
        except OSError:  # no such descriptor (embedded interpreters, a closed stdout): leave it
            return False
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
        except OSError:  # no /dev/null to open (a jail): leave the descriptor as it is
            os.close(saved)
            return False
        _SILENCED[fd] = [1, saved, devnull]
        return True


def _leave(fd: int) -> None:
    with _LOCK:
        entry = _SILENCED[fd]
        entry[0] -= 1
        if entry[0]:
            return
        del _SILENCED[fd]
        _, saved, devnull = entry
        try:
            os.dup2(saved, fd)
        finally:
            os.close(saved)
            os.close(devnull)


@contextlib.contextmanager
def quiet_fds(*fds: int) -> Iterator[None]:
    """Within the block, the descriptors ``fds`` (default: 1, stdout) write to ``/dev/null``;
    after it, each is the open file it was, whichever threads were inside at the same time."""
    entered: list[int] = []
    try:
        for fd in fds or (1,):
            if _enter(fd):
                entered.append(fd)
        yield
    finally:
        for fd in reversed(entered):
            _leave(fd)


@contextlib.contextmanager
def same_cwd() -> Iterator[None]:
    """One caller at a time in the block (a process-wide lock); the working directory is put back
    after it (a library that changes it, like FMPy's loader, cannot leave it elsewhere)."""
    with _CWD_LOCK:
        saved = os.getcwd()
        try:
            yield
        finally:
            os.chdir(saved)


def silenced() -> dict[int, int]:
    """``{fd: callers inside}`` of the descriptors silenced now (empty when none is)."""
    with _LOCK:
        return {fd: entry[0] for fd, entry in _SILENCED.items()}
