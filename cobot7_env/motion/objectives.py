"""Objectives phi(q) for the null-space term of CLIK (eq. 15-17); the gradient drives z0.

Both are importable from :mod:`cobot7_env.motion.clik` as before."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError
from ..model import kinematics as kin
from ..model.params import N_JOINTS, Model
from . import checks


@dataclasses.dataclass(frozen=True)
class JointMidrange:
    """phi(q) = -1/2 sum c_i ((q_i - qbar_i) / (q_iM - q_im))^2, eq. (16)."""

    weights: Sequence[float] | None = None  # c_i, default 1 (docs/model.md#gains)

    def __post_init__(self):
        if self.weights is not None:  # kept as a tuple of 7 floats (comparable, hashable)
            w = self.weights
            if checks._is_real(w):
                w = [float(w)] * N_JOINTS
            w = checks.vector("JointMidrange.weights", w, (N_JOINTS,), "None, a number or 7 finite weights c_i")
            object.__setattr__(self, "weights", tuple(float(x) for x in w))

    def value_and_gradient(self, model: Model, q: np.ndarray, T=None):
        c = np.ones(N_JOINTS) if self.weights is None else np.asarray(self.weights, float)
        rng = model.q_max - model.q_min
        x = (q - model.q_mid) / rng
        return -0.5 * float(np.sum(c * x * x)), -c * x / rng


@dataclasses.dataclass(frozen=True)
class ObstacleDistance:
    """phi(q) = min ||p(q) - o|| - r over points p along the links and obstacle spheres (o, r), eq. (17).

    Points: ``points_per_link`` evenly spaced on each segment O_{k-1} -> O_k of links ``links``
    (1-based), each moving with link k. The hard min switches its active point, which makes z0
    discontinuous and costs the RK4 integration its accuracy; so by default the min is a smooth
    soft-min, -1/beta log sum exp(-beta d), which is within log(n)/beta of it (``beta`` in 1/m;
    None = the hard min of the paper).
    """

    centers: np.ndarray
    radii: np.ndarray
    points_per_link: int = 5
    links: Sequence[int] = (2, 3, 4, 5, 6, 7)
    beta: float | None = 200.0

    def __post_init__(self):
        try:
            c = np.atleast_2d(np.asarray(self.centers, dtype=np.float64))
            r = np.asarray(self.radii, dtype=np.float64)
        except (TypeError, ValueError):
            raise Cobot7TypeError(
                f"ObstacleDistance: centers and radii must be numbers (m), got {self.centers!r}, {self.radii!r}"
            ) from None
        if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0 or not np.isfinite(c).all():
            raise Cobot7ValueError(
                f"ObstacleDistance.centers: expected finite (n, 3) points (m), n >= 1, "
                f"got shape {c.shape}: {np.asarray(self.centers).tolist()}"
            )
        if r.ndim > 1 or (r.ndim == 1 and len(r) not in (1, len(c))) or not (np.isfinite(r).all() and (r >= 0).all()):
            raise Cobot7ValueError(
                f"ObstacleDistance.radii: expected {len(c)} finite radii >= 0 m (or one), got {r.tolist()}"
            )
        checks.count("ObstacleDistance.points_per_link", self.points_per_link)
        links = self.links
        if isinstance(links, (str, bytes)) or not hasattr(links, "__iter__"):
            raise Cobot7TypeError(f"ObstacleDistance.links: expected link numbers in 1..{N_JOINTS}, got {links!r}")
        links = tuple(links)
        if not links or not all(
            isinstance(k, (int, np.integer)) and not isinstance(k, bool) and 1 <= k <= N_JOINTS for k in links
        ):
            raise Cobot7ValueError(f"ObstacleDistance.links: expected link numbers in 1..{N_JOINTS}, got {links!r}")
        if self.beta is not None:
            checks.real(
                "ObstacleDistance.beta",
                self.beta,
                "None or a finite soft-min sharpness > 0 (1/m)",
                low=0.0,
                low_open=True,
            )
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "radii", np.broadcast_to(r, (len(c),)).copy())
        object.__setattr__(self, "links", tuple(int(k) for k in links))

    def link_points(self, T: np.ndarray):
        """Points (n, 3) on the links and the 1-based link each belongs to."""
        s = np.linspace(0.0, 1.0, self.points_per_link)
        pts, owner = [], []
        for k in self.links:
            a, b = T[k - 1, :3, 3], T[k, :3, 3]
            pts.append(a + s[:, None] * (b - a))
            owner += [k] * len(s)
        return np.vstack(pts), np.array(owner)

    def _distances(self, model: Model, q: np.ndarray, T=None):
        T = kin.frames(model, q) if T is None else T
        pts, owner = self.link_points(T)
        diff = pts[:, None, :] - self.centers[None, :, :]
        norm = np.linalg.norm(diff, axis=-1)
        return T, pts, owner, diff, norm, norm - self.radii[None, :]

    def value_and_gradient(self, model: Model, q: np.ndarray, T=None):
        T, pts, owner, diff, norm, dist = self._distances(model, q, T)
        if self.beta is None:
            weights = np.zeros_like(dist)
            weights[np.unravel_index(np.argmin(dist), dist.shape)] = 1.0
            value = float(dist.min())
        else:
            x = -self.beta * dist
            x_max = x.max()
            e = np.exp(x - x_max)
            value = float(-(x_max + np.log(e.sum())) / self.beta)
            weights = e / e.sum()  # d softmin / d dist
        grad = np.zeros(N_JOINTS)
        Jp = kin.point_jacobians(T, pts, owner)[:, :3]
        for i, j in zip(*np.nonzero(weights > 1e-12)):
            grad += weights[i, j] * (diff[i, j] / max(norm[i, j], 1e-12)) @ Jp[i]
        return value, grad

    def min_distance(self, model: Model, q: np.ndarray) -> float:
        """The true (hard) minimum clearance, m."""
        return float(self._distances(model, q)[5].min())
