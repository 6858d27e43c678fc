"""Argument checks of the motion layer: each raises an exception of :mod:`cobot7_env.errors` naming the
argument, the value and what was expected (Cobot7TypeError for a wrong type, else Cobot7ValueError or
the subclass ``error`` given), before anything is computed or changed."""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError


def _is_real(value) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


def real(
    name: str,
    value,
    what: str = "a finite number",
    *,
    error=Cobot7ValueError,
    low=None,
    low_open: bool = False,
    high=None,
) -> float:
    """``value`` as a float: a real number (not a bool), finite, >= ``low`` (> when ``low_open``)
    and <= ``high``; ``what`` describes it in the message (with its unit)."""
    if not _is_real(value):
        raise Cobot7TypeError(f"{name}: expected {what}, got {value!r} ({type(value).__name__})")
    x = float(value)
    bad = (
        not math.isfinite(x)
        or (low is not None and (x <= low if low_open else x < low))
        or (high is not None and x > high)
    )
    if bad:
        raise error(f"{name}: expected {what}, got {x!r}")
    return x


#: The shortest duration accepted, s: below it the timing law's derivatives (1/t_f^2) overflow.
MIN_DURATION_S = 1e-6


def duration(name: str, value, *, error=Cobot7ValueError) -> float:
    """A finite duration >= MIN_DURATION_S (> 0 s)."""
    return real(
        name, value, f"a finite duration > 0 s (at least {MIN_DURATION_S:g} s)", error=error, low=MIN_DURATION_S
    )


def count(name: str, value, what: str = "an integer >= 1", low: int = 1) -> int:
    """An int (not a bool) >= ``low``."""
    if not isinstance(value, (numbers.Integral, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise Cobot7TypeError(f"{name}: expected {what}, got {value!r} ({type(value).__name__})")
    if int(value) < low:
        raise Cobot7ValueError(f"{name}: expected {what}, got {int(value)}")
    return int(value)


def vector(
    name: str, value, shape=(3,), what: str = "3 finite coordinates (m)", *, error=Cobot7ValueError
) -> np.ndarray:
    """``value`` as a read-only float64 array of ``shape`` with finite entries."""
    if isinstance(value, (str, bytes)) or value is None:
        raise Cobot7TypeError(f"{name}: expected {what}, got {value!r} ({type(value).__name__})")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise Cobot7TypeError(f"{name}: expected {what}, got {value!r} ({type(value).__name__})") from None
    if arr.shape != tuple(shape):
        raise error(f"{name}: expected {what}, shape {tuple(shape)}, got shape {arr.shape}: {value!r}")
    if not np.isfinite(arr).all():
        raise error(f"{name}: expected {what}, got {arr.tolist()} (NaN or inf)")
    arr.setflags(write=False)
    return arr


def times(name: str, value) -> np.ndarray:
    """Sample times, s: finite real numbers (a scalar or an array)."""
    if isinstance(value, (str, bytes)) or value is None or isinstance(value, (bool, np.bool_)):
        raise Cobot7TypeError(f"{name}: expected finite times (s), got {value!r} ({type(value).__name__})")
    try:
        t = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise Cobot7TypeError(f"{name}: expected finite times (s), got {value!r}") from None
    if not np.isfinite(t).all():
        raise Cobot7ValueError(f"{name}: expected finite times (s), got {value!r} (NaN or inf)")
    return t
