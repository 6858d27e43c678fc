"""Cartesian reference trajectories: the timing law of eq. (26), lines, circular arcs, and the
RPY interpolation after eq. (26). The paper's two cases are in :mod:`cobot7_env.motion.cases`.

Every path is checked when it is built: a :class:`Line` or :class:`Arc` needs finite geometry, and a
:class:`Trajectory` refuses (TrajectoryError naming the first bad time and point) a path whose pitch
comes within PITCH_MARGIN_DEG of +-90 deg anywhere along it, or that leaves the default arm's reach
sphere (:func:`spec_workspace`) or goes below the floor z = FLOOR_Z_M of the base frame. The check
is vectorised: CHECK_SAMPLES times plus the parameters where z, the distance from the shoulder and
the pitch are extreme, so it is exact for lines and arcs and costs well under a millisecond.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from ..errors import Cobot7TypeError, TrajectoryError
from ..model._core import _c7
from . import checks
from .workspace import FLOOR_Z_M, PITCH_COS_MIN, PITCH_MARGIN_DEG, check_samples, spec_workspace  # noqa: F401  (their home before workspace.py)

#: Times (evenly spaced over [0, t_f]) at which a Trajectory is checked, besides its extreme points.
CHECK_SAMPLES = 201
#: Largest |sweep| of an arc, rad (a full circle).
MAX_SWEEP = 2 * np.pi
#: Tool pointing down (docs/model.md#cases): R = Rz(0) Ry(0) Rx(pi).
TOOL_DOWN = np.array([0.0, 0.0, np.pi])


def timing_law(t, t_f: float, s_i: float = 0.0, s_f: float = 1.0):
    """s(t), s'(t), s''(t) of eq. (26); held at s_f (at rest) for t > t_f, at s_i for t < 0.

    s(t) = s_i + (s_f - s_i)/pi (pi t/t_f - 1/2 sin(2 pi t/t_f)), zero velocity at both ends.
    """
    t, t_f, s_i, s_f = _timing_args(t, t_f, s_i, s_f)
    return _timed(_phase(t, t_f), t_f, s_i, s_f)


def _timing_args(t, t_f, s_i, s_f) -> tuple:
    """:func:`timing_law`'s arguments checked, in its order: (t, t_f, s_i, s_f)."""
    t_f = checks.duration("t_f", t_f, error=TrajectoryError)
    s_i, s_f = checks.real("s_i", s_i), checks.real("s_f", s_f)
    return checks.times("t", t), t_f, s_i, s_f


def _phase(t, t_f: float) -> tuple:
    """What eq. (26) at times t shares between ranges (s_i, s_f): whether t is inside [0, t_f],
    w = 2 pi / t_f, and the shapes of s, s' and s'' (each sine and cosine computed once)."""
    tc = np.clip(t, 0.0, t_f)
    moving = (t >= 0) & (t <= t_f)
    w = 2 * np.pi / t_f
    sin_wt = np.sin(w * tc)
    return moving, w, np.pi * tc / t_f - 0.5 * sin_wt, 1 - np.cos(w * tc), sin_wt


def _timed(phase: tuple, t_f: float, s_i: float, s_f: float):
    """s, s', s'' of eq. (26) from s_i to s_f, from :func:`_phase` (timing_law's operations)."""
    moving, w, shape, rate, accel = phase
    ds = s_f - s_i
    s = s_i + ds / np.pi * shape
    sd = np.where(moving, ds / t_f * rate, 0.0)
    sdd = np.where(moving, ds / t_f * w * accel, 0.0)
    return s, sd, sdd


def _sigma(tau):
    """The normalised timing law sigma(t / t_f) of eq. (26), 0 -> 1."""
    return tau - 0.5 / np.pi * np.sin(2 * np.pi * tau)


def _angles_between(phis, s0: float, s1: float) -> list[float]:
    """The angles phi + k pi (k integer) for each phi that lie between s0 and s1."""
    lo, hi = min(s0, s1), max(s0, s1)
    return [
        phi + k * math.pi
        for phi in phis
        for k in range(math.ceil((lo - phi) / math.pi), math.floor((hi - phi) / math.pi) + 1)
    ]


@dataclasses.dataclass(frozen=True)
class Line:
    """p(s) = A + s (B - A), s in [0, 1] (m, base frame). A = B is a stationary target."""

    start: np.ndarray
    end: np.ndarray
    s_range = (0.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "start", checks.vector("Line start", self.start, error=TrajectoryError))
        object.__setattr__(self, "end", checks.vector("Line end", self.end, error=TrajectoryError))

    def point(self, s):
        s = np.asarray(s, dtype=np.float64)[..., None]
        d = self.end - self.start
        return self.start + s * d, np.broadcast_to(d, s.shape[:-1] + (3,)), np.zeros(s.shape[:-1] + (3,))

    def extreme_s(self, origin: np.ndarray) -> list[float]:
        """Parameters, besides the ends, where z or the distance from ``origin`` is extreme: none."""
        return []


@dataclasses.dataclass(frozen=True)
class Arc:
    """p(s) = C + R (cos s e1 + sin s u), s from ``start_angle`` to ``start_angle + sweep`` (rad).

    ``e1`` and ``u`` are orthonormal and span the arc's plane; 0 < |sweep| <= 2 pi.
    """

    center: np.ndarray
    radius: float
    e1: np.ndarray
    u: np.ndarray
    start_angle: float = 0.0
    sweep: float = np.pi

    def __post_init__(self):
        err = TrajectoryError
        set_ = functools.partial(object.__setattr__, self)
        set_("center", checks.vector("arc center", self.center, error=err))
        set_(
            "radius", checks.real("arc radius", self.radius, "a finite radius > 0 m", error=err, low=0.0, low_open=True)
        )
        set_("e1", checks.vector("arc axis e1", self.e1, what="a unit vector (3,)", error=err))
        set_("u", checks.vector("arc axis u", self.u, what="a unit vector (3,)", error=err))
        set_("start_angle", checks.real("arc start_angle", self.start_angle, "a finite angle (rad)", error=err))
        set_(
            "sweep",
            checks.real(
                "arc sweep",
                self.sweep,
                "an angle with 0 < |sweep| <= 2 pi rad",
                error=err,
                low=-MAX_SWEEP,
                high=MAX_SWEEP,
            ),
        )
        if self.sweep == 0.0:
            raise TrajectoryError(
                "arc sweep: expected an angle with 0 < |sweep| <= 2 pi rad, got 0.0 "
                "(a zero-length arc; use Line(p, p) for a stationary target)"
            )
        if self.start_angle + self.sweep == self.start_angle:  # s_range would be empty in floats
            raise TrajectoryError(
                f"arc sweep: expected an angle with 0 < |sweep| <= 2 pi rad that changes "
                f"start_angle, got sweep = {self.sweep!r} at start_angle = {self.start_angle!r} "
                "(start_angle + sweep == start_angle: a zero-length arc)"
            )
        e1, u = self.e1, self.u
        if abs(np.linalg.norm(e1) - 1) > 1e-9 or abs(np.linalg.norm(u) - 1) > 1e-9 or abs(e1 @ u) > 1e-9:
            raise TrajectoryError(
                f"arc axes e1 and u must be orthonormal, got e1 = {e1.tolist()}, "
                f"u = {u.tolist()} (|e1| = {np.linalg.norm(e1):.6g}, |u| = "
                f"{np.linalg.norm(u):.6g}, e1.u = {e1 @ u:.3g})"
            )

    @classmethod
    def from_plane(
        cls, center, radius: float, normal, start_angle: float = 0.0, sweep: float = np.pi, reference=None
    ) -> Arc:
        """An arc in the plane through ``center`` with unit ``normal``; angle 0 points along
        ``reference`` projected into the plane (default: the base x axis, or y if x is normal)."""
        n = checks.vector("arc plane normal", normal, what="a nonzero vector (3,)", error=TrajectoryError)
        if not np.linalg.norm(n) > 0:
            raise TrajectoryError(f"arc plane normal: expected a nonzero vector (3,), got {n.tolist()}")
        n = n / np.linalg.norm(n)
        if reference is None:
            ref = np.array([1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        else:
            ref = checks.vector("arc reference", reference, what="a direction (3,)", error=TrajectoryError)
        e1 = ref - (ref @ n) * n
        if not np.linalg.norm(e1) >= 1e-9 * max(float(np.linalg.norm(ref)), 1e-300):
            raise TrajectoryError(
                f"arc reference: the direction {ref.tolist()} is parallel to the plane "
                f"normal {n.tolist()} (or zero); expected one with a part in the plane"
            )
        e1 = e1 / np.linalg.norm(e1)
        return cls(center, radius, e1, np.cross(n, e1), start_angle, sweep)

    @property
    def s_range(self) -> tuple[float, float]:
        return (self.start_angle, self.start_angle + self.sweep)

    def point(self, s):
        s = np.asarray(s, dtype=np.float64)[..., None]
        c, sn = np.cos(s), np.sin(s)
        e1, u, R = self.e1, self.u, self.radius
        r = c * e1 + sn * u  # the unit radius vector, of p and of ddp
        p = self.center + R * r
        dp = R * (-sn * e1 + c * u)
        ddp = -R * r
        return p, dp, ddp

    def extreme_s(self, origin: np.ndarray) -> list[float]:
        """Parameters inside the arc where z or the distance from ``origin`` is extreme: both are
        a + b cos s + c sin s on a circle, extreme at atan2(c, b) + k pi."""
        w = self.center - origin
        phis = (math.atan2(self.u[2], self.e1[2]), math.atan2(w @ self.u, w @ self.e1))
        return _angles_between(phis, *self.s_range)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A path timed by eq. (26) with the RPY interpolation after eq. (26).

    ``sample(t)`` returns eta = [p; eta_2], its first and second time derivatives, each (6,)
    (or (N, 6) for an array t): p in m (base frame), eta_2 = [psi, theta, phi] in rad.
    Building one checks the whole path (module docstring) and raises TrajectoryError naming the
    first bad time and point.
    """

    path: Line | Arc
    t_f: float
    eta2_start: np.ndarray = dataclasses.field(default_factory=TOOL_DOWN.copy)
    eta2_end: np.ndarray = dataclasses.field(default_factory=TOOL_DOWN.copy)
    name: str = "custom"

    def __post_init__(self):
        if not isinstance(self.path, (Line, Arc)):
            raise Cobot7TypeError(f"path: expected a Line or an Arc, got {self.path!r} ({type(self.path).__name__})")
        set_ = functools.partial(object.__setattr__, self)
        set_("t_f", checks.duration("t_f", self.t_f, error=TrajectoryError))
        for label in ("eta2_start", "eta2_end"):
            set_(
                label,
                checks.vector(
                    label, getattr(self, label), what="3 finite angles [psi, theta, phi] (rad)", error=TrajectoryError
                ),
            )
        if not isinstance(self.name, str):
            raise Cobot7TypeError(f"name: expected a str, got {self.name!r} ({type(self.name).__name__})")
        self._check_path()

    def _check_path(self) -> None:
        """The whole path against the pitch singularity, the floor and the default arm's reach: at
        CHECK_SAMPLES times and where z, the distance from the shoulder or the pitch is extreme."""
        t_grid = np.linspace(0.0, self.t_f, CHECK_SAMPLES)
        sig_grid = _sigma(t_grid / self.t_f)
        s0, s1 = self.path.s_range
        centre, reach = spec_workspace()
        extra = [(s - s0) / (s1 - s0) for s in self.path.extreme_s(centre)]
        th0, dth = float(self.eta2_start[1]), float(self.eta2_end[1] - self.eta2_start[1])
        if dth != 0.0:  # theta is linear in sigma: its closest approach to each +-90 deg inside
            extra += [(a - th0) / dth for a in _angles_between([math.pi / 2], th0, th0 + dth)]
        sig_extra = np.clip(np.array(extra, dtype=np.float64), 0.0, 1.0)
        sig = np.concatenate([sig_grid, sig_extra])
        t = np.concatenate([t_grid, np.interp(sig_extra, sig_grid, t_grid)])
        order = np.argsort(t, kind="stable")
        sig, t = sig[order], t[order]
        p = self.path.point(s0 + sig * (s1 - s0))[0]
        eta2 = self.eta2_start + sig[:, None] * (self.eta2_end - self.eta2_start)
        check_samples(t, np.concatenate([p, eta2], axis=1), centre, reach)

    def sample(self, t):
        # timing_law's checks, then the compiled twin of _sample (csrc/c7ctrl.c c7_path_sample,
        # the same operations: the same bits), or _sample itself for a path the C checks refuse
        t, t_f, s0, s1 = _timing_args(t, self.t_f, *self.path.s_range)
        eta, eta_d, eta_dd = np.empty(t.shape + (6,)), np.empty(t.shape + (6,)), np.empty(t.shape + (6,))
        if _c7.path_sample(self._c_path(), np.ascontiguousarray(t), eta, eta_d, eta_dd, t.size) == 0:
            return eta, eta_d, eta_dd
        return self._sample(t, t_f, s0, s1)

    def _c_path(self) -> np.ndarray:
        """The path packed for csrc/_c7hot.c (struct c7_path of c7ctrl.h), computed once."""
        packed = self.__dict__.get("_c_packed")
        if packed is None:
            path: Any = self.path  # a Line or an Arc, told apart by `line`
            line = isinstance(path, Line)
            zero = np.zeros(3)
            packed = np.concatenate(
                [
                    [1.0 if line else 2.0],
                    path.start if line else zero,
                    path.end if line else zero,
                    zero if line else path.center,
                    [0.0 if line else path.radius],
                    zero if line else path.e1,
                    zero if line else path.u,
                    path.s_range,
                    [self.t_f],
                    self.eta2_start,
                    self.eta2_end,
                ]
            ).astype(np.float64)
            packed.setflags(write=False)
            object.__setattr__(self, "_c_packed", packed)  # frozen: a cache beside the fields
        return packed

    def _sample(self, t: np.ndarray, t_f: float, s0: float, s1: float):
        """:meth:`sample` in numpy (the reference of c7_path_sample): timing_law's two ranges,
        the path's and the RPY interpolation's 0 -> 1, from one _phase."""
        phase = _phase(t, t_f)
        s, sd, sdd = _timed(phase, t_f, s0, s1)
        p, dp, ddp = self.path.point(s)
        sd_, sdd_ = np.asarray(sd)[..., None], np.asarray(sdd)[..., None]
        sigma, sigd, sigdd = _timed(phase, t_f, 0.0, 1.0)
        d_eta2 = self.eta2_end - self.eta2_start
        eta2 = self.eta2_start + np.asarray(sigma)[..., None] * d_eta2
        eta = np.concatenate([p, eta2], axis=-1)
        eta_d = np.concatenate([dp * sd_, np.asarray(sigd)[..., None] * d_eta2], axis=-1)
        eta_dd = np.concatenate([ddp * sd_**2 + dp * sdd_, np.asarray(sigdd)[..., None] * d_eta2], axis=-1)
        return eta, eta_d, eta_dd

    def times(self, dt: float = 1e-3) -> np.ndarray:
        """0, dt, 2 dt, ... n dt with n = round(t_f / dt) >= 1."""
        dt = checks.duration("dt", dt)
        n = int(round(self.t_f / dt))
        if n < 1:
            raise TrajectoryError(f"dt: expected a step of at most t_f = {self.t_f:g} s, got {dt:g} s")
        return np.arange(n + 1) * dt
