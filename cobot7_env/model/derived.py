"""The model's derived numbers (docs/model.md#drives): the numbers the dynamics compute from
several entries of the model file, each of which must be finite whatever the ranges of
:data:`~cobot7_env.model.modelfile.RANGES` allow. :class:`~cobot7_env.model.params.Model`'s
constructor checks them after the ranges, so a file, ``replace(...)`` and ``check_ranges=False``
are checked alike; the dynamics FMU holds the same rules (fmu/Cobot7Dynamics/drives.c)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from .modelfile import _FILE, SCALARS

#: A :class:`~cobot7_env.model.params.Model` (params imports this module).
_Model = Any


class _DerivedViolation(NamedTuple):
    """A derived number of joint ``idx`` (``what``, computed from ``fields``) that is not finite."""

    what: str
    fields: tuple[str, ...]
    idx: int
    value: float
    unit: str

    def message(self, file_key: str | None = None) -> str:
        i, base = self.idx, 0 if file_key is None else 1
        names = [
            (f if file_key is None else ".".join(_FILE[f])) + ("" if f in SCALARS else f"[{i + base}]")
            for f in self.fields
        ]
        where = f" (joint {i + 1})" if file_key is None else ""
        return (
            f"{', '.join(names)}{where}: {self.what} = {self.value} {self.unit}: expected a finite "
            "number (every derived number, armature, joint limit, damping sum and Coulomb slope, must be)"
        )


#: The numbers the dynamics derive from several entries (docs/model.md#drives): each must be finite,
#: whatever the ranges allow (``check_ranges=False`` lifts their upper bounds). The joint limit
#: gear_ratio x motor_tau_max counts only where the motor has a limit (inf: none).
DERIVED_NUMBERS: tuple[tuple[str, tuple[str, ...], str, Callable[[_Model], np.ndarray]], ...] = (
    ("the armature gear_ratio^2 x rotor_inertia", ("gear_ratio", "rotor_inertia"), "kg m^2", lambda m: m.armature),
    (
        "the joint limit gear_ratio x motor_tau_max",
        ("gear_ratio", "motor_tau_max"),
        "N m",
        lambda m: np.where(np.isfinite(m.motor_tau_max), m.gear_ratio * m.motor_tau_max, 0.0),
    ),
    ("the damping sum damping + viscous", ("damping", "gear_viscous"), "N m s/rad", lambda m: m.joint_damping),
    (
        "the Coulomb slope coulomb / coulomb_velocity",
        ("gear_coulomb", "coulomb_velocity"),
        "N m s/rad",
        lambda m: m.gear_coulomb / m.coulomb_velocity,
    ),
)


def check(model: _Model) -> _DerivedViolation | None:
    """The first derived number of ``model`` that overflows (inf or nan), or None."""
    for what, fields, unit, value in DERIVED_NUMBERS:
        with np.errstate(over="ignore", invalid="ignore"):
            values = np.asarray(value(model))
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            return _DerivedViolation(what, fields, i, float(values[i]), unit)
    return None
