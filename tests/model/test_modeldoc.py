"""docs/model.md against the model file: its generated tables are the file's (drift test), they
cover every table and key with a unit, and every section of it that the repository cites
exists."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from cobot7_env.model import DATA_FILE, ModelError, modeldoc, tomllib

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
RAW = tomllib.loads(DATA_FILE.read_text(encoding="utf-8"))


def test_the_committed_tables_are_the_model_files():
    assert modeldoc.update(DOC) == DOC, "docs/model.md differs: python -m cobot7_env.model.modeldoc --write"


def test_the_check_command_says_so():
    proc = subprocess.run([sys.executable, "-m", "cobot7_env.model.modeldoc", "--check"], capture_output=True,
                          text=True, cwd=ROOT)
    assert proc.returncode == 0 and "up to date" in proc.stdout


def test_every_table_is_in_one_block_and_every_key_in_a_row():
    tables = {"file"} | {k for k, v in RAW.items() if isinstance(v, (dict, list)) and k != "version"}
    assert sorted(modeldoc.blocks(DOC)) == sorted(tables)
    leaves = [(k, v) for k, v in RAW.items() if not isinstance(v, (dict, list))]
    for name, table in RAW.items():
        if isinstance(table, dict):
            subs = table.values() if name == "cases" else [table]
            leaves += [(k, v) for sub in subs for k, v in sub.items()]
    for key, value in leaves:
        assert re.search(rf"^\| `{key}` \| {re.escape(modeldoc._value(value))} \| [^|]+ \|", DOC, re.M), key
    for i, link in enumerate(RAW["link"]):
        assert f"| {i + 1} | {modeldoc._value(link['mass'])} | {modeldoc._value(link['com'])} |" in DOC


def test_the_units_are_the_model_files_checks():
    units = modeldoc.units()
    assert units["dh.d"] == "m" and units["dh.alpha_deg"] == "deg" and units["link.inertia"] == "kg m^2"
    assert units["damping.b"] == "N m s/rad" and units["control.kp"] == "1/s^2"


def test_a_key_without_a_unit_is_refused_by_name(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(DATA_FILE.read_text(encoding="utf-8").replace("dt = 0.001", "dt = 0.001\nsubsteps = 4"))
    with pytest.raises(ModelError, match=r"'control\.substeps' has no unit"):
        modeldoc.render(["control"], path)
    with pytest.raises(ModelError, match="names table 'friction', which the model file lacks"):
        modeldoc.render(["friction"], path)


def _cited_sections() -> dict[str, set[str]]:
    files = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT, check=True).stdout.split()
    found: dict[str, set[str]] = {}
    for name in files:
        path = ROOT / name
        if path.suffix in (".py", ".md", ".toml", ".c", ".h", ".yaml", ".txt") and path.is_file():
            for anchor in re.findall(r"docs/model\.md#([\w-]+)", path.read_text(encoding="utf-8", errors="replace")):
                found.setdefault(anchor, set()).add(name)
    return found


def test_every_cited_section_exists():
    sections = {h.strip().lower().replace(" ", "-") for h in re.findall(r"^## (.+)$", DOC, re.M)}
    cited = _cited_sections()
    assert {"robot", "equations", "gains", "cases", "checks"} <= sections
    assert set(cited) <= sections, {a: sorted(f) for a, f in cited.items() if a not in sections}
    assert len(cited) >= 4  # the code does cite it
