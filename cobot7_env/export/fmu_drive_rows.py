"""The dynamics FMU's drive trains in its table of variables (:mod:`.fmu_variables`): the
parameters ``gear_ratio``, ``rotor_inertia``, ``gear_viscous``, ``gear_coulomb`` and
``coulomb_velocity`` of the model file's ``[drives]`` table (docs/model.md#drives;
fmu/Cobot7Dynamics/model.c applies them: the armature gear_ratio^2 rotor_inertia on M's
diagonal, the gear's viscous friction added to ``damping``, the smoothed Coulomb law in the
bias). They follow every other variable, so every value reference of the FMU before them is as
it was. Their start values are the model's: the paper's model has no drives (ratio 1, the rest 0).

The motor torque limit is not a parameter here: the dynamics FMU takes any torque (as without
drives), and the limit min(tau_max, ratio x motor limit) is the controller's (``Model.tau_max``,
the controller FMU's saturation).
"""

from __future__ import annotations

from ..model.params import Model


def drive_parameter_rows(model: Model, n: int) -> list[dict]:
    """The drives' parameters, per joint, then the Coulomb law's smoothing speed."""
    par = dict(causality="parameter", variability="fixed", initial="exact")
    per_joint = (
        ("gear_ratio", "1", model.gear_ratio, "gear ratio of joint {j}, rotor turns per joint turn (> 0)", None),
        (
            "rotor_inertia",
            "kg.m2",
            model.rotor_inertia,
            (
                "rotor inertia of joint {j}'s motor and gear input, motor side; reflected as the "
                "armature gear_ratio^2 rotor_inertia (>= 0)"
            ),
            0.0,
        ),
        (
            "gear_viscous",
            "N.m.s/rad",
            model.gear_viscous,
            "viscous gear friction of joint {j}, added to damping (>= 0)",
            0.0,
        ),
        (
            "gear_coulomb",
            "N.m",
            model.gear_coulomb,
            "Coulomb gear friction of joint {j}, tau_c tanh(qd / coulomb_velocity) (>= 0)",
            0.0,
        ),
    )
    rows = []
    for group, unit, values, what, low in per_joint:
        rows += [
            dict(
                name=f"{group}[{i + 1}]",
                c_name=f"{group}{i + 1}",
                unit=unit,
                start=float(values[i]),
                description=what.format(j=i + 1),
                group=group,
                **({} if low is None else {"min": low}),
                **par,
            )
            for i in range(n)
        ]
    rows.append(
        scalar_parameter(
            "coulomb_velocity", "rad/s", model.coulomb_velocity, "v_eps of the Coulomb law tau_c tanh(qd / v_eps) (> 0)"
        )
    )
    return rows


def scalar_parameter(name: str, unit: str, start: float, description: str, **extra) -> dict:
    """The row of a fixed parameter that is one number (its own group, its C name its name)."""
    return dict(
        name=name,
        c_name=name,
        unit=unit,
        start=float(start),
        description=description,
        group=name,
        causality="parameter",
        variability="fixed",
        initial="exact",
        **extra,
    )
