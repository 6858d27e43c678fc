"""The agents' one YAML reader (config.yaml, ``--config`` files, sweep grids): PyYAML's safe loader,
strict where a silent reading would be wrong (issue 23, item 2).

Besides a syntax error, it refuses, as a ``yaml.YAMLError`` that names the line (so every caller's
"expected YAML" message covers them): bytes that are not UTF-8 (the file is read as bytes and
PyYAML's reader says where), a key given twice in one mapping (PyYAML keeps the last one silently;
a ``<<`` merge's keys may still be overridden), a NaN (``.nan``: no option takes one, and it
passes every range check), and a recursive alias (``&a [*a]``: a value that contains itself, which
no option can be and whose expansion never ends). Plain aliases stay, as the shipped configs use
them.
"""

from __future__ import annotations

import math
import os

import yaml
from yaml.constructor import ConstructorError, SafeConstructor

_MERGE = "tag:yaml.org,2002:merge"


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys and NaN (see the module)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == _MERGE:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    twice = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: SafeConstructor's own error says so
                    continue
                if twice:
                    raise ConstructorError(
                        "while constructing a mapping", node.start_mark, f"found key {key!r} twice", key_node.start_mark
                    )
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_float(self, node):
        value = SafeConstructor.construct_yaml_float(self, node)
        if math.isnan(value):
            raise ConstructorError(None, None, f"found {node.value!r} (NaN): expected a number", node.start_mark)
        return value


StrictLoader.add_constructor("tag:yaml.org,2002:float", StrictLoader.construct_yaml_float)


def _check_acyclic(value) -> None:
    """A ConstructorError if ``value`` contains itself (a recursive alias); each shared value is
    walked once, so an alias bomb costs its distinct values, not its expansion."""
    done: set[int] = set()
    stack: list[tuple[object, bool]] = [(value, False)]
    open_: set[int] = set()
    while stack:
        item, leaving = stack.pop()
        if not isinstance(item, (dict, list)):
            continue
        key = id(item)
        if leaving:
            open_.discard(key)
            done.add(key)
            continue
        if key in open_:
            raise ConstructorError(None, None, "found a recursive alias (a value that contains itself)", None)
        if key in done:
            continue
        open_.add(key)
        stack.append((item, True))
        children = list(item.keys()) + list(item.values()) if isinstance(item, dict) else item
        stack.extend((child, False) for child in children)


def load(path: str | os.PathLike):
    """The YAML document in ``path`` (``{}`` if empty). Raises ``yaml.YAMLError`` (with the
    line) on a syntax error, bytes that are not UTF-8, a duplicate key, a NaN, a recursive alias
    or nesting too deep to compose; an OSError naming ``path`` if it cannot be read."""
    with open(path, "rb") as fh:
        try:
            data = yaml.load(fh, Loader=StrictLoader)  # a SafeLoader: no arbitrary objects
        except RecursionError:  # PyYAML composes recursively: thousands of nested [ or {
            raise yaml.YAMLError("nested more deeply than Python's recursion limit") from None
    _check_acyclic(data)
    return data or {}
