"""CONTRIBUTING.md stays true: every file it names exists, every name it says a module defines is
defined there, and its list of layers is the one tests/test_layers.py enforces."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "CONTRIBUTING.md").read_text(encoding="utf-8")


def section(title: str) -> str:
    start = TEXT.index(f"## {title}\n")
    end = TEXT.find("\n## ", start + 1)
    return TEXT[start:end if end >= 0 else None]


def test_every_named_file_exists():
    paths = set(re.findall(r"`((?:cobot7_env|agents|tests|fmu|docs)/[\w/<>.]*)`", TEXT))
    assert len(paths) > 20, sorted(paths)  # the pattern still finds the lists
    missing = [p for p in sorted(paths) if not (ROOT / re.sub(r"[^/]*<name>[^/]*$", "", p)).exists()]
    assert not missing, f"CONTRIBUTING.md names files that do not exist: {missing}"


def test_the_layers_are_the_enforced_order():
    from tests.test_layers import LAYERS

    listed = re.findall(r"^\d+\. `cobot7_env/(\w+)/`", section("The layers"), flags=re.M)
    enforced = sorted((rank, name) for name, rank in LAYERS.items() if rank >= 1)
    assert listed == [name for _, name in enforced]
    numbers = [int(n) for n in re.findall(r"^(\d+)\. `cobot7_env/", section("The layers"), flags=re.M)]
    assert numbers == list(range(1, len(listed) + 1))


@pytest.mark.parametrize("title, module, names", [
    ("Adding a plant", "cobot7_env.plants.base",
     ["Plant", "PlantBase", "PlantInfo", "BUILTIN", "register_plant"]),
    ("Adding an FMU variable", "cobot7_env.export.fmu_variables",
     ["_state_rows", "_input_output_rows", "_parameter_rows", "variables_markdown"]),
    ("Adding an FMU variable", "cobot7_env.export.fmu_controller", ["_rows"]),
])
def test_the_names_a_section_cites_exist(title, module, names):
    import importlib

    text, mod = section(title), importlib.import_module(module)
    for name in names:
        assert f"`{name}" in text, f"{title!r} no longer names {name}"
        assert hasattr(mod, name), f"{module} has no {name}, which CONTRIBUTING.md cites"


def test_the_plant_entry_point_group_is_the_registry_s():
    from cobot7_env.plants.base import ENTRY_POINT_GROUP

    assert f'"{ENTRY_POINT_GROUP}"' in section("Adding a plant")


def test_the_fmu_model_file_has_the_function_it_cites():
    source = (ROOT / "fmu" / "Cobot7Dynamics" / "model.c").read_text(encoding="utf-8")
    assert "`variable()`" in section("Adding an FMU variable")
    assert re.search(r"^static double \*variable\(ModelData \*md, ValueReference vr\)", source, re.M)
