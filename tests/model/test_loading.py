"""A model file that builds on another (``base``, cobot7_env/model/loading.py, docs/model.md#the-model-file):
the merge per table and per key, and the refusals of a missing base, one that is not a model
file, a cycle and a version that differs; every reader (Model, Spec, modeldoc) reads the merge."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from cobot7_env.model import DATA_FILE, Model, ModelError, loading, modeldoc
from cobot7_env.model.spec import SPEC, Spec


@pytest.fixture
def base(tmp_path):
    """A copy of the package's model file in tmp_path (bases are relative to the derived file)."""
    return shutil.copy(DATA_FILE, tmp_path / "base.toml")


def _derived(tmp_path, text: str, name: str = "derived.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_derived_file_overrides_per_table_and_per_key(tmp_path, base, model):
    path = _derived(
        tmp_path,
        'base = "base.toml"\nname = "light"\n[limits]\ntau_max = [1, 2, 3, 4, 5, 6, 7]\n'
        "[cases.line]\nduration_s = 4.0\n",
    )
    derived = Model.load(path)
    assert derived.name == "light"
    np.testing.assert_array_equal(derived.tau_max, [1, 2, 3, 4, 5, 6, 7])
    # the rest of [limits], and every other table, are the base's
    for field in ("q_min", "q_max", "qd_max", "qd_limit", "d", "mass", "inertia", "damping"):
        assert getattr(derived, field).tobytes() == getattr(model, field).tobytes(), field
    spec = Spec.load(path)
    assert spec.cases["line"].duration_s == 4.0 != SPEC.cases["line"].duration_s
    assert spec.cases["line"].A.tobytes() == SPEC.cases["line"].A.tobytes()  # the case's other keys
    assert spec.cases["circle"].duration_s == SPEC.cases["circle"].duration_s and spec.kp == SPEC.kp


def test_links_override_one_by_one(tmp_path, base, model):
    links = "".join(f"[[link]]\nmass = {i + 1.0}\n" for i in range(7))
    derived = Model.load(_derived(tmp_path, f'base = "base.toml"\n{links}'))
    np.testing.assert_array_equal(derived.mass, np.arange(1.0, 8.0))
    assert derived.com.tobytes() == model.com.tobytes() and derived.inertia.tobytes() == model.inertia.tobytes()
    paper = Model.load(_derived(tmp_path, f'base = "base.toml"\n{links}'), variant="paper")
    assert paper.inertia.tobytes() == Model.load(variant="paper").inertia.tobytes()  # inertia_paper kept
    path = _derived(tmp_path, 'base = "base.toml"\n[[link]]\nmass = 1.0\n')
    with pytest.raises(ModelError, match=rf"^{path}: link: .*one by one: expected 7 \[\[link\]\] tables, got 1"):
        Model.load(path)


def test_a_chain_of_bases_and_a_subfolder(tmp_path, base):
    sub = tmp_path / "sub"
    sub.mkdir()
    _derived(tmp_path, 'base = "base.toml"\n[payload]\nmass = 2.0\n', "middle.toml")
    top = _derived(sub, 'base = "../middle.toml"\n[payload]\noffset = [0.0, 0.0, 0.1]\n', "top.toml")
    m = Model.load(top)
    assert m.payload_mass == 2.0 and m.payload_offset.tolist() == [0.0, 0.0, 0.1]


def test_a_missing_base_names_the_file_and_the_key(tmp_path):
    path = _derived(tmp_path, 'base = "nowhere.toml"\n')
    with pytest.raises(ModelError, match=rf"^{path}: base = 'nowhere.toml': no such model file \(.*nowhere\.toml\)$"):
        Model.load(path)


@pytest.mark.parametrize(
    "text, why",
    [
        ('[project]\nname = "x"\n', r"unknown table 'project'"),
        ("[dh]\nd = [0.0]\n", r"missing table \[link\]"),
        ("x = [1,\n", r"not valid TOML"),
    ],
    ids=["pyproject", "no-links", "not-toml"],
)
def test_a_base_that_is_not_a_model_file_names_the_file_and_the_key(tmp_path, text, why):
    _derived(tmp_path, text, "other.toml")
    path = _derived(tmp_path, 'base = "other.toml"\n')
    with pytest.raises(ModelError, match=rf"^{path}: base = 'other.toml': .*other\.toml is not a model file \(.*{why}"):
        Model.load(path)


def test_a_cycle_of_bases_is_refused(tmp_path):
    a = _derived(tmp_path, 'base = "b.toml"\n', "a.toml")
    _derived(tmp_path, 'base = "a.toml"\n', "b.toml")
    with pytest.raises(ModelError, match=r"base = 'a\.toml': a cycle of bases \(.*a\.toml -> .*b\.toml -> .*a\.toml\)"):
        Model.load(a)
    itself = _derived(tmp_path, 'base = "itself.toml"\n', "itself.toml")
    with pytest.raises(ModelError, match=rf"^{itself}: base = 'itself.toml': a cycle of bases"):
        Model.load(itself)


@pytest.mark.parametrize(
    "line, match",
    [
        ("version = 2", r"version = 2: expected its base's version 1 \(base\.toml\)"),
        ("version = true", r"version = True: expected its base's version 1"),
    ],
)
def test_the_version_must_be_the_bases(tmp_path, base, line, match):
    path = _derived(tmp_path, f'base = "base.toml"\n{line}\n')
    with pytest.raises(ModelError, match=rf"^{path}: {match}"):
        Model.load(path)
    assert Model.load(_derived(tmp_path, 'base = "base.toml"\nversion = 1\n')).name == "cobot7"


@pytest.mark.parametrize("value", ["1", '""', "[]"])
def test_base_must_be_a_path(tmp_path, value):
    path = _derived(tmp_path, f"base = {value}\n")
    with pytest.raises(ModelError, match=rf"^{path}: base = .*: expected the path of a model file, relative to this"):
        Model.load(path)


def test_a_derived_file_cannot_remove_a_key(tmp_path, base):
    """TOML has no way to say "none": an empty table leaves every key of the base's."""
    raw = loading.read(_derived(tmp_path, 'base = "base.toml"\n[limits]\n[damping]\n'))
    assert raw["limits"] == loading.read(base)["limits"] and "base" not in raw


def test_modeldoc_renders_a_derived_files_values(tmp_path, base):
    """modeldoc reads the values through the loader (the comments are the file's own)."""
    path = _derived(tmp_path, 'base = "base.toml"\n[control]\n# a stiffer loop\nkp = 900.0\n')
    text = modeldoc.render(["control"], path)
    assert "| `kp` | 900.0 |" in text and "a stiffer loop" in text
    assert "| `kp` | 400.0 |" in modeldoc.render(["control"], base)
