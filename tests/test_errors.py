"""The exception hierarchy: one base, bad values are ValueErrors, wrong types TypeErrors."""
from __future__ import annotations

import inspect

import pytest

from cobot7_env import errors


@pytest.mark.parametrize("name", [n for n, c in vars(errors).items()
                                  if inspect.isclass(c) and issubclass(c, Exception)])
def test_every_error_is_a_cobot7_error(name):
    assert issubclass(getattr(errors, name), errors.Cobot7Error)


def test_value_and_type_errors_keep_their_builtin_meaning():
    for cls in (errors.ModelError, errors.IKError, errors.TrajectoryError, errors.SingularOrientationError):
        assert issubclass(cls, errors.Cobot7ValueError) and issubclass(cls, ValueError)
    assert issubclass(errors.Cobot7TypeError, TypeError)


def test_the_layers_raise_the_hierarchy(model):
    from cobot7_env.model import dynamics as dyn
    from cobot7_env.motion.cases import paper_case

    with pytest.raises(errors.Cobot7ValueError, match=r"q: expected shape \(7,\), got \(3,\)"):
        dyn.mass_matrix(model, [0.0, 0.0, 0.0])
    with pytest.raises(errors.Cobot7ValueError, match="case must be one of"):
        paper_case("square")
