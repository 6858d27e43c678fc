"""One-shot pose -> q: damped Newton steps on the CLIK machinery of :mod:`cobot7_env.motion.clik`
(also importable from there)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import Cobot7TypeError, IKError
from ..model import kinematics as kin
from ..model.params import Model
from . import checks
from .clik import ClikConfig, clik_rate, pose_error
from .workspace import reach_radius, shoulder


def solve_ik(
    model: Model, position, eta2, q_seed, tol: float = 1e-12, max_iter: int = 200, limit_margin: float = 1e-3
) -> np.ndarray:
    """q with fk(q) = (position, R(eta2)) inside the joint limits, found from ``q_seed`` by damped
    Newton steps on the same analytic-Jacobian machinery (minimum-norm steps stay near the seed).

    Raises IKError naming the target when it is out of reach or no in-limit solution is found.
    """
    if not isinstance(model, Model):
        raise Cobot7TypeError(f"model: expected a Model, got {type(model).__name__}")
    p = checks.vector("position", position, what="a finite position (3,) (m)")
    eta2 = checks.vector("eta2", eta2, what="3 finite angles [psi, theta, phi] (rad)")
    q = kin.check_q(q_seed, "q_seed")
    tol = checks.real("tol", tol, "a finite pose-error tolerance > 0", low=0.0, low_open=True)
    max_iter = checks.count("max_iter", max_iter, "an integer >= 1")
    half_range = float(np.min(model.q_max - model.q_min)) / 2
    limit_margin = checks.real(
        "limit_margin",
        limit_margin,
        f"a finite margin >= 0 rad, below {half_range:.3f} rad (half the smallest joint range)",
        low=0.0,
        high=half_range * (1 - 1e-9),
    )
    if abs(math.cos(eta2[1])) < kin.PITCH_SINGULARITY_TOL:
        raise kin.SingularOrientationError(
            f"eta2: target pitch {math.degrees(eta2[1]):.4f} deg is at +-90 deg, where the Z-Y-X angles are singular"
        )
    centre = shoulder(model)
    if np.linalg.norm(p - centre) > reach_radius(model):
        raise IKError(
            f"target p = {np.round(p, 4)} m is {np.linalg.norm(p - centre):.3f} m from the "
            f"shoulder, beyond the arm's reach of {reach_radius(model):.3f} m"
        )
    lo, hi = model.q_min + limit_margin, model.q_max - limit_margin
    q = np.clip(q, lo, hi)
    target = np.concatenate([p, eta2])
    config = ClikConfig(K=1.0, null_space=False)
    err = np.inf
    for _ in range(max_iter):
        eta = kin.pose_vector(kin.fk_fast(model, q))
        e = pose_error(target, eta)
        err = float(np.linalg.norm(e))
        if err < tol:
            return q
        step, _ = clik_rate(model, q, target, np.zeros(6), config)
        q = np.clip(q + step, lo, hi)
    raise IKError(
        f"no in-limit IK solution for p = {np.round(p, 4)} m, eta_2 = {np.round(eta2, 4)} rad "
        f"from this seed (pose error {err:.2e} > tol {tol:.0e} after {max_iter} iterations): "
        "out of reach within the joint limits"
    )
