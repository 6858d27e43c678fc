"""The policy FMU of a TrackRandom policy (``cobot7/TrackRandom-v0``): the env draws a new path at
every reset (tasks/track.py ``random_trajectory``: a line or an arc inside RANDOM_REGION, the tool
down, a yaw change, ``RANDOM_DURATION_S`` long) and its start configuration (``random_reference``:
IK at the path's start), so the FMU takes them as parameters: the rows of :data:`PATH_PARAMETERS`,
whose values for one of the env's references :func:`path_parameters` gives. model.c packs them
into the c7_path that ``Trajectory._c_path`` packs (the same bits), and computes the reference from
it at initialisation as for the paper's cases (fmu/Cobot7Policy/reference.c).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import Cobot7ValueError
from ..model.params import N_JOINTS
from .fmu_controller import _vector, parameter_row

RANDOM_ENV = "cobot7/TrackRandom-v0"
#: The path's parameters, in value-reference order: (name, size, unit, description).
PATH_PARAMETERS = (
    ("path_kind", 1, "", "the path's kind (0: a line, 1: an arc), as tasks/track.py random_trajectory draws it"),
    ("line_start", 3, "m", "the line's start point, coordinate {i}, base frame (path_kind 0)"),
    ("line_end", 3, "m", "the line's end point, coordinate {i}, base frame (path_kind 0)"),
    ("arc_center", 3, "m", "the arc's centre, coordinate {i}, base frame (path_kind 1)"),
    ("arc_radius", 1, "m", "the arc's radius, > 0 (path_kind 1)"),
    ("arc_e1", 3, "", "the arc's unit axis e1 (angle 0), component {i} (path_kind 1)"),
    ("arc_u", 3, "", "the arc's unit axis u (angle pi/2, orthogonal to e1), component {i} (path_kind 1)"),
    ("arc_start_angle", 1, "rad", "the arc's start angle (path_kind 1)"),
    ("arc_sweep", 1, "rad", "the arc's sweep, 0 < |sweep| <= 2 pi (path_kind 1)"),
    ("yaw_change", 1, "rad", "psi's change over the path (the tool down at its start)"),
    ("q0", N_JOINTS, "rad", "the start configuration, joint {i} (the env's: IK at the path's start)"),
)


def path_parameters(trajectory, q0, t_f: float) -> dict[str, float]:
    """The FMU's path parameters (FMI names, e.g. ``line_start[1]``) of a TrackRandom reference:
    its trajectory (``reference.joint_solver.trajectory``) and start configuration ``q0``; ``t_f``:
    the FMU's duration (the env's, tasks/track.py RANDOM_DURATION_S), which the path must have."""
    from ..motion.trajectory import TOOL_DOWN, Line

    eta2_start, eta2_end = np.asarray(trajectory.eta2_start), np.asarray(trajectory.eta2_end)
    yaw = float(eta2_end[0] - eta2_start[0])
    if (
        trajectory.t_f != t_f
        or eta2_start.tobytes() != TOOL_DOWN.tobytes()
        or eta2_end.tobytes() != (TOOL_DOWN + [yaw, 0.0, 0.0]).tobytes()
    ):
        raise Cobot7ValueError(
            f"trajectory: expected a TrackRandom path (t_f = {t_f} s, the tool down, a yaw change "
            f"only), got t_f = {trajectory.t_f!r} s, eta2 {eta2_start.tolist()} -> {eta2_end.tolist()}"
        )
    p: Any = trajectory.path
    line = isinstance(p, Line)
    zero3 = np.zeros(3)
    values = {
        "path_kind": [0.0 if line else 1.0],
        "line_start": p.start if line else zero3,
        "line_end": p.end if line else zero3,
        "arc_center": zero3 if line else p.center,
        "arc_radius": [0.0 if line else p.radius],
        "arc_e1": zero3 if line else p.e1,
        "arc_u": zero3 if line else p.u,
        "arc_start_angle": [0.0 if line else p.start_angle],
        "arc_sweep": [0.0 if line else p.sweep],
        "yaw_change": [yaw],
        "q0": np.asarray(q0, dtype=np.float64),
    }
    out = {}
    for name, size, _, _ in PATH_PARAMETERS:
        v = np.asarray(values[name], dtype=np.float64)
        out.update({name: float(v[0])} if size == 1 else {f"{name}[{i + 1}]": float(v[i]) for i in range(size)})
    return out


def path_rows(starts: dict[str, float], **par) -> list[dict]:
    """The FMU's rows of :data:`PATH_PARAMETERS`, start values ``starts`` (:func:`path_parameters`)."""
    rows: list[dict] = []
    for name, size, unit, what in PATH_PARAMETERS:
        if size == 1:
            rows.append(parameter_row(name, unit, starts[name], what, **par))
        else:
            rows += _vector(
                name,
                name,
                size,
                "parameter",
                unit,
                what,
                starts=[starts[f"{name}[{i + 1}]"] for i in range(size)],
                **par,
            )
    rows[0].update(min=0.0, max=1.0)  # path_kind
    return rows
