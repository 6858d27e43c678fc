"""The linters as tests: ``ruff check``, ``ruff format --check`` and ``mypy`` report nothing on
``cobot7_env/`` and ``agents/`` (configured in pyproject.toml), and every ``# noqa`` /
``# type: ignore`` there names its code and says why. Each tool is in the dev extra; without it the test skips, saying so.

mypy keeps its cache in ``.mypy_cache/`` (git-ignored): about 30 s of CPU the first time, a few
seconds after.
"""
from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cobot7_env", "agents")


def _run(tool: str, *args: str, timeout: float = 600) -> None:
    """``python -m <tool> <args>`` in the checkout; the test fails with the tool's output."""
    if importlib.util.find_spec(tool) is None:
        pytest.skip(f"{tool} is not installed (pip install -e '.[dev]')")
    proc = subprocess.run([sys.executable, "-m", tool, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{tool} {' '.join(args)} found:\n{proc.stdout}{proc.stderr}"


def test_ruff_check_reports_nothing():
    _run("ruff", "check", "--no-cache", *PACKAGES)


def test_ruff_format_would_change_nothing():
    _run("ruff", "format", "--check", "--no-cache", *PACKAGES)


def test_mypy_reports_nothing():
    _run("mypy", "--cache-dir", str(ROOT / ".mypy_cache"), *PACKAGES)


#: A suppression comment: ``# noqa: CODE[, CODE]`` or ``# type: ignore[code]``, and what follows it.
_NOQA = re.compile(r"#\s*noqa(?P<codes>:\s*[A-Z]+[0-9]+(?:[,\s]+[A-Z]+[0-9]+)*)?(?P<why>.*)$")
_IGNORE = re.compile(r"#\s*type:\s*ignore(?P<codes>\[[a-z-]+(?:,\s*[a-z-]+)*\])?(?P<why>.*)$")


def suppressions_without_reason(text: str) -> list[str]:
    """The lines of ``text`` whose noqa or type: ignore has no code or no reason after it."""
    bad = []
    for n, line in enumerate(text.splitlines(), 1):
        for pattern, reason in ((_NOQA, r"\s*[(\-#]?\s*\w"), (_IGNORE, r"\s*#\s*\w")):
            m = pattern.search(line)
            if m and not (m["codes"] and re.match(reason, m["why"])):
                bad.append(f"{n}: {line.strip()}")
    return bad


def test_the_suppression_check_tells_a_reason_from_none():
    assert suppressions_without_reason("import x  # noqa: F401  (registers the IDs)") == []
    assert suppressions_without_reason("x = f()  # type: ignore[misc]  # how the copy rebuilds") == []
    assert suppressions_without_reason("import x  # noqa: F401") == ["1: import x  # noqa: F401"]
    assert suppressions_without_reason("import x  # noqa") == ["1: import x  # noqa"]
    assert suppressions_without_reason("x = f()  # type: ignore") == ["1: x = f()  # type: ignore"]
    assert suppressions_without_reason("x = f()  # type: ignore[misc]") == ["1: x = f()  # type: ignore[misc]"]


def test_every_suppression_names_its_code_and_says_why():
    bad = [f"{path.relative_to(ROOT)}:{line}"
           for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))
           for line in suppressions_without_reason(path.read_text(encoding="utf-8"))]
    assert not bad, "a noqa / type: ignore without its code or its reason:\n" + "\n".join(bad)
