"""The package's exceptions: one hierarchy that every layer raises from.

``Cobot7Error`` is the base. A bad value is also a ``ValueError`` and a wrong type also a
``TypeError``, so code that catches the builtins keeps working. The CLI prints an error of this
hierarchy (or an OSError on a user's path) as one line and exits 2; anything else is a bug. A
missing optional dependency is a ``MissingExtraError`` naming the pip command of its extra
(:func:`require`, :func:`missing_extra`).
"""

from __future__ import annotations

import errno
import os

__all__ = [
    "Cobot7Error",
    "Cobot7ValueError",
    "Cobot7TypeError",
    "ModelError",
    "SingularOrientationError",
    "PhysicsOverflowError",
    "TrajectoryError",
    "IKError",
    "FmuBuildError",
    "PlantError",
    "PlantClosedError",
    "PlantNotResetError",
    "EngineConnectionError",
    "SamplingError",
    "MissingExtraError",
    "PluginError",
    "MissingPathError",
    "OccupiedPathError",
    "UnwritablePathError",
    "short_repr",
    "order_of",
    "one_of_error",
    "require_one_of",
    "ENVIRONMENT_ERRNOS",
    "unwritable_path",
    "not_a_regular_file",
    "missing_path",
    "occupied_path",
    "OPTIONAL_MODULES",
    "pip_install_extra",
    "missing_extra",
    "require",
    "as_missing_extra",
]


class Cobot7Error(Exception):
    """Base of every exception cobot7 raises on purpose."""


class Cobot7ValueError(Cobot7Error, ValueError):
    """A bad value: the message names the argument or entry, the value and what was expected."""


class Cobot7TypeError(Cobot7Error, TypeError):
    """An argument of the wrong type: the message names it and the type expected."""


class ModelError(Cobot7ValueError):
    """The model file or a model parameter is invalid; the message names the entry."""

    _violation: object  # set on a range violation (model/params.py), for the file's names


class SingularOrientationError(Cobot7ValueError):
    """The pitch angle theta is at +-pi/2, where Q(eta_2) of eq. (8) is not invertible."""


class PhysicsOverflowError(Cobot7ValueError, OverflowError):
    """Finite inputs whose physics overflows float64 (e.g. qd = 1e300 in the dynamics): the
    result would be inf or NaN. The message names the input(s) to blame, their value and, for
    an integrator, the stage that overflowed. Also an ``OverflowError`` (an ``ArithmeticError``)."""


class TrajectoryError(Cobot7ValueError):
    """A trajectory that cannot be followed; the message names the time and the point."""


class IKError(Cobot7ValueError):
    """The inverse kinematics cannot reach the target; the message says how far off it is."""


class FmuBuildError(Cobot7Error, RuntimeError):
    """The FMU cannot be built; the message names the missing tool, file or failing command."""


class PlantError(Cobot7Error, RuntimeError):
    """A plant cannot do what was asked in the state it is in (also a ``RuntimeError``)."""


class PlantClosedError(PlantError):
    """A plant used after ``close()``: the message names the plant."""


class PlantNotResetError(PlantError):
    """A plant stepped or read before its first ``reset(q0)``: the message names the plant."""


class EngineConnectionError(PlantError):
    """The plant's physics engine refused to start (e.g. a second PyBullet GUI in one process)."""


class SamplingError(Cobot7Error, RuntimeError):
    """A task found no valid random path or goal in its region within its number of draws."""


class MissingExtraError(Cobot7Error, ImportError):
    """An optional dependency is not installed; the message names the pip command."""


class PluginError(Cobot7Error, ImportError):
    """An installed package's entry point (a plant of the ``cobot7.plants`` group) that does not
    load: the one-line message names the entry point, its distribution and what went wrong."""


class _PathMessage(Cobot7Error):
    """An OSError on a user's path whose ``str`` is its message alone (``"--out runs/x: ..."``),
    not ``"[Errno 17] ...: 'runs/x'"``; ``errno`` and ``filename`` are set as the OS would."""

    strerror: str | None  # OSError's, which each subclass also is

    def __str__(self) -> str:
        return str(self.strerror)


class MissingPathError(_PathMessage, FileNotFoundError):
    """A path given by the user does not exist; the message names the option and what was expected."""


class OccupiedPathError(_PathMessage, FileExistsError):
    """A path given by the user is taken; the message names the option and what to do instead."""


class UnwritablePathError(_PathMessage, PermissionError):
    """A path the user asked to write cannot be written (read-only, no permission, not a folder)."""


def short_repr(value, limit: int = 120) -> str:
    """``repr(value)``, cut at ``limit`` characters (``...``): a bad value as a message shows it."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def order_of(n: float) -> str:
    """A count or size as its power of ten, for a message that says what a value costs:
    ``order_of(1e9) == "10^9"``, ``order_of(3e8) == "~3x10^8"``, ``order_of(420) == "420"``."""
    import math

    if not math.isfinite(n) or abs(n) < 1000:
        return f"{n:g}"
    exp = math.floor(math.log10(abs(n)))
    lead = n / 10**exp
    return f"10^{exp}" if abs(lead - 1) < 1e-9 else f"~{lead:.2g}x10^{exp}"


def one_of_error(
    name: str,
    value,
    choices,
    *,
    joined: bool = False,
    wording: str = ": expected",
    error: type[Cobot7Error] = Cobot7ValueError,
) -> Cobot7Error:
    """The error (to raise) of ``value`` given as ``name`` that is not one of ``choices``:
    ``"<name>: expected one of <choices>, got <value!r>"``, the choices shown as the container
    given (a tuple: ``('a', 'b')``) or, ``joined``, as ``a, b``. ``wording`` is what stands between
    the name and "one of": ``" must be"`` or ``": must be"`` in the messages that always said so."""
    shown = ", ".join(str(c) for c in choices) if joined else choices
    return error(f"{name}{wording} one of {shown}, got {value!r}")


def require_one_of(name: str, value, choices, **how):
    """``value`` if it is in ``choices``, else raise :func:`one_of_error`'s error (``how``: its
    keywords): the one check of an argument that must be one of a few names."""
    if value not in choices:
        raise one_of_error(name, value, choices, **how)
    return value


#: OS errors that are the machine's state, never a bug, even where the OS names no file (a full
#: disk on ``write``): one line in the CLI. Writes under cobot7_env.atomic name their file; a run's
#: own writers (SB3's monitor and progress files) are named by their run directory.
ENVIRONMENT_ERRNOS = frozenset(
    getattr(errno, name) for name in ("ENOSPC", "EDQUOT", "EROFS", "EFBIG") if hasattr(errno, name)
)


def unwritable_path(path: str | os.PathLike, exc: OSError, arg: str | None = None) -> UnwritablePathError:
    """The error (to raise) of writing ``path`` (given as option ``arg``, if any) that failed with
    ``exc``: ``"[<arg> ]<path>: cannot write there (<reason>)"``; ``errno`` is the OS's."""
    where = f"{arg} {path}" if arg else f"{path}"
    return UnwritablePathError(
        exc.errno or errno.EACCES, f"{where}: cannot write there ({exc.strerror or exc})", str(path)
    )


def not_a_regular_file(
    path: str | os.PathLike, kind: str, arg: str | None = None, target: str | os.PathLike | None = None
) -> UnwritablePathError:
    """The error (to raise) of a write to ``path`` (option ``arg``) that would replace ``kind``
    (``"a FIFO (named pipe)"``), or a symlink to it at ``target``: ``"[<arg> ]<path>: [links to
    <target>, ]a FIFO (named pipe), not a regular file (nothing written)"``."""
    where = f"{arg} {path}" if arg else f"{path}"
    link = f"links to {target}, " if target is not None else ""
    code = errno.EISDIR if kind == "a directory" else errno.EINVAL
    return UnwritablePathError(code, f"{where}: {link}{kind}, not a regular file (nothing written)", str(path))


def missing_path(arg: str, path: str | os.PathLike, what: str) -> MissingPathError:
    """The error (to raise) of a path given as ``arg`` that does not exist: ``"<arg> <path>: <what>"``."""
    return MissingPathError(errno.ENOENT, f"{arg} {path}: {what}", str(path))


def occupied_path(arg: str, path: str | os.PathLike, what: str) -> OccupiedPathError:
    """The error (to raise) of a path given as ``arg`` that is taken: ``"<arg> <path>: <what>"``."""
    return OccupiedPathError(errno.EEXIST, f"{arg} {path}: {what}", str(path))


# --- optional dependencies (the extras of pyproject.toml) ----------------------------------------

#: Import name of each optional module -> the extra of ``cobot7-env`` that installs it. The CLI
#: turns a ModuleNotFoundError of one of these (raised while a command runs) into
#: :func:`missing_extra`'s one line; tests/cli/test_app.py checks the table against pyproject.
OPTIONAL_MODULES = {
    "stable_baselines3": "rl",
    "sb3_contrib": "rl",
    "torch": "rl",
    "yaml": "rl",
    "tensorboard": "rl",
    "tqdm": "rl",
    "rich": "rl",
    "rl_zoo3": "zoo",
    "pinocchio": "bench",
    "panda_gym": "bench",
    "cffi": "bench",
    "ziglang": "cross",
    "mujoco": "mujoco",
    "ray": "ray",
    "onnx": "onnx",
    "onnxruntime": "onnx",
}


def pip_install_extra(extra: str) -> str:
    """The pip command that installs ``extra``: ``pip install 'cobot7-env[rl]'``."""
    return f"pip install 'cobot7-env[{extra}]'"


def missing_extra(module: str, extra: str | None = None) -> MissingExtraError:
    """The error (to raise) of an optional ``module`` that is not installed: ``"needs the rl extra
    (yaml is not installed): pip install 'cobot7-env[rl]'"``. ``extra`` defaults to the one
    :data:`OPTIONAL_MODULES` names for the module's top-level package."""
    top = module.split(".")[0]
    extra = extra or OPTIONAL_MODULES.get(top)
    if extra is None:
        return MissingExtraError(f"needs {top}, which is not installed: pip install {top}", name=top)
    return MissingExtraError(f"needs the {extra} extra ({top} is not installed): {pip_install_extra(extra)}", name=top)


def require(module: str, extra: str | None = None):
    """Import and return ``module``; if it (or a module it imports that :data:`OPTIONAL_MODULES`
    knows) is missing, raise :func:`missing_extra`'s MissingExtraError (the CLI prints it as one
    line, exit 2). A missing module that no extra installs propagates as it is (a broken install).

    >>> yaml = require("yaml", "rl")        # doctest: +SKIP
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        missing = (exc.name or module).split(".")[0]
        if missing == module.split(".")[0]:
            raise missing_extra(module, extra) from exc
        if missing in OPTIONAL_MODULES:
            raise missing_extra(missing) from exc
        raise


def as_missing_extra(exc: BaseException) -> MissingExtraError | None:
    """The MissingExtraError a ModuleNotFoundError of a known optional module stands for (else
    None): how the CLI maps a bare ``import yaml`` failing deep in a command to one line."""
    if isinstance(exc, MissingExtraError) or not isinstance(exc, ModuleNotFoundError):
        return None
    top = (exc.name or "").split(".")[0]
    return missing_extra(top) if top in OPTIONAL_MODULES else None
