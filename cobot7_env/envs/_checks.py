"""Checks of the environments' inputs: each names the argument, the value and what was expected, and
raises from the project's hierarchy (:mod:`cobot7_env.errors`) before any state changes."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, short_repr
from ..model.params import N_JOINTS
from ..plants.base import MAX_IMAGE_SIZE as MAX_FRAME_SIZE  # noqa: F401  (the rgb_array frame's limit)
from ..plants.base import check_image_size as frame_size  # noqa: F401  (an rgb_array frame side)
from ..tasks.base import check_real as real  # noqa: F401  (a finite real number, named)

#: The numpy dtype kinds read as real numbers (signed, unsigned, floating); not bool, complex, str.
REAL_KINDS = "iuf"
_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))


def is_integer(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def real_array(name: str, value, shapes: tuple, what: str, nonnegative: bool = False) -> np.ndarray:
    """``value`` as a float64 array of one of ``shapes``, finite (and >= 0 if ``nonnegative``)."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise Cobot7ValueError(f"{name}: expected {what}, got {short_repr(value)}") from None
    if a.dtype.kind not in REAL_KINDS:
        raise Cobot7TypeError(
            f"{name}: expected {what} (real numbers), got {short_repr(value)} ({type(value).__name__}, dtype {a.dtype})"
        )
    if a.shape not in shapes:
        raise Cobot7ValueError(f"{name}: expected {what}, got {short_repr(value)} (shape {a.shape})")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise Cobot7ValueError(f"{name}: expected finite numbers ({what}), got {short_repr(value)}")
    if nonnegative and (a < 0).any():
        raise Cobot7ValueError(f"{name}: expected numbers >= 0 ({what}), got {short_repr(value)}")
    return a


def seed(value) -> int | None:
    """A reset seed: None or an int >= 0 (numpy integers too)."""
    if value is None:
        return None
    if not is_integer(value):
        raise Cobot7TypeError(
            f"reset(seed=...): expected None or an int >= 0, got {short_repr(value)} ({type(value).__name__})"
        )
    if value < 0:
        raise Cobot7ValueError(f"reset(seed=...): expected None or an int >= 0, got {value!r}")
    return int(value)


def reset_options(value) -> None:
    """``reset(options=...)``: None or a dict; the cobot7 envs take no options, so it must be empty
    (an unknown key is a typo or an option another env has: neither is silently ignored)."""
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise Cobot7TypeError(
            f"reset(options=...): expected None or a dict, got {short_repr(value)} ({type(value).__name__})"
        )
    if value:
        raise Cobot7ValueError(
            f"reset(options=...): the cobot7 envs take no reset options (None or {{}}), "
            f"got unknown keys {sorted(map(str, value))}"
        )


def check_action(action, size: int, control: str) -> np.ndarray:
    """An env's action as float64 before the clip to [-1, 1]: Cobot7TypeError names a non-real dtype
    (str, complex, bool, object), Cobot7ValueError a bad shape (``(size,)`` expected in ``control``
    mode) or a NaN or inf."""
    if type(action) is np.ndarray and action.dtype in _FLOATS and action.shape == (size,):
        a = action.astype(np.float64, copy=False)  # the hot path: an array from a policy
        if math.isfinite(sum(a.tolist())):  # else the exact check below names the entries
            return a
    try:
        a = np.asarray(action)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise Cobot7ValueError(f"action: expected real numbers, shape ({size},), in {control!r} mode: {exc}") from None
    if a.dtype.kind not in REAL_KINDS:
        raise Cobot7TypeError(
            f"action: expected real numbers (int or float), shape ({size},), got dtype {a.dtype} ({short_repr(action)})"
        )
    if a.shape != (size,):
        raise Cobot7ValueError(f"action must have shape ({size},) in {control!r} mode, got {a.shape}")
    a = a.astype(np.float64, copy=False)
    if not np.isfinite(a).all():
        bad = [int(i) for i in np.flatnonzero(~np.isfinite(a))]
        raise Cobot7ValueError(f"action has non-finite entries (NaN or inf) at indices {bad}: {a.tolist()}")
    return a


def per_joint_fraction(value) -> tuple[float, ...]:
    """``residual_fraction`` given per joint: N_JOINTS finite numbers >= 0, one at least > 0."""
    what = f"one number > 0 or {N_JOINTS} numbers >= 0 (one per joint), at least one > 0"
    a = np.asarray(value, dtype=object)
    ok = a.shape == (N_JOINTS,) and all(
        not isinstance(x, bool) and isinstance(x, (int, float, np.integer, np.floating)) for x in a
    )
    if not ok:
        raise Cobot7ValueError(f"residual_fraction: expected {what}, got {short_repr(value)}")
    f = a.astype(float)
    if not (np.isfinite(f).all() and (f >= 0).all() and (f > 0).any()):
        raise Cobot7ValueError(f"residual_fraction: expected {what}, got {short_repr(value)}")
    return tuple(float(x) for x in f)
