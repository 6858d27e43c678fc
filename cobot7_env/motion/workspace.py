"""Where a path may go: the arm's reach sphere around the shoulder, the floor z >= FLOOR_Z_M (base
frame) and a pitch away from +-90 deg. :func:`check_samples` names the first bad time and point."""

from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import TrajectoryError
from ..model.kinematics import PITCH_SINGULARITY_TOL
from ..model.params import Model

#: Pitch within this many degrees of +-90 deg is refused: Q^{-1}(eta_2) of eq. (9) blows up there.
PITCH_MARGIN_DEG = 5.0
#: |cos(theta)| below this is refused (PITCH_MARGIN_DEG, or the kinematics' own tolerance).
PITCH_COS_MIN = max(math.sin(math.radians(PITCH_MARGIN_DEG)), PITCH_SINGULARITY_TOL)
#: The floor: every point of a path has z >= FLOOR_Z_M (m, base frame; the base's mounting plane).
FLOOR_Z_M = 0.0


def reach_radius(model: Model) -> float:
    """An upper bound on |E - O_1| over all q: the sum of the link offsets after joint 1."""
    return float(np.sum(model.d[1:]) + np.sum(np.abs(model.a)))


def shoulder(model: Model) -> np.ndarray:
    """O_1, the centre of the reach sphere (m, base frame)."""
    return np.array([0.0, 0.0, float(model.d[0])])


@functools.lru_cache(maxsize=1)
def spec_workspace() -> tuple[np.ndarray, float]:
    """(shoulder, reach radius) of the default arm (data/cobot7.toml): what a Trajectory is built against."""
    model = Model.default()
    return shoulder(model), reach_radius(model)


def check_samples(t: np.ndarray, eta: np.ndarray, centre: np.ndarray, reach: float, error=TrajectoryError) -> None:
    """Raise ``error`` naming the first time t[k] whose pose eta[k] = [p; eta_2] is not finite, has a
    pitch within PITCH_MARGIN_DEG of +-90 deg, lies below the floor or beyond ``reach`` of ``centre``."""
    p = eta[:, :3]
    finite = np.isfinite(eta).all(axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        dist = np.linalg.norm(p - centre, axis=1)
        singular = np.abs(np.cos(eta[:, 4])) < PITCH_COS_MIN
        below = p[:, 2] < FLOOR_Z_M
        far = dist > reach
    bad = ~finite | singular | below | far
    if not bad.any():
        return
    k = int(np.argmax(bad))
    at = f"at t = {t[k]:.3f} s, p = {np.round(p[k], 4)} m"
    if not finite[k]:
        raise error(f"the path is not finite {at}: eta = {eta[k].tolist()}; expected finite points and angles")
    if singular[k]:
        raise error(
            f"pitch theta = {np.degrees(eta[k, 4]):.3f} deg {at} is within {PITCH_MARGIN_DEG} deg "
            f"of +-90 deg, where the Z-Y-X angles are singular"
        )
    if below[k]:
        raise error(
            f"the path goes below the floor {at}: z = {p[k, 2]:.4f} m, expected z >= {FLOOR_Z_M} m (base frame)"
        )
    raise error(
        f"the path leaves the reachable workspace {at} ({dist[k]:.3f} m from the shoulder, reach {reach:.3f} m)"
    )


def check_workspace(model: Model, trajectory, dt: float = 0.01) -> None:
    """Raise TrajectoryError naming the first time (of ``trajectory.times(dt)``) and point that is
    not finite, near the pitch singularity, below the floor or beyond ``model``'s reach."""
    t = trajectory.times(dt)
    check_samples(t, trajectory.sample(t)[0], shoulder(model), reach_radius(model))
