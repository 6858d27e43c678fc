"""What every task shares: the joint reference the expert tracks, and the dense reward terms.

A task's reference is a Cartesian trajectory (SPEC section 4 timing law) plus the joint trajectory
the paper's CLIK (eq. 19, with its null-space joint-limit term) turns it into. The joint trajectory is
integrated with RK4 at ``knot_dt`` (10 ms) by :func:`cobot7_env.ik.clik` and interpolated to every
1 ms physics tick with quintic Hermite polynomials on (q, qdot, qddot) at the knots: 4 CLIK evaluations per
10 ms instead of 40, and an end-effector error of the interpolated reference below 1e-7 m on the
paper's paths (tests/test_envs.py checks the tracking end to end).
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from .. import ik
from .. import kinematics as kin
from ..model import Model

KNOT_DT_S = 0.01


@dataclasses.dataclass(frozen=True)
class Reference:
    """A reference sampled at every physics tick k = 0..n (t = k dt); after tick n it holds at rest.

    Attributes:
        dt: physics step, s.  t_f: duration of the motion, s.
        eta: (n + 1, 6) desired pose [x, y, z, psi, theta, phi], m and rad, base frame.
        eta_dot: (n + 1, 6) its time derivative, m/s and rad/s (Z-Y-X angle rates).
        R: (n + 1, 3, 3) desired rotation.
        q, qd, qdd: (n + 1, 7) joint reference from CLIK, rad, rad/s, rad/s^2.
    """

    dt: float
    t_f: float
    eta: np.ndarray
    eta_dot: np.ndarray
    R: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def n(self) -> int:
        return len(self.eta) - 1

    def index(self, tick: int) -> int:
        return min(tick, self.n)

    def joint(self, tick: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) at a tick; at rest at the end point after the motion."""
        if tick >= self.n:
            return self.q[-1], self._zero, self._zero
        return self.q[tick], self.qd[tick], self.qdd[tick]

    @functools.cached_property
    def _zero(self) -> np.ndarray:
        return np.zeros(self.q.shape[1])


# Quintic Hermite basis on s in [0, 1]: rows multiply (y0, h y0', h^2 y0'', y1, h y1', h^2 y1''),
# columns are the coefficients of s^0 .. s^5.
_QUINTIC = np.array([
    [1, 0, 0, -10, 15, -6],
    [0, 1, 0, -6, 8, -3],
    [0, 0, 0.5, -1.5, 1.5, -0.5],
    [0, 0, 0, 10, -15, 6],
    [0, 0, 0, -4, 7, -3],
    [0, 0, 0, 0.5, -1, 0.5],
], dtype=np.float64)


def hermite(t_knots: np.ndarray, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray, t: np.ndarray):
    """Quintic Hermite interpolation through (y, y', y'') at the knots: (y, y', y'') at times t."""
    i = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    h = (t_knots[i + 1] - t_knots[i])[:, None]
    s = (t - t_knots[i])[:, None] / h
    pw = s ** np.arange(6)                                   # (m, 6): s^0..s^5
    dpw = np.arange(6) * np.concatenate([np.zeros_like(s), pw[:, :5]], axis=1)
    ddpw = np.arange(6) * np.arange(-1, 5) * np.concatenate([np.zeros_like(s), np.zeros_like(s), pw[:, :4]], axis=1)
    terms = np.stack([y[i], h * yd[i], h * h * ydd[i], y[i + 1], h * yd[i + 1], h * h * ydd[i + 1]], axis=1)
    coeff = np.einsum("bk,mbj->mkj", _QUINTIC, terms)       # (m, 6 powers, dims)
    val = np.einsum("mk,mkj->mj", pw, coeff)
    d1 = np.einsum("mk,mkj->mj", dpw, coeff) / h
    d2 = np.einsum("mk,mkj->mj", ddpw, coeff) / (h * h)
    return val, d1, d2


def make_reference(model: Model, trajectory, q0: np.ndarray, dt: float = 1e-3,
                   knot_dt: float = KNOT_DT_S) -> Reference:
    """The reference of ``trajectory`` from ``q0`` at every tick (raises ik.IKError if CLIK leaves the
    joint limits)."""
    n = int(round(trajectory.t_f / dt))
    n_knots = max(int(round(trajectory.t_f / knot_dt)), 1)
    coarse = _Retimed(trajectory, trajectory.t_f / n_knots)
    res = ik.clik(model, coarse, q0, dt=trajectory.t_f / n_knots)
    t = np.arange(n + 1) * dt
    q, qd, qdd = hermite(res.t, res.q, res.qd, res.qdd, t)
    eta, eta_dot, _ = trajectory.sample(t)
    R = kin.rotation_from_rpy(eta[:, 3:])
    arrays = [np.ascontiguousarray(a) for a in (eta, eta_dot, R, q, qd, qdd)]
    for a in arrays:
        a.setflags(write=False)
    return Reference(dt, float(trajectory.t_f), *arrays)


class _Retimed:
    """A trajectory whose ``times`` match the knot step exactly (clik() rounds t_f / dt)."""

    def __init__(self, trajectory, step: float):
        self._trajectory, self._step = trajectory, step
        self.t_f = trajectory.t_f

    def sample(self, t):
        return self._trajectory.sample(t)

    def times(self, dt: float) -> np.ndarray:
        return np.arange(int(round(self.t_f / self._step)) + 1) * self._step


def limit_margin(model: Model, q: np.ndarray) -> np.ndarray:
    """Distance to the nearer joint limit as a fraction of the range (7,): 0 at a limit, 0.5 mid."""
    return np.minimum(q - model.q_min, model.q_max - q) / (model.q_max - model.q_min)


def rotation_angle(R_d: np.ndarray, R: np.ndarray) -> float:
    """Geodesic angle between two rotations, rad in [0, pi]."""
    c = (float(np.einsum("ij,ij->", R_d, R)) - 1.0) * 0.5
    return float(np.arccos(min(1.0, max(-1.0, c))))
