"""The paper's two cases as docs/model.md#cases fixes them: paths, durations and start configurations."""

from __future__ import annotations

import numpy as np

from ..errors import Cobot7TypeError, require_one_of
from ..model.params import Model
from ..model.spec import SPEC
from . import checks
from .ik import solve_ik
from .trajectory import TOOL_DOWN, Arc, Line, Trajectory

__all__ = [
    "SPEC",
    "TOOL_DOWN",
    "CASE_POINTS",
    "CASE_DURATION_S",
    "SPEC_START_Q_DEG",
    "CASES",
    "paper_case",
    "start_configuration",
]

# docs/model.md#cases (data/cobot7.toml [cases.*]): points A, B (m), durations (s), IK seeds (deg).
CASE_POINTS = {name: (c.A, c.B) for name, c in SPEC.cases.items()}
CASE_DURATION_S = {name: c.duration_s for name, c in SPEC.cases.items()}
SPEC_START_Q_DEG = {name: c.start_seed_deg for name, c in SPEC.cases.items()}
CASES = tuple(CASE_POINTS)


def paper_case(case: str, yaw_change: float = 0.0) -> Trajectory:
    """The paper's Case 1 ("circle") or Case 2 ("line") as docs/model.md#cases defines them.

    ``yaw_change`` (rad) optionally turns psi over the path, to exercise the RPY interpolation.
    """
    _check_case(case)
    yaw_change = checks.real("yaw_change", yaw_change, "a finite angle (rad)")
    A, B = CASE_POINTS[case]
    if case == "circle":
        C = (A + B) / 2
        R = float(np.linalg.norm(B - A) / 2)  # |AB| / 2 = 0.13304: R = 0.133 cannot pass A and B
        e1 = (A - C) / R
        u = np.cross([0.0, 0.0, 1.0], e1)
        path: Line | Arc = Arc(C, R, e1, u / np.linalg.norm(u), 0.0, np.pi)
    else:
        path = Line(A, B)
    end = TOOL_DOWN + np.array([yaw_change, 0.0, 0.0])
    return Trajectory(path, CASE_DURATION_S[case], TOOL_DOWN.copy(), end, name=case)


def start_configuration(model: Model, case: str) -> np.ndarray:
    """q(t0): the in-limit IK solution at A with the tool down, nearest the case's seed."""
    if not isinstance(model, Model):
        raise Cobot7TypeError(f"model: expected a Model, got {type(model).__name__}")
    _check_case(case)
    return solve_ik(model, CASE_POINTS[case][0], TOOL_DOWN, np.radians(SPEC_START_Q_DEG[case]))


def _check_case(case) -> None:
    if not isinstance(case, str):
        raise Cobot7TypeError(
            f"case: expected one of {sorted(CASE_POINTS)} (a str), got {case!r} ({type(case).__name__})"
        )
    require_one_of("case", case, sorted(CASE_POINTS), wording=" must be")
