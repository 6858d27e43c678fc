"""Old import paths (before the layered layout) keep working and name the new one."""
from __future__ import annotations

import importlib
import sys

import pytest

from cobot7_env._moved import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_path_is_the_new_module_with_a_warning(old):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {MOVED[old]}"):
        module = importlib.import_module(old)
    assert module is importlib.import_module(MOVED[old])
    assert module.__spec__.name == module.__name__ == MOVED[old]  # the new module is untouched


def test_old_from_import_still_gives_the_names():
    sys.modules.pop("cobot7_env.ik", None)
    with pytest.warns(DeprecationWarning):
        from cobot7_env.ik import ClikConfig, clik  # noqa: F401
    from cobot7_env.motion.clik import ClikConfig as new

    assert ClikConfig is new
