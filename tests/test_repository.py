"""The repository is self-contained: no committed file names a path of the machine it was made on
or a document outside the checkout, and the committed sweep's stored paths resolve inside it."""
from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: an absolute path of a machine (POSIX home, scratch and mount folders; a Windows profile)
MACHINE_PATH = re.compile(r"(?<![\w.~-])/(?:work|root|home|tmp|Users|mnt|private/var)/|\b[A-Za-z]:\\+Users\\")
#: documents beside the checkout, which a clone does not have
OUTSIDE = re.compile(r"SPEC\.md|STYLE\.md|\.\./shared/|\bshared/(?:paper|SPEC|STYLE)")


def _committed_text_files() -> dict[str, str]:
    try:
        names = subprocess.run(["git", "ls-files", "-z"], capture_output=True, cwd=ROOT, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the committed files are unknown")  # an sdist or a wheel
    texts = {}
    for name in names.decode().split("\0"):
        path = ROOT / name
        if name and path.is_file():
            data = path.read_bytes()
            if b"\0" not in data[:8192]:  # text only
                texts[name] = data.decode("utf-8", errors="replace")
    return texts


FILES = _committed_text_files() if (ROOT / ".git").exists() else {}


def _hits(pattern: re.Pattern) -> list[str]:
    return [f"{name}:{text.count(chr(10), 0, m.start()) + 1}: {m[0]}"
            for name, text in FILES.items() for m in pattern.finditer(text) if name != "tests/test_repository.py"]


@pytest.mark.skipif(not FILES, reason="not a git checkout: the committed files are unknown")
def test_no_committed_file_holds_an_absolute_machine_path():
    assert len(FILES) > 100 and "docs/results/sweep_readme/manifest.json" in FILES
    assert not _hits(MACHINE_PATH)


@pytest.mark.skipif(not FILES, reason="not a git checkout: the committed files are unknown")
def test_no_committed_file_names_a_document_outside_the_checkout():
    assert not _hits(OUTSIDE)


def test_the_committed_sweeps_paths_resolve_inside_the_checkout():
    from cobot7_agents import runs

    sweep = ROOT / "docs" / "results" / "sweep_readme"
    manifest = json.loads((sweep / "manifest.json").read_text())
    assert runs.resolve_path(manifest["grid"], sweep) == ROOT / "agents" / "grids" / "readme.yaml"
    results = sorted(sweep.glob("cells/*/result.json"))
    assert len(results) == len(manifest["cells"]) == 15
    for path in results:
        config_file = json.loads(path.read_text())["config"]["config_file"]
        resolved = runs.resolve_path(config_file, sweep)
        assert resolved.parent == ROOT / "agents" / "configs" and resolved.is_file(), config_file


@pytest.mark.parametrize("name, grid", [("sweep_transfer", "transfer.yaml"), ("sweep_pixels", "pixels.yaml")])
def test_every_committed_sweeps_stored_paths_resolve_inside_the_checkout(name, grid):
    # the grid, each cell's config file and a grid's own `config` (params), in every JSON file
    from cobot7_agents import runs

    sweep = ROOT / "docs" / "results" / name
    manifest = json.loads((sweep / "manifest.json").read_text())
    assert runs.resolve_path(manifest["grid"], sweep) == ROOT / "agents" / "grids" / grid
    stored = []

    def walk(value):
        if isinstance(value, dict):
            for k, v in value.items():
                if k in ("config_file", "config", "grid") and isinstance(v, str):
                    stored.append(v)
                walk(v)
        elif isinstance(value, list):
            for v in value:
                walk(v)

    for path in sweep.rglob("*.json"):
        walk(json.loads(path.read_text()))
    assert stored
    for value in stored:
        resolved = runs.resolve_path(value, sweep)
        assert resolved.is_file() and ROOT / "agents" in resolved.parents, value
