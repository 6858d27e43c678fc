"""The model file: the shipped values load, and every kind of bad entry is refused by name.

One table (``BAD``) of bad inputs, each with the exception it raises and the words its message
must contain; a Hypothesis property that perturbed numbers either load exactly or raise
ModelError; and the shipped file's numbers pinned bit for bit."""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cobot7_env.errors import Cobot7TypeError
from cobot7_env.model import DATA_FILE, Model, ModelError, modelfile, params, tomllib
from cobot7_env.model._core import _c7

with open(DATA_FILE, "rb") as _fh:
    RAW = tomllib.load(_fh)

#: sha256 of c_params() recorded before the checks of issue 13 were added.
C_PARAMS_SHA256 = {
    "default": "04ed4664f66ba6e5fa6c9725801ac4d6be748a853ac92683998051206897ac45",
    "paper": "f6cbb098b58d5878aa728012d6d917dbbb0a6f6a2b3f6ba349261aac02a8359e",
}


# --- a minimal TOML writer (enough for the model file's shapes) --------------------------------
def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    return "[" + ", ".join(_value(x) for x in v) + "]"


def to_toml(table: dict, prefix: str = "") -> str:
    def is_aot(v):
        return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)

    lines = [f"{json.dumps(k)} = {_value(v)}" for k, v in table.items()
             if not isinstance(v, dict) and not is_aot(v)]
    for k, v in table.items():
        name = prefix + json.dumps(k)
        if isinstance(v, dict):
            lines += [f"[{name}]", to_toml(v, name + ".")]
        elif is_aot(v):
            for item in v:
                lines += [f"[[{name}]]", to_toml(item, name + ".")]
    return "\n".join(lines) + "\n"


def test_toml_writer_round_trips_the_shipped_file():
    assert tomllib.loads(to_toml(RAW)) == RAW


# --- the shipped file ----------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["default", "paper"])
def test_shipped_numbers_are_bit_identical(variant):
    model = Model.load(variant=variant)
    p = model.c_params()
    # the layout before [drives] (issue 29) is hashed; the drives' tail of a model without them is
    # no armature, no Coulomb friction and the default v_eps
    assert hashlib.sha256(p[: _c7.P_ARMATURE].tobytes()).hexdigest() == C_PARAMS_SHA256[variant]
    assert p[_c7.P_ARMATURE :].tolist() == [0.0] * 14 + [0.01]
    assert model.check_ranges is True


def test_load_default_matches_spec(model):
    np.testing.assert_array_equal(model.d, [0.2848, 0.0118, 0.4208, 0.0128, 0.3143, 0.0128, 0.1674])
    np.testing.assert_array_equal(model.mass, [4.89, 4.14, 4.12, 2.42, 2.74, 1.74, 0.33])
    np.testing.assert_allclose(np.degrees(model.q_min), [-175, 5, -175, 5, -175, 5, -175])
    np.testing.assert_allclose(np.degrees(model.q_max), [175, 355, 175, 355, 175, 355, 175])
    assert model.inertia[1, 0, 0] == 0.105 and model.inertia[2, 2, 2] == 0.08


def test_load_paper_variant_keeps_table3():
    paper = Model.load(variant="paper")  # breaks the triangle inequality on links 2 and 3
    assert paper.inertia[1, 0, 0] == 0.11 and paper.inertia[2, 2, 2] == 0.008


def test_model_is_immutable(model):
    with pytest.raises(ValueError):
        model.d[0] = 1.0
    with pytest.raises(AttributeError):
        model.d = np.zeros(7)


def test_ranges_docstring_is_the_table():
    """The module docstring's table is RANGES rendered; each row names a Model field and its entry."""
    assert modelfile.ranges_table() in params.__doc__  # printed in the model module, kept in modelfile
    fields = {f.name for f in dataclasses.fields(Model)}
    for row in modelfile.RANGES:
        assert row.name in modelfile._DERIVED or row.name.split("[")[0] in fields, row
        table, key = modelfile._FILE.get(row.name.split("[")[0], ("link", ""))
        assert row.entry.startswith(f"{table}.{key}" if key else "link[i]."), row


# --- the table of bad inputs ---------------------------------------------------------------------
def file(edit, **kw):
    """The shipped file, edited, written as TOML and loaded (the message must name the file)."""
    return ("file", edit, kw)


def set_(*path_and_value):
    *path, value = path_and_value

    def edit(raw):
        node = raw
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


def pop(*path):
    def edit(raw):
        node = raw
        for key in path[:-1]:
            node = node[key]
        node.pop(path[-1])
    return edit


def rename(old, new):
    return lambda raw: raw.__setitem__(new, raw.pop(old))


def replace(**changes):
    return ("replace", changes, {})


def raw_bytes(data: bytes):
    return ("bytes", data, {})


def from_dict(raw, **kw):
    return ("dict", raw, kw)


D = [0.2848, 0.0118, 0.4208, 0.0128, 0.3143, 0.0128, 0.1674]
E = ModelError
BAD = [
    # unreadable bytes
    pytest.param(raw_bytes(bytes(range(256))), E, ["not UTF-8 TOML"], id="bytes-binary"),
    pytest.param(raw_bytes('name = "x"\n'.encode("utf-16")), E, ["not UTF-8 TOML"], id="bytes-utf16"),
    pytest.param(raw_bytes('name = "\xe9"\n'.encode("latin-1")),
        E, ["not UTF-8 TOML"], id="bytes-latin1"),
    pytest.param(raw_bytes(b"name = \n"), E, ["not valid TOML"], id="bytes-bad-toml"),
    pytest.param(raw_bytes(b""), E, ["missing table [dh]"], id="bytes-empty"),
    # layout: unknown, missing and mistyped tables and keys
    pytest.param(file(rename("damping", "dampng")),
        E, ["unknown table 'dampng'", "'damping'"], id="table-misspelt"),
    pytest.param(file(set_("colour", "red")), E, ["unknown key 'colour'"], id="top-key-unknown"),
    pytest.param(file(set_("dh", "theta", D)), E, ["unknown key 'dh.theta'"], id="dh-key-unknown"),
    pytest.param(file(set_("limits", "q_min", D)),
        E, ["'limits.q_min'", "'q_min_deg'"], id="limits-key-misspelt"),
    pytest.param(file(set_("link", 3, "mas", 1.0)),
        E, ["unknown key 'link[4].mas'", "'mass'"], id="link-key-unknown"),
    pytest.param(file(pop("dh")), E, ["missing table [dh]"], id="table-missing"),
    pytest.param(file(pop("dh", "d")), E, ["missing key 'dh.d'"], id="key-missing"),
    pytest.param(file(pop("link", 2, "mass")),
        E, ["missing key 'link[3].mass'"], id="link-mass-missing"),
    pytest.param(file(pop("link", 0, "inertia")),
        E, ["missing key 'link[1].inertia'"], id="link-inertia-missing"),
    pytest.param(file(set_("payload", 5)),
        E, ["payload = 5", "[payload] table"], id="payload-not-table"),
    pytest.param(file(set_("dh", [1, 2])), E, ["dh = [1, 2]", "[dh] table"], id="dh-not-table"),
    pytest.param(file(lambda r: r["link"].pop()), E, ["7 [[link]] tables", "got 6"], id="links-6"),
    pytest.param(file(lambda r: r["link"].append(r["link"][0])),
        E, ["7 [[link]] tables", "got 8"], id="links-8"),
    pytest.param(file(set_("link", {"mass": 1.0})), E, ["7 [[link]] tables"], id="link-a-table"),
    pytest.param(file(set_("link", [1.0] * 7)), E, ["7 [[link]] tables"], id="link-numbers"),
    pytest.param(file(set_("version", 2)), E, ["version = 2", "expected 1"], id="version-2"),
    pytest.param(file(set_("name", 5)), E, ["name = 5", "a string"], id="name-number"),
    pytest.param(from_dict([1, 2]), E, ["expected a table"], id="raw-not-dict"),
    pytest.param(from_dict(RAW, variant="papr"), E, ["variant", "'papr'"], id="variant-unknown"),
    # types: booleans, strings, shapes
    pytest.param(file(set_("dh", "d", [True] + D[1:])),
        E, ["dh.d[1] = True", "not a boolean"], id="bool-in-d"),
    pytest.param(file(set_("link", 0, "mass", True)),
        E, ["link[1].mass = True", "boolean"], id="bool-mass"),
    pytest.param(file(set_("payload", "mass", "1kg")),
        E, ["payload.mass = '1kg'", "not a string"], id="string-mass"),
    pytest.param(file(set_("dh", "a", 2, "0.3")),
        E, ["dh.a[3] = '0.3'", "not a string"], id="string-number"),
    pytest.param(file(set_("dh", "a", 2, "nan")),
        E, ["dh.a[3] = 'nan'", "not a string"], id="string-nan"),
    pytest.param(file(set_("gravity", "g", 2, "-inf")), E, ["gravity.g[3] = '-inf'"], id="string-inf"),
    pytest.param(file(set_("dh", "d", 0.3)),
        E, ["dh.d = 0.3", "expected 7 numbers"], id="scalar-for-array"),
    pytest.param(file(set_("link", 0, "mass", [1.0])),
        E, ["link[1].mass", "expected a number"], id="array-for-scalar"),
    pytest.param(file(set_("dh", "d", D[:6])),
        E, ["dh.d", "expected 7 numbers", "(6,)"], id="d-length-6"),
    pytest.param(file(set_("limits", "tau_max", [1.0] * 8)),
        E, ["limits.tau_max", "(8,)"], id="tau-length-8"),
    pytest.param(file(set_("link", 0, "com", [[0.0, 0.0, 0.0]])),
        E, ["link[1].com", "expected 3 numbers"], id="com-nested"),
    pytest.param(file(set_("link", 0, "com", [[0.0, 0.0], [0.0]])),
        E, ["link[1].com", "expected 3 numbers"], id="com-ragged"),
    pytest.param(file(set_("link", 0, "com", [0.0, {"x": 1}, 0.0])),
        E, ["link[1].com[2]", "not a dict"], id="com-inline-table"),
    pytest.param(file(set_("link", 0, "inertia_paper", [0.1, False, 0.1])),
        E, ["link[1].inertia_paper[2]"], id="other-inertia-bool"),
    pytest.param(file(set_("dh", "d", 0, 10**400)), E, ["dh.d", "too large"], id="int-too-large"),
    # non-finite numbers (TOML's nan and inf)
    pytest.param(file(set_("dh", "a", 5, math.nan)), E, ["dh.a[6] = nan", "finite"], id="nan-a"),
    pytest.param(file(set_("gravity", "g", 1, math.inf)),
        E, ["gravity.g[2] = inf", "finite"], id="inf-g"),
    pytest.param(file(set_("link", 4, "mass", -math.inf)),
        E, ["link[5].mass = -inf", "finite"], id="minus-inf-mass"),
    pytest.param(file(set_("damping", "b", 0, math.nan)), E, ["damping.b[1] = nan"], id="nan-damping"),
    # physics (always checked)
    pytest.param(file(set_("link", 1, "mass", 0.0)), E, ["link[2].mass = 0 kg", "> 0"], id="mass-zero"),
    pytest.param(file(set_("link", 4, "mass", -2.0)),
        E, ["link[5].mass = -2 kg", "> 0"], id="mass-negative"),
    pytest.param(file(set_("link", 0, "inertia", [0.01, -0.01, 0.01])),
        E, ["link[1].inertia moment = -0.01", "> 0"], id="inertia-negative"),
    pytest.param(file(set_("link", 1, "inertia", [0.11, 0.1, 0.007])),
        E, ["link[2].inertia triangle", ">= 0"], id="inertia-triangle"),
    pytest.param(file(set_("link", 1, "inertia_paper", [0.1, -0.1, 0.1]), variant="paper"),
        E, ["link[2].inertia_paper moment = -0.1"], id="paper-inertia-negative"),
    pytest.param(file(set_("limits", "q_min_deg", 3, 355.0)),
        E, ["limits.q_max_deg[4] - q_min_deg[4] = 0 deg", "> 0"], id="q-min-eq-max"),
    pytest.param(file(set_("limits", "q_min_deg", 0, 200.0)),
        E, ["limits.q_max_deg[1] - q_min_deg[1] = -25 deg"], id="q-min-above-max"),
    pytest.param(file(set_("limits", "tau_max", 6, 0.0)),
        E, ["limits.tau_max[7] = 0 N m", "> 0"], id="tau-zero"),
    pytest.param(file(set_("limits", "qd_max", 0, -1)),
        E, ["limits.qd_max[1] = -1 rad/s"], id="qd-negative"),
    pytest.param(file(set_("damping", "b", 2, -0.1)),
        E, ["damping.b[3] = -0.1", ">= 0"], id="damping-negative"),
    pytest.param(file(set_("payload", "mass", -1)),
        E, ["payload.mass = -1 kg", ">= 0"], id="payload-negative"),
    pytest.param(file(set_("link", 0, "mass", -1.0), check_ranges=False),
        E, ["link[1].mass = -1 kg"], id="opt-out-keeps-physics"),
    # plausible ranges (check_ranges=False lifts them)
    pytest.param(file(set_("dh", "d", 0, 1e200)),
        E, ["dh.d[1] = 1e+200 m", "-10 .. 10", "check_ranges=False"], id="d-1e200"),
    pytest.param(file(set_("dh", "a", 5, -10.5)), E, ["dh.a[6] = -10.5 m"], id="a-over-10"),
    pytest.param(file(set_("dh", "alpha_deg", 0, 400.0)),
        E, ["dh.alpha_deg[1] = 400 deg", "-360 .. 360 deg"], id="alpha-over-2pi"),
    pytest.param(file(set_("link", 2, "mass", 1e300)),
        E, ["link[3].mass = 1e+300 kg", "<= 1000 kg"], id="mass-1e300"),
    pytest.param(file(set_("link", 2, "mass", 1000.5)),
        E, ["link[3].mass = 1000.5 kg"], id="mass-over-1000"),
    pytest.param(file(set_("link", 6, "com", 2, 11)), E, ["link[7].com[3] = 11 m"], id="com-over-10"),
    pytest.param(file(set_("link", 0, "inertia", [2000.0, 2000.0, 2000.0])),
        E, ["link[1].inertia moment = 2000", "<= 1000"], id="inertia-over-1000"),
    pytest.param(file(set_("gravity", "g", 2, -1e308)),
        E, ["gravity.g[3] = -1e+308 m/s^2", "-100 .. 100"], id="g-1e308"),
    pytest.param(file(set_("limits", "q_min_deg", 0, -400.0)),
        E, ["limits.q_min_deg[1] = -400 deg"], id="q-min-over-2pi"),
    pytest.param(file(set_("limits", "q_max_deg", 0, 200.0)),
        E, ["limits.q_max_deg[1] - q_min_deg[1] = 375 deg", "<= 360 deg"], id="q-range-over-2pi"),
    pytest.param(file(set_("payload", "mass", 1e4)),
        E, ["payload.mass = 10000 kg", "<= 1000"], id="payload-over-1000"),
    pytest.param(file(set_("payload", "offset", [0, 0, 20])),
        E, ["payload.offset[3] = 20 m"], id="payload-offset-over-10"),
    pytest.param(file(set_("damping", "b", 6, 1e5)),
        E, ["damping.b[7] = 100000", "<= 10000"], id="damping-over-1e4"),
    # replace() and direct construction check the values alike (0-based field names)
    pytest.param(replace(payload_mass=-1.0),
        E, ["payload_mass = -1 kg", ">= 0"], id="replace-payload-negative"),
    pytest.param(replace(payload_mass="1"),
        E, ["payload_mass = '1'", "not a string"], id="replace-payload-string"),
    pytest.param(replace(payload_mass=True),
        E, ["payload_mass = True", "boolean"], id="replace-payload-bool"),
    pytest.param(replace(d=[True] * 7), E, ["d[0] = True", "boolean"], id="replace-bool-d"),
    pytest.param(replace(d=np.ones(7, dtype=bool)),
        E, ["d[0] = True", "boolean"], id="replace-bool-array"),
    pytest.param(replace(mass=np.full(7, 2000.0)),
        E, ["mass[0] (link 1) = 2000 kg", "check_ranges=False"], id="replace-mass-2000"),
    pytest.param(replace(gravity=[0.0, 0.0, -1e308]), E, ["gravity[2] = -1e+308"], id="replace-g-1e308"),
    pytest.param(replace(damping=np.full(7, -1.0)),
        E, ["damping[0] (joint 1) = -1"], id="replace-damping-negative"),
    pytest.param(replace(q_max=np.full(7, 7.0)),
        E, ["q_max[0] (joint 1) = 7 rad", "-2 pi .. 2 pi"], id="replace-q-max-over-2pi"),
    pytest.param(replace(q_min=np.full(7, np.nan)),
        E, ["q_min[0] = nan", "finite"], id="replace-q-min-nan"),
    pytest.param(replace(inertia=np.tile(np.triu(np.ones((3, 3))), (7, 1, 1))),
        E, ["inertia[0] (link 1)", "symmetric"], id="replace-inertia-asymmetric"),
    pytest.param(replace(com=np.zeros((7, 2))),
        E, ["com", "expected 7 x 3 numbers"], id="replace-com-shape"),
    pytest.param(replace(name=5), E, ["name = 5", "a string"], id="replace-name-number"),
    pytest.param(replace(variant="papr"), E, ["variant", "'papr'"], id="replace-variant-unknown"),
    pytest.param(replace(check_ranges="no"),
        E, ["check_ranges = 'no'"], id="replace-check-ranges-string"),
    pytest.param(replace(paylod_mass=1.0),
        Cobot7TypeError, ["paylod_mass", "payload_mass"], id="replace-field-misspelt"),
]


def _state(model: Model) -> dict:
    return {f.name: copy.copy(getattr(model, f.name)) for f in dataclasses.fields(model)}


def _same(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k] for k in a)


@pytest.mark.parametrize("case, exc, words", BAD)
def test_bad_input_is_refused_by_name(case, exc, words, tmp_path, model):
    """Each bad input raises ``exc`` with one line naming the entry, the value and what was
    expected (and the file, when loading one); nothing is half-built: no model comes back, the
    model given to replace() and the dict given to from_dict() are unchanged."""
    how, arg, kw = case
    path = tmp_path / "bad.toml"
    before = _state(model)
    with pytest.raises(exc) as info:
        if how == "replace":
            model.replace(**arg)
        elif how == "dict":
            raw = copy.deepcopy(arg)
            try:
                Model.from_dict(raw, **kw)
            finally:
                assert raw == arg
        else:
            if how == "bytes":
                path.write_bytes(arg)
            else:
                raw = copy.deepcopy(RAW)
                arg(raw)
                path.write_text(to_toml(raw), encoding="utf-8")
            words = [f"{path}: ", *words]
            Model.load(path, **kw)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    assert _same(_state(model), before)


GOOD = [
    pytest.param(set_("link", 0, "mass", 5), {}, lambda m: m.mass[0] == 5.0, id="int-mass"),
    pytest.param(set_("dh", "d", [0, 1, 0, 1, 0, 1, 0]),
        {}, lambda m: list(m.d) == [0, 1, 0, 1, 0, 1, 0], id="int-array"),
    pytest.param(set_("payload", "mass", 0), {}, lambda m: m.payload_mass == 0.0, id="int-payload"),
    pytest.param(pop("payload"), {}, lambda m: m.payload_mass == 0.0, id="payload-absent"),
    pytest.param(pop("damping"), {}, lambda m: not m.damping.any(), id="damping-absent"),
    pytest.param(pop("control"), {}, lambda m: True, id="no-spec-tables"),
    pytest.param(set_("dh", "d", 0, 1e200),
        {"check_ranges": False}, lambda m: m.d[0] == 1e200, id="opt-out-d"),
    pytest.param(set_("link", 0, "mass", 2000.0),
        {"check_ranges": False}, lambda m: m.mass[0] == 2000, id="opt-out-mass"),
    pytest.param(set_("limits", "q_max_deg", 0, 400.0),
        {"check_ranges": False}, lambda m: m.q_max[0] > 2 * math.pi, id="opt-out-range"),
    pytest.param(set_("link", 1, "inertia", [0.11, 0.1, 0.007]),
        {"variant": "paper"}, lambda m: m.inertia[1, 0, 0] == 0.11, id="paper-ignores-default-inertia"),
]


@pytest.mark.parametrize("edit, kw, check", GOOD)
def test_good_neighbours_load(edit, kw, check, tmp_path):
    raw = copy.deepcopy(RAW)
    edit(raw)
    path = tmp_path / "good.toml"
    path.write_text(to_toml(raw), encoding="utf-8")
    model = Model.load(path, **kw)
    assert check(model)
    assert model.check_ranges is kw.get("check_ranges", True)


def test_replace_checks_values_and_keeps_opt_out(model):
    heavy = model.replace(payload_mass=2.0, payload_offset=[0, 0, 0.05])
    assert heavy.payload_mass == 2.0 and model.payload_mass == 0.0
    loose = model.replace(mass=np.full(7, 2000.0), check_ranges=False)
    assert loose.replace(payload_mass=1.0).mass[0] == 2000.0  # the opt-out carries over
    with pytest.raises(ModelError, match="check_ranges=False"):
        loose.replace(check_ranges=True)
    with pytest.raises(ModelError, match="mass"):
        loose.replace(mass=np.zeros(7))  # physics holds regardless


def test_missing_file_names_it(tmp_path):
    with pytest.raises(FileNotFoundError) as info:
        Model.load(tmp_path / "nope.toml")
    assert info.value.filename == str(tmp_path / "nope.toml")


# --- property: perturbed numbers load exactly, or raise ModelError --------------------------------
def _numeric_paths(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            if path or k not in ("control", "clik", "cases"):
                yield from _numeric_paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numeric_paths(v, path + (i,))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


PATHS = list(_numeric_paths(RAW))
REPLACEMENT = st.one_of(
    st.tuples(st.just("scale"), st.floats(-3, 3)),     # usually loads
    st.tuples(st.just("set"), st.one_of(
        st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
        st.just(10**400), st.booleans(), st.text("0123456789.e-+naikg ", max_size=6),
        st.lists(st.floats(-1, 1), max_size=4),
        st.dictionaries(st.sampled_from("xyz"), st.floats(-1, 1), max_size=2))),
)


#: Examples of the property: a few seconds in the suite; a campaign sets COBOT7_FUZZ_EXAMPLES (fuzz/README.md).
EXAMPLES = int(os.environ.get("COBOT7_FUZZ_EXAMPLES", "150"))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(PATHS), REPLACEMENT), min_size=1, max_size=3),
       st.sampled_from(["default", "paper"]), st.booleans())
def test_perturbed_numbers_load_exactly_or_raise_model_error(tmp_path, edits, variant, check_ranges):
    raw = copy.deepcopy(RAW)
    for path, (how, value) in edits:
        node = raw
        for key in path[:-1]:
            node = node[key]
        current = node[path[-1]]
        if how == "set":
            node[path[-1]] = value
        elif isinstance(current, float) or type(current) is int and abs(current) < 1e300:
            node[path[-1]] = current * value
    file_ = tmp_path / "perturbed.toml"
    file_.write_text(to_toml(raw), encoding="utf-8")
    try:
        m = Model.load(file_, variant=variant, check_ranges=check_ranges)
    except ModelError as exc:
        assert str(file_) in str(exc)
        event("ModelError")
        return
    event("loaded")
    dh, lim, links = raw["dh"], raw["limits"], raw["link"]
    key = "inertia" if variant == "default" else "inertia_paper"
    def rad(degrees):  # as floats first: an int beyond int64 (which the file may hold) has no deg2rad
        return np.deg2rad(np.asarray(degrees, dtype=float))

    for got, want in [(m.d, dh["d"]), (m.a, dh["a"]), (m.alpha, rad(dh["alpha_deg"])),
                      (m.q_min, rad(lim["q_min_deg"])), (m.q_max, rad(lim["q_max_deg"])),
                      (m.tau_max, lim["tau_max"]), (m.qd_max, lim["qd_max"]),
                      (m.mass, [ln["mass"] for ln in links]), (m.com, [ln["com"] for ln in links]),
                      (m.inertia, [np.diag(ln[key]) for ln in links]), (m.gravity, raw["gravity"]["g"]),
                      (m.payload_mass, raw["payload"]["mass"]),
                      (m.payload_offset, raw["payload"]["offset"]),
                      (m.damping, raw["damping"]["b"])]:
        np.testing.assert_array_equal(got, np.asarray(want, dtype=float))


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
