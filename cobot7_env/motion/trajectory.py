"""Cartesian reference trajectories: the timing law of eq. (26), lines, circular arcs, and the
RPY interpolation after eq. (26). The paper's two cases are in :mod:`cobot7_env.motion.cases`.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import TrajectoryError
from ..model.kinematics import PITCH_SINGULARITY_TOL

#: Pitch within this many degrees of +-90 deg is refused: Q^{-1}(eta_2) of eq. (9) blows up there.
PITCH_MARGIN_DEG = 5.0
#: Tool pointing down (SPEC section 4): R = Rz(0) Ry(0) Rx(pi).
TOOL_DOWN = np.array([0.0, 0.0, np.pi])

def timing_law(t, t_f: float, s_i: float = 0.0, s_f: float = 1.0):
    """s(t), s'(t), s''(t) of eq. (26); held at s_f (at rest) for t > t_f, at s_i for t < 0.

    s(t) = s_i + (s_f - s_i)/pi (pi t/t_f - 1/2 sin(2 pi t/t_f)), zero velocity at both ends.
    """
    if not (t_f > 0 and math.isfinite(t_f)):
        raise TrajectoryError(f"t_f must be a finite duration > 0 s, got {t_f}")
    tc = np.clip(np.asarray(t, dtype=np.float64), 0.0, t_f)
    moving = (np.asarray(t) >= 0) & (np.asarray(t) <= t_f)
    w = 2 * np.pi / t_f
    ds = s_f - s_i
    s = s_i + ds / np.pi * (np.pi * tc / t_f - 0.5 * np.sin(w * tc))
    sd = np.where(moving, ds / t_f * (1 - np.cos(w * tc)), 0.0)
    sdd = np.where(moving, ds / t_f * w * np.sin(w * tc), 0.0)
    return s, sd, sdd


@dataclasses.dataclass(frozen=True)
class Line:
    """p(s) = A + s (B - A), s in [0, 1] (m, base frame)."""

    start: np.ndarray
    end: np.ndarray
    s_range = (0.0, 1.0)

    def point(self, s):
        s = np.asarray(s, dtype=np.float64)[..., None]
        d = np.asarray(self.end) - np.asarray(self.start)
        return np.asarray(self.start) + s * d, np.broadcast_to(d, s.shape[:-1] + (3,)), np.zeros(s.shape[:-1] + (3,))


@dataclasses.dataclass(frozen=True)
class Arc:
    """p(s) = C + R (cos s e1 + sin s u), s from ``start_angle`` to ``start_angle + sweep`` (rad).

    ``e1`` and ``u`` are orthonormal and span the arc's plane.
    """

    center: np.ndarray
    radius: float
    e1: np.ndarray
    u: np.ndarray
    start_angle: float = 0.0
    sweep: float = np.pi

    def __post_init__(self):
        if not (self.radius > 0 and math.isfinite(self.radius)):
            raise TrajectoryError(f"arc radius must be > 0 m, got {self.radius}")
        e1, u = np.asarray(self.e1, float), np.asarray(self.u, float)
        if abs(np.linalg.norm(e1) - 1) > 1e-9 or abs(np.linalg.norm(u) - 1) > 1e-9 or abs(e1 @ u) > 1e-9:
            raise TrajectoryError("arc axes e1 and u must be orthonormal")

    @classmethod
    def from_plane(cls, center, radius: float, normal, start_angle: float = 0.0,
                   sweep: float = np.pi, reference=None) -> "Arc":
        """An arc in the plane through ``center`` with unit ``normal``; angle 0 points along
        ``reference`` projected into the plane (default: the base x axis, or y if x is normal)."""
        n = np.asarray(normal, float)
        if not np.linalg.norm(n) > 0:
            raise TrajectoryError("arc plane normal must be a nonzero vector")
        n = n / np.linalg.norm(n)
        ref = np.asarray(reference if reference is not None else
                         ([1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0]), float)
        e1 = ref - (ref @ n) * n
        if np.linalg.norm(e1) < 1e-9:
            raise TrajectoryError("arc reference direction is parallel to the plane normal")
        e1 /= np.linalg.norm(e1)
        return cls(np.asarray(center, float), float(radius), e1, np.cross(n, e1), start_angle, sweep)

    @property
    def s_range(self):
        return (self.start_angle, self.start_angle + self.sweep)

    def point(self, s):
        s = np.asarray(s, dtype=np.float64)[..., None]
        c, sn = np.cos(s), np.sin(s)
        e1, u, R = np.asarray(self.e1), np.asarray(self.u), self.radius
        p = np.asarray(self.center) + R * (c * e1 + sn * u)
        dp = R * (-sn * e1 + c * u)
        ddp = -R * (c * e1 + sn * u)
        return p, dp, ddp


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A path timed by eq. (26) with the RPY interpolation after eq. (26).

    ``sample(t)`` returns eta = [p; eta_2], its first and second time derivatives, each (6,)
    (or (N, 6) for an array t): p in m (base frame), eta_2 = [psi, theta, phi] in rad.
    """

    path: Line | Arc
    t_f: float
    eta2_start: np.ndarray = dataclasses.field(default_factory=lambda: TOOL_DOWN.copy())
    eta2_end: np.ndarray = dataclasses.field(default_factory=lambda: TOOL_DOWN.copy())
    name: str = "custom"

    def __post_init__(self):
        if not (self.t_f > 0 and math.isfinite(self.t_f)):
            raise TrajectoryError(f"t_f must be a finite duration > 0 s, got {self.t_f}")
        for label, eta2 in (("start", self.eta2_start), ("end", self.eta2_end)):
            eta2 = np.asarray(eta2, float)
            if eta2.shape != (3,) or not np.isfinite(eta2).all():
                raise TrajectoryError(f"eta2_{label} must be 3 finite angles, got {eta2}")
        # eta_2 is interpolated linearly in sigma, so its pitch is extreme at an end point.
        for t, eta2 in ((0.0, self.eta2_start), (self.t_f, self.eta2_end)):
            theta = float(np.asarray(eta2)[1])
            if abs(np.cos(theta)) < max(np.sin(np.radians(PITCH_MARGIN_DEG)), PITCH_SINGULARITY_TOL):
                p = self.sample(t)[0][:3]
                raise TrajectoryError(
                    f"pitch theta = {np.degrees(theta):.3f} deg at t = {t:.3f} s, p = {np.round(p, 4)} m "
                    f"is within {PITCH_MARGIN_DEG} deg of +-90 deg, where the Z-Y-X angles are singular")

    def sample(self, t):
        s0, s1 = self.path.s_range
        s, sd, sdd = timing_law(t, self.t_f, s0, s1)
        p, dp, ddp = self.path.point(s)
        sd_, sdd_ = np.asarray(sd)[..., None], np.asarray(sdd)[..., None]
        sigma, sigd, sigdd = timing_law(t, self.t_f, 0.0, 1.0)
        d_eta2 = np.asarray(self.eta2_end, float) - np.asarray(self.eta2_start, float)
        eta2 = np.asarray(self.eta2_start, float) + np.asarray(sigma)[..., None] * d_eta2
        eta = np.concatenate([p, eta2], axis=-1)
        eta_d = np.concatenate([dp * sd_, np.asarray(sigd)[..., None] * d_eta2], axis=-1)
        eta_dd = np.concatenate([ddp * sd_ ** 2 + dp * sdd_, np.asarray(sigdd)[..., None] * d_eta2], axis=-1)
        return eta, eta_d, eta_dd

    def times(self, dt: float = 1e-3) -> np.ndarray:
        n = int(round(self.t_f / dt))
        return np.arange(n + 1) * dt
