"""The failure checks of :func:`cobot7_env.motion.clik.clik`: joint limits, divergence and the
tracking error along a CLIK solution, each raising IKError at the first time it fails."""

from __future__ import annotations

import numpy as np

from ..errors import IKError
from ..model import kinematics as kin
from ..model.params import Model


def _check_limits(model: Model, q: np.ndarray, what: str, t: float, p_d: np.ndarray) -> None:
    if np.any(q < model.q_min) or np.any(q > model.q_max):
        j = int(np.argmax(np.maximum(model.q_min - q, q - model.q_max)))
        verb = "is outside" if what else "left"
        raise IKError(
            f"{what}joint {j + 1} {verb} its limits ({np.degrees(q[j]):.2f} deg outside "
            f"[{np.degrees(model.q_min[j]):.0f}, {np.degrees(model.q_max[j]):.0f}] deg) at "
            f"t = {t:.3f} s, p_d = {np.round(p_d[:3], 4)} m"
        )


def _first_failure(model: Model, Q: np.ndarray, t, eta_d, m: int, check_limits: bool) -> None:
    """Raise :func:`_integrate`'s error for the first of Q[1:m] that is not finite or (if
    ``check_limits``) outside the limits, if any."""
    rows = Q[1:m]
    bad = ~np.isfinite(rows).all(axis=1)
    if check_limits:
        bad |= ((rows < model.q_min) | (rows > model.q_max)).any(axis=1)
    if bad.any():
        k = int(np.argmax(bad)) + 1
        if not np.isfinite(Q[k]).all():
            raise IKError(f"CLIK diverged at t = {t[k]:.3f} s, p_d = {np.round(eta_d[k, :3], 4)} m")
        _check_limits(model, Q[k], "", t[k], eta_d[k])


def _check_tracking(t, eta_d, T7, lam, position_tol: float, orientation_tol: float) -> None:
    """IKError at the first time the achieved pose T7 (n, 4, 4) is off eta_d beyond a tolerance."""
    pos = np.linalg.norm(T7[:, :3, 3] - eta_d[:, :3], axis=1)
    ori = kin.rotation_angle(kin.rotation_from_rpy(eta_d[:, 3:]), T7[:, :3, :3])
    bad = ~((pos <= position_tol) & (ori <= orientation_tol))
    if bad.any():
        k = int(np.argmax(bad))
        raise IKError(
            f"CLIK lost the path at t = {t[k]:.3f} s, p_d = {np.round(eta_d[k, :3], 4)} m: "
            f"position error {pos[k]:.2e} m (position_tol {position_tol:.0e} m), orientation error "
            f"{ori[k]:.2e} rad (orientation_tol {orientation_tol:.0e} rad)"
            + ("; damped least squares was active (near a singularity)" if lam[: k + 1].any() else "")
        )
