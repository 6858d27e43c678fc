"""docs/troubleshooting.md has one entry for every kind of error the CLI prints as one line
(cobot7_env.cli.app.is_user_error): each class of the package's hierarchy, an OSError that names
a file, each errno that is the machine's state (errors.ENVIRONMENT_ERRNOS) and a missing extra."""
from __future__ import annotations

import ast
import errno
import functools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "docs" / "troubleshooting.md").read_text(encoding="utf-8")
ENTRIES = re.findall(r"^### `(\w+)`$", TEXT, re.M)


@functools.cache
def error_classes() -> frozenset[str]:
    """Every public class of the Cobot7Error hierarchy defined in either package (an env's or an
    agent's own error counts too), read from the sources: a class whose base is one of them."""
    sources = [p for d in ("cobot7_env", "agents") for p in (ROOT / d).rglob("*.py")]
    trees = [ast.parse(p.read_text(encoding="utf-8")) for p in sources]
    classes = [node for tree in trees for node in ast.walk(tree) if isinstance(node, ast.ClassDef)]
    found = {"Cobot7Error"}
    while True:
        more = {c.name for c in classes
                if any((b.id if isinstance(b, ast.Name) else getattr(b, "attr", None)) in found for b in c.bases)}
        if more <= found:
            return frozenset(name for name in found if not name.startswith("_"))
        found |= more


def test_every_error_class_the_cli_prints_as_one_line_has_its_entry():
    from cobot7_env import errors
    from cobot7_env.cli.app import is_user_error
    from cobot7_env.envs import core

    classes = error_classes()
    assert {"ModelError", "MissingExtraError", "ResetNeeded", "UnwritablePathError"} <= classes
    for name in classes:
        assert name in ENTRIES, f"docs/troubleshooting.md has no entry ### `{name}`"
        cls = getattr(errors, name, None) or getattr(core, name, None)
        if cls is not None:  # the CLI's rule holds each: one line, not a traceback
            assert issubclass(cls, errors.Cobot7Error) and is_user_error(cls.__new__(cls)), name


@pytest.mark.parametrize("code", sorted(__import__("cobot7_env.errors").errors.ENVIRONMENT_ERRNOS))
def test_every_machine_state_errno_has_its_entry(code):
    from cobot7_env.cli.app import is_user_error

    assert is_user_error(OSError(code, "x"))  # one line, though no file is named
    assert errno.errorcode[code] in ENTRIES, f"docs/troubleshooting.md has no entry ### `{errno.errorcode[code]}`"


def test_an_oserror_on_a_file_has_its_entry():
    from cobot7_env.cli.app import is_user_error

    assert is_user_error(OSError(errno.EACCES, "Permission denied", "x")) and "OSError" in ENTRIES


def test_every_entry_is_a_kind_the_cli_knows():
    from cobot7_env.errors import ENVIRONMENT_ERRNOS

    known = error_classes() | {"OSError"} | {errno.errorcode[c] for c in ENVIRONMENT_ERRNOS}
    assert len(ENTRIES) == len(set(ENTRIES))
    assert set(ENTRIES) <= known, f"entries of no error the CLI prints: {sorted(set(ENTRIES) - known)}"
