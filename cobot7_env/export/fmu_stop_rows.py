"""The dynamics FMU's joint-limit stops in its table of variables (:mod:`.fmu_variables`): the
parameters ``limit_stops``, ``q_min``, ``q_max`` and the event indicators ``stop_indicator``
(fmu/Cobot7Dynamics/model.c handles the events; docs/fmu.md#joint-stops). They follow the other
parameters, so every value reference of the FMU without stops is as it was.
"""

from __future__ import annotations

from ..model.params import Model


def stop_parameter_rows(model: Model, n: int) -> list[dict]:
    """``limit_stops`` (0: free joints, the FMU as before; 1: stops) and the limits, from the model
    file."""
    par = dict(causality="parameter", variability="fixed", initial="exact")
    rows = [
        dict(
            name="limit_stops",
            c_name="limit_stops",
            unit="1",
            start=0.0,
            min=0.0,
            max=1.0,
            description="joint-limit stops: 0 free joints (default), 1 rigid inelastic stops at "
            "q_min, q_max handled as state events (a Real that must be 0 or 1)",
            group="limit_stops",
            **par,
        )
    ]
    for side, values in (("min", model.q_min), ("max", model.q_max)):
        rows += [
            dict(
                name=f"q_{side}[{i + 1}]",
                c_name=f"q_{side}{i + 1}",
                unit="rad",
                start=float(values[i]),
                description=f"joint {i + 1} {'lower' if side == 'min' else 'upper'} limit, the stop's "
                "position when limit_stops = 1",
                group=f"q_{side}",
                **par,
            )
            for i in range(n)
        ]
    return rows


def stop_indicator_rows(n: int) -> list[dict]:
    """The event indicators, two per joint (lower, upper): the distance to the limit while the
    joint is free (rad), the stop's inward torque while it is held on it (N.m); 1 without stops.
    Locals after the parameters (the last value references)."""
    return [
        dict(
            name=f"stop_indicator[{2 * i + k + 1}]",
            c_name=f"stop_indicator{2 * i + k + 1}",
            causality="local",
            variability="continuous",
            initial=None,
            unit="1",
            description=f"event indicator of joint {i + 1}'s {'lower' if k == 0 else 'upper'} stop: "
            "the distance to the limit while free (rad), the stop's inward torque while held on it "
            "(N.m), 1 when limit_stops = 0",
            event_indicator=True,
            group="stop_indicator",
        )
        for i in range(n)
        for k in range(2)
    ]
