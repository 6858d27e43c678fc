#!/usr/bin/env python3
"""Set up and run cobot7 with nothing but Python >= 3.10 and pip.

    python3 dev.py demo    # venv + install, then `cobot7 reproduce` (the paper, into results/)
    python3 dev.py test    # venv + install (with dev extras), then the whole test suite

The virtual environment is `.venv/` (override with COBOT7_VENV). Installs use the pinned versions
in constraints.txt; torch's CPU build is installed first, so that stable-baselines3 does not pull
a multi-GB CUDA build.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("COBOT7_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
TORCH = "torch==2.13.0"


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


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("demo", "test", "setup"):
        print(__doc__)
        return 2
    setup()
    if argv[0] == "demo":
        run(BIN / "cobot7", "reproduce", "--out", "results", *argv[1:])
    elif argv[0] == "test":
        run(PY, "-m", "pytest", "-q", *argv[1:])
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except subprocess.CalledProcessError as exc:
        sys.exit(exc.returncode)
