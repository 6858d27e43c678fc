#!/usr/bin/env python3
"""Set up and run cobot7 with nothing but Python >= 3.10 and pip.

    python3 dev.py demo         # venv + install, then `cobot7 reproduce` (the paper, into results/)
    python3 dev.py test         # venv + install (with dev extras), then the whole test suite, in
                                # parallel: one pytest-xdist worker per core, the slow tests first
    python3 dev.py test --fast  # the fast lane: every module's unit tests, no training, wheel, Ray
                                # or signal tests (pytest -m "not slow")
    python3 dev.py docs         # venv + install (the docs extra comes with dev), then the site:
                                # sphinx-build -W into build/docs/ (not committed)
    python3 dev.py docs --test  # the site, then its browser tests (pytest -m docs, headless Chromium)

Arguments after `test` (and `--fast`) go to pytest, after these: `-n 1` runs on one worker,
`-n 0` serially in one process, `-m EXPR` replaces the fast lane's marker expression.

The virtual environment is `.venv/` (override with COBOT7_VENV). Installs use the pinned versions
in constraints.txt; torch's CPU build is installed first, so that stable-baselines3 does not pull
a multi-GB CUDA build.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("COBOT7_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
TORCH = "torch==2.13.0"
DOCS_OUT = ROOT / "build" / "docs"


def run(*cmd: str | os.PathLike) -> None:
    print("+", " ".join(map(str, cmd)), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=ROOT)


def stamp() -> str:
    h = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt", "setup.py"):
        h.update((ROOT / name).read_bytes())
    for src in sorted((ROOT / "cobot7_env" / "csrc").glob("*.[ch]")):
        h.update(src.read_bytes())
    return h.hexdigest()


def setup() -> None:
    marker = VENV / ".cobot7-installed"
    if marker.exists() and marker.read_text() == stamp():
        return
    if not PY.exists():
        run(sys.executable, "-m", "venv", VENV)
    run(PY, "-m", "pip", "install", "--upgrade", "pip", "setuptools", "wheel")
    run(PY, "-m", "pip", "install", TORCH)
    run(PY, "-m", "pip", "install", "-c", "constraints.txt", "-e", ".[rl,dev,zoo]")
    marker.write_text(stamp())


def cores() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def pytest_args(argv: list[str]) -> list[str]:
    """pytest's arguments for `dev.py test [--fast] [ARGS]`. --dist loadgroup keeps each group of
    tests that shares a costly fixture on one worker (tests/conftest.py groups them), and
    --no-loadscope-reorder keeps conftest's order, the slowest groups first, so that no worker
    is left with a long one at the end."""
    fast = "--fast" in argv
    args = ["-q", "-n", str(cores()), "--dist", "loadgroup", "--no-loadscope-reorder"]
    return args + (["-m", "not slow"] if fast else []) + [a for a in argv if a != "--fast"]


def sphinx_args(argv: list[str]) -> list[str]:
    """sphinx-build's arguments for `dev.py docs [--test] [ARGS]`: HTML into build/docs/, every
    warning an error (all of them reported, not only the first); ARGS go to sphinx-build."""
    return ["-W", "--keep-going", "-q", "-b", "html", "docs", str(DOCS_OUT)] + [a for a in argv if a != "--test"]


def docs(argv: list[str]) -> None:
    start = time.monotonic()
    run(PY, "-m", "sphinx", *sphinx_args(argv))
    # issue 27's budget for the build is 2 minutes on the project's 2-core VM
    print(f"the site: {DOCS_OUT / 'index.html'} ({time.monotonic() - start:.0f} s)", flush=True)
    if "--test" in argv:  # the browser tests read the site this build wrote
        os.environ["COBOT7_DOCS_SITE"] = str(DOCS_OUT)
        run(PY, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "docs", "tests/test_docs_site.py")


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("demo", "test", "setup", "docs"):
        print(__doc__)
        return 2
    setup()
    if argv[0] == "demo":
        run(BIN / "cobot7", "reproduce", "--out", "results", *argv[1:])
    elif argv[0] == "test":
        run(PY, "-m", "pytest", *pytest_args(argv[1:]))
    elif argv[0] == "docs":
        docs(argv[1:])
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except subprocess.CalledProcessError as exc:
        sys.exit(exc.returncode)
