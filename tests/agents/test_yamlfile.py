"""cobot7_agents.yamlfile: the strict YAML reader of config.yaml, --config files and sweep grids."""
from __future__ import annotations

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from cobot7_agents import yamlfile


@pytest.mark.parametrize("text, what", [
    (b"a: &x [1, *x]\n", "found a recursive alias"),
    (b"a: &x {b: *x}\n", "found a recursive alias"),
    (b"seed: \xff\xfe0\n", "invalid start byte"),
    (b"algo: sac\nseed: 0\nalgo: td3\n", "found key 'algo' twice"),
    (b"hyperparams: {gamma: .nan}\n", "found '.nan' (NaN): expected a number"),
    (b"steps: [1, 2\n", "expected ',' or ']'"),
])
def test_a_corrupt_file_is_a_yaml_error_saying_what(tmp_path, text, what):
    path = tmp_path / "grid.yaml"
    path.write_bytes(text)
    with pytest.raises(yaml.YAMLError) as info:
        yamlfile.load(path)
    assert what in " ".join(str(info.value).split())


def test_nesting_deeper_than_the_recursion_limit_is_a_yaml_error(tmp_path):
    """PyYAML composes recursively; under the default limit about 500 nested lists take a second
    to parse, so the limit is lowered here to reach it with 150."""
    import inspect
    import sys

    path = tmp_path / "deep.yaml"
    path.write_bytes(b"a: " + b"[" * 150 + b"]" * 150)
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(len(inspect.stack(0)) + 120)
    try:
        with pytest.raises(yaml.YAMLError, match="nested more deeply than Python's recursion limit"):
            yamlfile.load(path)
    finally:
        sys.setrecursionlimit(old)


def test_what_the_configs_use_still_loads(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_bytes(b"base: &b {x: 1, y: [2]}\nc:\n  <<: *b\n  x: 3\nd: *b\ne: .inf\n")
    assert yamlfile.load(path) == {"base": {"x": 1, "y": [2]}, "c": {"x": 3, "y": [2]}, "d": {"x": 1, "y": [2]},
                                   "e": float("inf")}
    path.write_bytes(b"")
    assert yamlfile.load(path) == {}
    alias_bomb = b"a: &a [1, 1, 1]\n" + b"".join(b"%s: &%s [*%s, *%s, *%s]\n" % ((bytes([98 + k]),) * 2 + (bytes([97 + k]),) * 3)
                                                 for k in range(12))
    path.write_bytes(alias_bomb)  # 3**13 leaves when expanded; walked once per distinct list
    assert len(yamlfile.load(path)) == 13


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=64) | st.text(alphabet="[]{}&*!:-,.\n ab1", max_size=40).map(str.encode))
def test_property_any_bytes_load_or_are_a_yaml_error(tmp_path_factory, data):
    """Whatever the bytes, the reader returns a document or raises yaml.YAMLError (which every
    caller turns into one line naming the file): never another exception, never a hang."""
    path = tmp_path_factory.mktemp("y") / "f.yaml"
    path.write_bytes(data)
    try:
        yamlfile.load(path)
    except yaml.YAMLError:
        pass
