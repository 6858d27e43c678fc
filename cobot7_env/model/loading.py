"""Reading a model file (docs/model.md#the-model-file): TOML as UTF-8, and its ``base``.

The one reader of model files: :meth:`Model.load <cobot7_env.model.params.Model.load>`,
:meth:`Spec.load <cobot7_env.model.spec.Spec.load>` and :mod:`.modeldoc` all read through
:func:`read`, so a file that builds on another reads the same everywhere (the URDF, the MuJoCo
model and the FMUs are generated from the Model, the CLI's ``--model`` loads one).

A top-level ``base = "other.toml"`` (a path relative to the file) makes the file build on another
model file: the base is read first (with its own base, if any), then this file's tables override
it per table and per key (nested tables such as ``[cases.line]`` the same way; the ``[[link]]``
tables one by one, so a derived file gives all 7 or none). A derived file cannot remove a key,
only change its value. Its ``version`` must be the base's; its ``name`` is its own (the base's if
it gives none). A base that is missing, is not a model file, or leads back to a file of the chain
is a ModelError naming the file and its ``base``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ..errors import ModelError
from .modelfile import _TOP_KEYS, DATA_FILE, _known, _short

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10: the backport
    import tomli as tomllib

#: What every model file gives itself or through its base.
_REQUIRED_TABLES = ("dh", "link")


def parse(path: Path) -> dict[str, Any]:
    """One file as TOML, without its base; a missing file is FileNotFoundError with its name."""
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ModelError(f"{path}: not UTF-8 TOML ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: not valid TOML ({exc})") from None


def read(path: str | Path | None = None) -> dict[str, Any]:
    """The model file at ``path`` (default: the package's ``data/cobot7.toml``) merged onto its
    base chain, without the ``base`` key; the layout and values are the Model's and Spec's to
    check."""
    return _chain(Path(path) if path is not None else DATA_FILE, ())


def _chain(path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    raw = parse(path)
    if "base" not in raw:
        return raw
    base = raw.pop("base")
    where = f"{path}: base = {_short(base)}"
    if not isinstance(base, str) or not base.strip():
        raise ModelError(f"{where}: expected the path of a model file, relative to this one")
    base_path = path.parent / base
    chain = (*seen, path.resolve())
    if base_path.resolve() in chain:
        loop = " -> ".join(str(p) for p in (*chain, base_path.resolve()))
        raise ModelError(f"{where}: a cycle of bases ({loop}): expected a chain that ends in a file without a base")
    if not base_path.is_file():
        raise ModelError(f"{where}: no such model file ({base_path})")
    try:
        below = _chain(base_path, chain)
        if not isinstance(below, dict):  # pragma: no cover - TOML's top level is a table
            raise ModelError("not a table")
        _known(below, _TOP_KEYS, "")
        missing = [t for t in _REQUIRED_TABLES if t not in below]
        if missing:
            raise ModelError(f"missing table [{missing[0]}]")
    except ModelError as exc:
        raise ModelError(f"{where}: {base_path} is not a model file ({exc})") from None
    version, base_version = raw.get("version", 1), below.get("version", 1)
    if version != base_version or type(version) is not type(base_version):
        raise ModelError(
            f"{path}: version = {_short(version)}: expected its base's version {_short(base_version)} ({base})"
        )
    try:
        return _merge(below, raw, "")
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from None


def _merge(below: dict[str, Any], over: dict[str, Any], where: str) -> dict[str, Any]:
    """``below`` with ``over``'s entries: tables merged key by key, [[link]] item by item."""
    out = dict(below)
    for key, value in over.items():
        old = below.get(key)
        if isinstance(old, dict) and isinstance(value, dict):
            out[key] = _merge(old, value, f"{where}{key}.")
        elif key == "link" and not where and isinstance(old, list) and isinstance(value, list):
            if len(value) != len(old) or not all(isinstance(x, dict) for x in (*old, *value)):
                raise ModelError(
                    f"link: a file with a base overrides its [[link]] tables one by one: expected "
                    f"{len(old)} [[link]] tables, got {len(value)}"
                )
            out[key] = [_merge(a, b, f"link[{i + 1}].") for i, (a, b) in enumerate(zip(old, value))]
        else:
            out[key] = value
    return out
