"""The package's exceptions: one hierarchy that every layer raises from.

``Cobot7Error`` is the base. A bad value is also a ``ValueError`` and a wrong type also a
``TypeError``, so code that catches the builtins keeps working. The CLI prints an error of this
hierarchy (or an OSError on a user's path) as one line and exits 2; anything else is a bug.
"""
from __future__ import annotations

import errno
import os


class Cobot7Error(Exception):
    """Base of every exception cobot7 raises on purpose."""


class Cobot7ValueError(Cobot7Error, ValueError):
    """A bad value: the message names the argument or entry, the value and what was expected."""


class Cobot7TypeError(Cobot7Error, TypeError):
    """An argument of the wrong type: the message names it and the type expected."""


class ModelError(Cobot7ValueError):
    """The model file or a model parameter is invalid; the message names the entry."""


class SingularOrientationError(Cobot7ValueError):
    """The pitch angle theta is at +-pi/2, where Q(eta_2) of eq. (8) is not invertible."""


class TrajectoryError(Cobot7ValueError):
    """A trajectory that cannot be followed; the message names the time and the point."""


class IKError(Cobot7ValueError):
    """The inverse kinematics cannot reach the target; the message says how far off it is."""


class FmuBuildError(Cobot7Error, RuntimeError):
    """The FMU cannot be built; the message names the missing tool, file or failing command."""


class MissingExtraError(Cobot7Error, ImportError):
    """An optional dependency is not installed; the message names the pip command."""


class _PathMessage(Cobot7Error):
    """An OSError on a user's path whose ``str`` is its message alone (``"--out runs/x: ..."``),
    not ``"[Errno 17] ...: 'runs/x'"``; ``errno`` and ``filename`` are set as the OS would."""

    def __str__(self) -> str:
        return str(self.strerror)


class MissingPathError(_PathMessage, FileNotFoundError):
    """A path given by the user does not exist; the message names the option and what was expected."""


class OccupiedPathError(_PathMessage, FileExistsError):
    """A path given by the user is taken; the message names the option and what to do instead."""


def missing_path(arg: str, path: str | os.PathLike, what: str) -> MissingPathError:
    """The error (to raise) of a path given as ``arg`` that does not exist: ``"<arg> <path>: <what>"``."""
    return MissingPathError(errno.ENOENT, f"{arg} {path}: {what}", str(path))


def occupied_path(arg: str, path: str | os.PathLike, what: str) -> OccupiedPathError:
    """The error (to raise) of a path given as ``arg`` that is taken: ``"<arg> <path>: <what>"``."""
    return OccupiedPathError(errno.EEXIST, f"{arg} {path}: {what}", str(path))
