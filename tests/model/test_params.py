"""The model file: SPEC values load, and every kind of bad entry is refused by name."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from cobot7_env.model import DATA_FILE, Model, ModelError, tomllib


@pytest.fixture
def raw() -> dict:
    with open(DATA_FILE, "rb") as fh:
        return tomllib.load(fh)


def test_load_default_matches_spec(model):
    np.testing.assert_array_equal(model.d, [0.2848, 0.0118, 0.4208, 0.0128, 0.3143, 0.0128, 0.1674])
    np.testing.assert_array_equal(model.mass, [4.89, 4.14, 4.12, 2.42, 2.74, 1.74, 0.33])
    np.testing.assert_allclose(np.degrees(model.q_min), [-175, 5, -175, 5, -175, 5, -175])
    np.testing.assert_allclose(np.degrees(model.q_max), [175, 355, 175, 355, 175, 355, 175])
    assert model.inertia[1, 0, 0] == 0.105 and model.inertia[2, 2, 2] == 0.08


def test_load_paper_variant_keeps_table3():
    paper = Model.load(variant="paper")
    assert paper.inertia[1, 0, 0] == 0.11 and paper.inertia[2, 2, 2] == 0.008


def test_model_is_immutable(model):
    with pytest.raises(ValueError):
        model.d[0] = 1.0
    with pytest.raises(AttributeError):
        model.d = np.zeros(7)


def test_replace_checks_values(model):
    heavy = model.replace(payload_mass=2.0, payload_offset=[0, 0, 0.05])
    assert heavy.payload_mass == 2.0 and model.payload_mass == 0.0
    with pytest.raises(ModelError, match="payload_mass"):
        model.replace(payload_mass=-1.0)


@pytest.mark.parametrize("edit, message", [
    (lambda r: r["dh"].pop("d"), "missing key 'dh.d'"),
    (lambda r: r["link"][2].pop("mass"), r"link\[3\].mass"),
    (lambda r: r["link"][1].__setitem__("mass", 0.0), "link 2 mass"),
    (lambda r: r["link"][4].__setitem__("mass", -2.0), "link 5 mass"),
    (lambda r: r["link"][0].__setitem__("inertia", [0.01, -0.01, 0.01]), "link 1 inertia: not positive definite"),
    (lambda r: r["link"][1].__setitem__("inertia", [0.11, 0.1, 0.007]), "link 2 inertia.*triangle"),
    (lambda r: r["limits"]["q_min_deg"].__setitem__(3, 355.0), "joint 4 limits"),
    (lambda r: r["limits"]["q_min_deg"].__setitem__(0, 200.0), "joint 1 limits"),
    (lambda r: r["dh"]["a"].__setitem__(5, float("nan")), "a: contains a non-finite"),
    (lambda r: r["gravity"].__setitem__("g", [0.0, float("inf"), -9.81]), "gravity: contains a non-finite"),
    (lambda r: r["dh"].__setitem__("d", [0.1] * 6), r"d: expected shape \(7,\)"),
    (lambda r: r["limits"]["tau_max"].__setitem__(6, 0.0), "joint 7 tau_max"),
    (lambda r: r["link"].pop(), r"expected 7 \[\[link\]\] tables"),
])
def test_load_bad_entry_is_named(raw, edit, message):
    bad = copy.deepcopy(raw)
    edit(bad)
    with pytest.raises(ModelError, match=message):
        Model.from_dict(bad)


def test_load_bad_toml_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = \n")
    with pytest.raises(ModelError, match="not valid TOML"):
        Model.load(path)


def test_body_inertials_payload_parallel_axis(model):
    """The merged link 7 + point mass has the combined mass, centre and parallel-axis inertia."""
    offset = np.array([0.01, -0.02, 0.05])
    m, c, inertia = model.replace(payload_mass=1.5, payload_offset=offset).body_inertials()
    m7, c7 = model.mass[6], model.com[6]
    assert m[6] == pytest.approx(m7 + 1.5)
    np.testing.assert_allclose(c[6], (m7 * c7 + 1.5 * offset) / (m7 + 1.5), atol=1e-15)
    # Inertia about frame 7's origin is additive: I_c + m (r.r I - r r^T) summed over bodies.
    def about_origin(mass, com, ic):
        return ic + mass * (com @ com * np.eye(3) - np.outer(com, com))
    expected = about_origin(m7, c7, model.inertia[6]) + about_origin(1.5, offset, np.zeros((3, 3)))
    np.testing.assert_allclose(about_origin(m[6], c[6], inertia[6]), expected, atol=1e-15)
