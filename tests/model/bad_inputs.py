"""Shared by the bad-input tables of test_kinematics, test_dynamics and test_robot: the bad
values of a joint vector (7,) that every entry point must refuse with our exception, and the check
that a rejected call changed nothing."""
from __future__ import annotations

import numpy as np

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError

N = 7
#: Bad values of any (7,) argument ("{}" is the argument's name): the model layer's one conversion.
BAD_VECTORS = [
    ("nan", np.array([0.1, 0.2, np.nan, 0.4, 0.5, 0.6, 0.7]), Cobot7ValueError,
     ["{}:", "expected finite", "nan", "index 2"]),
    ("inf", np.array([0.1, 0.2, 0.3, -np.inf, 0.5, 0.6, 0.7]), Cobot7ValueError,
     ["{}:", "expected finite", "-inf", "index 3"]),
    ("short", np.zeros(6), Cobot7ValueError, ["{}:", "expected shape (7,)", "got (6,)"]),
    ("long list", [0.5] * 8, Cobot7ValueError, ["{}:", "expected shape (7,)", "got (8,)"]),
    ("batch", np.zeros((2, N)), Cobot7ValueError, ["{}:", "expected shape (7,)", "got (2, 7)"]),
    ("column", np.zeros((N, 1)), Cobot7ValueError, ["{}:", "(7,)", "got (7, 1)"]),
    ("0-d array", np.array(0.3), Cobot7ValueError, ["{}:", "(7,)", "got ()"]),
    ("scalar", 0.3, Cobot7ValueError, ["{}:", "(7,)", "got ()"]),
    ("ragged", [[0.5] * 7, [0.5] * 3], Cobot7ValueError, ["{}:", "ragged", "(7,)"]),
    ("complex", np.full(N, 0.5 + 1e-3j), Cobot7TypeError, ["{}:", "real numbers", "complex128"]),
    ("bool list", [True] * N, Cobot7TypeError, ["{}:", "real numbers", "dtype bool"]),
    ("str list", ["0.5"] * N, Cobot7TypeError, ["{}:", "real numbers", "dtype <U3", "'0.5'"]),
    ("str", "0.5", Cobot7TypeError, ["{}:", "real numbers", "<U3"]),
    ("object", np.array([0.5] * N, dtype=object), Cobot7TypeError, ["{}:", "dtype object"]),
    ("None", None, Cobot7TypeError, ["{}:", "got None"]),
]


def assert_unchanged(args: dict, before: dict) -> None:
    """The inputs ``args`` equal their deep copy ``before`` (dtype, values, NaN where NaN)."""
    for name, a in args.items():
        b = before[name]
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, name
            assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), name
        else:
            assert repr(a) == repr(b), name
