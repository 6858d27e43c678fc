"""The model file's [control], [clik] and [cases] tables (cobot7_env/model/spec.py): unknown keys,
signs, subnormals and plausible ranges, each named; and a property over random edits of the whole
shipped file: Model.load and Spec.load give a valid model and spec or one ModelError, nothing else."""

from __future__ import annotations

import copy
import os
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cobot7_env.errors import Cobot7Error, ModelError
from cobot7_env.model import DATA_FILE, Model, tomllib
from cobot7_env.model.spec import MAX_CASE_DURATION_S, SPEC, Spec

from .test_params import to_toml

RAW = tomllib.loads(DATA_FILE.read_text())
#: Examples per property: a few seconds in the suite; a longer run offline sets COBOT7_FUZZ_EXAMPLES.
EXAMPLES = int(os.environ.get("COBOT7_FUZZ_EXAMPLES", "25"))


def _edited(**edits) -> dict:
    raw = copy.deepcopy(RAW)
    for path, value in edits.items():
        *parents, last = path.split("__")
        node = raw
        for key in parents:
            node = node[key]
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value
    return raw


_DELETE = object()


def test_the_shipped_tables_load_and_their_numbers_are_the_files():
    assert (SPEC.kp, SPEC.kd, SPEC.dt) == (RAW["control"]["kp"], RAW["control"]["kd"], RAW["control"]["dt"])
    assert SPEC.clik_K == RAW["clik"]["K"] and SPEC.clik_alpha == RAW["clik"]["alpha"]
    assert (
        list(SPEC.cases) == ["circle", "line"] and SPEC.cases["line"].duration_s == RAW["cases"]["line"]["duration_s"]
    )


@pytest.mark.parametrize(
    "edits, message",
    [
        ({"control__kpp": 400.0}, "unknown key 'control.kpp' (did you mean 'kp'?)"),
        ({"clik__dls_lambda": 0.05}, "unknown key 'clik.dls_lambda' (did you mean 'dls_lambda_max'?)"),
        ({"cases__line__durations": 3.0}, "unknown key 'cases.line.durations' (did you mean 'duration_s'?)"),
        ({"cases__arc": {"A": [0, 0, 0]}}, "unknown table 'cases.arc' (expected one of circle, line)"),
        ({"cases__circle": _DELETE}, "missing entry 'cases.circle'"),
        ({"cases__line": 3}, "cases.line = 3: expected a [cases.line] table"),
        ({"control__kp": 1e9}, "control.kp = 1000000000.0 1/s^2: expected a plausible value 0.001 .. 1e+06 1/s^2"),
        ({"control__dt": 5e-324}, "control.dt = 5e-324 s: expected a value > 0 (a subnormal number"),
        ({"control__kd": -40.0}, "control.kd = -40.0 1/s: expected a value > 0"),
        ({"clik__alpha": -20.0}, "clik.alpha = -20.0: expected a plausible value 0 .. 10000"),
        ({"clik__dls_threshold": 3.0}, "clik.dls_threshold = 3.0: expected a plausible value 0 .. 1"),
        ({"cases__line__duration_s": 1e9}, "cases.line.duration_s = 1000000000.0 s: expected a plausible value"),
        ({"cases__line__A": [100.0, 0.0, 0.0]}, "cases.line.A[1] = 100.0 m: expected a plausible value -10 .. 10 m"),
        ({"cases__circle__start_seed_deg": [0.0] * 6 + [1e4]}, "cases.circle.start_seed_deg[7] = 10000.0 deg"),
        ({"cases__line__B": [0.1, "0.2", 0.3]}, "cases.line.B = [0.1, '0.2', 0.3]: expected 3 finite numbers"),
    ],
)
def test_a_bad_entry_is_named(edits, message):
    with pytest.raises(ModelError) as err:
        Spec.from_dict(_edited(**edits), "cobot7.toml")
    assert str(err.value).startswith("cobot7.toml: ") and message in str(err.value), str(err.value)


def test_check_ranges_false_lifts_the_plausible_ranges_not_the_signs():
    raw = _edited(control__kp=1e9, clik__alpha=-1.0)
    assert Spec.from_dict(raw, check_ranges=False).kp == 1e9
    with pytest.raises(ModelError, match="expected a value > 0"):
        Spec.from_dict(_edited(control__kp=0.0), check_ranges=False)


def test_the_longest_case_is_what_a_reference_may_hold():
    from cobot7_env.tasks.base import MAX_REFERENCE_TICKS

    assert MAX_CASE_DURATION_S / SPEC.dt <= MAX_REFERENCE_TICKS


@pytest.mark.parametrize("field, index", [("mass", (0,)), ("inertia", (2, 1, 1))])
def test_a_subnormal_mass_or_inertia_is_refused(model, field, index):
    value = np.array(getattr(model, field))
    value[index] = 5e-324
    with pytest.raises(ModelError, match=r"a subnormal number, below 2\.23e-308"):
        model.replace(**{field: value})


# --- property: random edits of the whole file ---------------------------------------------------
def _paths(node, path=()):
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, path + (i,))


PATHS = [p for p in _paths(RAW) if p]
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e-300, 1e-300),
    st.integers(-(10**20), 10**20),
    st.booleans(),
    st.text(max_size=5),
    st.lists(st.floats(-1e3, 1e3), max_size=8),
    st.dictionaries(st.text("abcxyz_", min_size=1, max_size=4), st.floats(-1, 1), max_size=2),
)
EDITS = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), VALUES),
    st.tuples(st.just("scale"), st.sampled_from(PATHS), st.sampled_from([-1.0, 0.0, 1e-320, 1e6, 1e300])),
    st.tuples(st.just("delete"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from(PATHS), VALUES),
)


def _at(node, path):
    for key in path:
        node = node[key]
    return node


def _apply(raw: dict, how: str, path: tuple, value) -> None:
    parent, last = _at(raw, path[:-1]), path[-1]
    if how == "set":
        parent[last] = value
    elif how == "scale":
        current = parent[last]
        if isinstance(current, float):
            parent[last] = current * value
        elif isinstance(current, list) and all(isinstance(x, float) for x in current):
            parent[last] = [x * value for x in current]
    elif how == "delete":
        if isinstance(parent, dict):
            del parent[last]
        else:
            parent.pop(last)
    elif isinstance(parent, dict):  # add an unknown key beside this one
        parent[f"{last}_x"] = value


def _finite(obj) -> bool:
    """Every array of ``obj`` finite, but a field that may be +inf (none: modelfile.UNBOUNDED)."""
    from cobot7_env.model.modelfile import UNBOUNDED

    arrays = [(k, v) for k, v in vars(obj).items() if isinstance(v, np.ndarray)]
    return all(np.isfinite(a).all() or (k in UNBOUNDED and not np.isnan(a).any() and (a > 0).all())
               for k, a in arrays)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(EDITS, min_size=1, max_size=3))
def test_random_edits_load_a_valid_model_and_spec_or_raise_one_model_error(tmp_path, edits):
    raw = copy.deepcopy(RAW)
    for how, path, value in edits:
        try:
            _at(raw, path)
        except (KeyError, IndexError, TypeError):  # an earlier edit removed or replaced it
            continue
        _apply(raw, how, path, value)
    file_ = tmp_path / "edited.toml"
    try:
        file_.write_text(to_toml(raw), encoding="utf-8")
        tomllib.loads(file_.read_text(encoding="utf-8"))
    except (TypeError, ValueError, tomllib.TOMLDecodeError):  # an edit TOML cannot write (e.g. a NaN key)
        event("not TOML")
        return
    for load in (lambda: Model.load(file_), lambda: Spec.load(file_)):
        try:
            loaded = load()
        except Cobot7Error as exc:
            assert isinstance(exc, ModelError) and "\n" not in str(exc), repr(exc)
            event("ModelError")
            continue
        event("loaded")
        assert _finite(loaded)
        if isinstance(loaded, Spec):
            numbers = [loaded.kp, loaded.kd, loaded.dt, loaded.clik_K, loaded.dls_threshold, loaded.dls_lambda_max]
            assert all(math.isfinite(x) and x > 0 for x in numbers)
            assert all(_finite(case) and case.duration_s <= MAX_CASE_DURATION_S for case in loaded.cases.values())
