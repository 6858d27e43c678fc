"""Closed-loop inverse kinematics (CLIK), the paper's eq. (11)-(19), and a one-shot pose -> q solver.

qdot = J_W^+ (eta_d_dot + K (eta_d - eta(q))) + (I - J_W^+ J) z0          eq. (19) as SPEC section 2 reads it
J_W^+ = W^-1 J^T (J W^-1 J^T)^-1                                         eq. (12)
z0 = alpha * sum_k w_k grad phi_k(q)                                     eq. (15), objectives eq. (16), (17)

J is the analytic Jacobian of eq. (10). Beyond the paper, near a singularity the inverse becomes a
damped least-squares one, W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1, with lambda^2 growing from 0 as the
manipulability sqrt(det(J J^T)) falls below a threshold (Nakamura & Hanafusa); each step reports it.

``clik_rate_ref`` is the readable numpy implementation. ``clik_rate`` and ``clik`` run the same law
compiled (csrc/c7clik.c, equal to it to rounding; tests/test_clik_fast.py) whenever the config's
objectives are only JointMidrange, and fall back to ``clik_rate_ref`` otherwise (obstacles).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np

from ..errors import Cobot7ValueError, IKError, TrajectoryError
from ..model import kinematics as kin
from ..model.params import N_JOINTS, Model
from ..model.spec import SPEC

from ..model._core import _c7


# --- objectives for the null-space term ---------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class JointMidrange:
    """phi(q) = -1/2 sum c_i ((q_i - qbar_i) / (q_iM - q_im))^2, eq. (16)."""

    weights: Sequence[float] | None = None  # c_i, default 1 (SPEC section 3)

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
        c = np.atleast_2d(np.asarray(self.centers, float))
        r = np.broadcast_to(np.asarray(self.radii, float), (len(c),)).copy()
        if c.shape[1] != 3 or not np.isfinite(c).all() or not (np.isfinite(r).all() and (r >= 0).all()):
            raise Cobot7ValueError("obstacles: centers must be finite (n, 3) m and radii finite >= 0 m")
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "radii", r)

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
        for i, j in zip(*np.nonzero(weights > 1e-12)):
            Jp = kin.point_jacobian(T, pts[i], upto=int(owner[i]))[:3]
            grad += weights[i, j] * (diff[i, j] / max(norm[i, j], 1e-12)) @ Jp
        return value, grad

    def min_distance(self, model: Model, q: np.ndarray) -> float:
        """The true (hard) minimum clearance, m."""
        return float(self._distances(model, q)[5].min())


# --- the CLIK law --------------------------------------------------------------------------------

@dataclasses.dataclass
class ClikConfig:
    """Gains and options of eq. (19) (defaults: SPEC section 3, data/cobot7.toml [clik])."""

    K: float | np.ndarray = SPEC.clik_K      # feedback gain, scalar or (6,) diagonal, 1/s
    alpha: float = SPEC.clik_alpha           # null-space gain of eq. (15)
    objectives: Sequence[tuple[float, object]] = ((1.0, JointMidrange()),)
    W: np.ndarray | None = None              # (7, 7) SPD weighting of eq. (12); None = I
    dls_threshold: float = SPEC.dls_threshold    # manipulability below which damping starts
    dls_lambda_max: float = SPEC.dls_lambda_max  # damping at manipulability 0
    null_space: bool = True                  # False: eq. (19) without the z0 term

    def __setattr__(self, name, value):
        # Any change drops the packed options of the compiled path (see _fast_opts).
        self.__dict__.pop("_c_opts", None)
        object.__setattr__(self, name, value)

    def __post_init__(self):
        if self.W is not None:
            W = np.asarray(self.W, float)
            if W.shape != (7, 7) or not np.allclose(W, W.T) or np.linalg.eigvalsh(W)[0] <= 0:
                raise Cobot7ValueError("W must be a symmetric positive-definite (7, 7) matrix")
            self.W_inv = np.linalg.inv(W)
        else:
            self.W_inv = None


def z0_term(model: Model, q: np.ndarray, config: ClikConfig, T=None) -> np.ndarray:
    """z0 = alpha * sum w_k grad phi_k (eq. 15)."""
    grad = np.zeros(N_JOINTS)
    for weight, objective in config.objectives:
        grad += weight * objective.value_and_gradient(model, q, T)[1]
    return config.alpha * grad


def pose_error(eta_d: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """eta_d - eta with the angle differences wrapped to (-pi, pi] (SPEC section 2)."""
    e = np.subtract(eta_d, eta, dtype=np.float64)
    e[3:] = kin.wrap_angle(e[3:])
    return e


def _fast_opts(model: Model, config: ClikConfig) -> np.ndarray | None:
    """The option vector of csrc/c7clik.h for (model, config), or None when the compiled path
    does not apply (an objective other than JointMidrange). Packed once and cached on the config
    (any attribute assignment drops it; arrays mutated in place are not seen)."""
    cached = config.__dict__.get("_c_opts")
    if cached is not None and cached[0] is model:
        return cached[1]
    opts = _pack_opts(model, config)
    config.__dict__["_c_opts"] = (model, opts)
    return opts


def _broadcast(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        return np.broadcast_to(np.asarray(value, dtype=np.float64), shape)
    except (TypeError, ValueError):
        raise Cobot7ValueError(f"{name}: expected a number or shape {shape}, got {value!r}") from None


def _pack_opts(model: Model, config: ClikConfig) -> np.ndarray | None:
    opts = None
    if all(type(obj) is JointMidrange for _, obj in config.objectives):
        c = np.zeros(N_JOINTS)
        for weight, obj in config.objectives:
            cw = np.ones(N_JOINTS) if obj.weights is None else obj.weights
            c = c + weight * _broadcast(cw, (N_JOINTS,), "JointMidrange.weights")
        opts = np.zeros(_c7.CLIK_NOPTS)
        opts[_c7.CLIK_K:_c7.CLIK_K + 6] = _broadcast(config.K, (6,), "ClikConfig.K")
        opts[_c7.CLIK_ALPHA] = config.alpha
        opts[_c7.CLIK_C:_c7.CLIK_C + N_JOINTS] = c
        opts[_c7.CLIK_QMIN:_c7.CLIK_QMIN + N_JOINTS] = model.q_min
        opts[_c7.CLIK_QMAX:_c7.CLIK_QMAX + N_JOINTS] = model.q_max
        opts[_c7.CLIK_NULL] = 1.0 if config.null_space else 0.0
        opts[_c7.CLIK_DLS_W0] = config.dls_threshold
        opts[_c7.CLIK_DLS_LAM] = config.dls_lambda_max
        if config.W_inv is not None:
            opts[_c7.CLIK_HAS_W] = 1.0
            opts[_c7.CLIK_WINV:_c7.CLIK_WINV + N_JOINTS * N_JOINTS] = np.ravel(config.W_inv)
        opts.setflags(write=False)
    return opts


def _as_f64(x) -> np.ndarray:
    """The buffers the compiled step reads: C-contiguous float64 (a no-op for such arrays)."""
    return np.ascontiguousarray(x, dtype=np.float64)


def clik_rate(model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray,
              config: ClikConfig) -> tuple[np.ndarray, float]:
    """qdot of eq. (19) and the DLS damping lambda^2 used (0 away from singularities).

    Compiled (csrc/c7clik.c) when the objectives are only JointMidrange, else clik_rate_ref."""
    opts = _fast_opts(model, config)
    if opts is None:
        return clik_rate_ref(model, q, eta_d, eta_d_dot, config)
    qdot = np.empty(N_JOINTS)
    params = model.c_params()
    try:
        lam2 = _c7.clik_rate(params, opts, _as_f64(q), _as_f64(eta_d), _as_f64(eta_d_dot), qdot)
    except _c7.SingularOrientationError as exc:
        raise kin.SingularOrientationError(str(exc)) from None
    return qdot, lam2


def clik_rate_ref(model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray,
                  config: ClikConfig) -> tuple[np.ndarray, float]:
    """qdot of eq. (19) and the DLS damping lambda^2 used: the readable numpy implementation."""
    T = kin.frames(model, q)  # numpy, eq. (2): independent of the compiled path
    T7 = T[N_JOINTS]
    J = kin.point_jacobian(T, T7[:3, 3])
    JA, eta2 = kin.analytic_jacobian_from(T7, J)  # eq. (10)
    eta = np.concatenate([T7[:3, 3], eta2])
    v = eta_d_dot + np.multiply(config.K, pose_error(eta_d, eta))
    z0 = z0_term(model, q, config, T) if config.null_space and config.alpha != 0 else np.zeros(N_JOINTS)
    JWi = JA if config.W_inv is None else JA @ config.W_inv  # J W^-1
    A = JWi @ JA.T
    w = math.sqrt(max(np.linalg.det(A if config.W_inv is None else JA @ JA.T), 0.0))
    lam2 = 0.0
    if w < config.dls_threshold:
        lam2 = config.dls_lambda_max ** 2 * (1.0 - w / config.dls_threshold) ** 2
        A = A + lam2 * np.eye(6)
    # J+ v + (I - J+ J) z0 = z0 + J+ (v - J z0): one solve instead of forming J+.
    return z0 + JWi.T @ np.linalg.solve(A, v - JA @ z0), lam2


def clik_rk4_step_ref(model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray,
                      config: ClikConfig, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`clik_rk4_step` in numpy: classical RK4 stages of :func:`clik_rate_ref` (the
    specification the compiled step is tested against)."""
    q = np.asarray(q, dtype=np.float64)
    E, V = np.asarray(eta_d, dtype=np.float64), np.asarray(eta_d_dot, dtype=np.float64)
    k1, lam2 = clik_rate_ref(model, q, E[0], V[0], config)
    k2 = clik_rate_ref(model, q + 0.5 * dt * k1, E[1], V[1], config)[0]
    k3 = clik_rate_ref(model, q + 0.5 * dt * k2, E[1], V[1], config)[0]
    k4 = clik_rate_ref(model, q + dt * k3, E[2], V[2], config)[0]
    return q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), k1, lam2


def clik_rk4_step(model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray,
                  config: ClikConfig, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """One classical RK4 step of eq. (19) of length ``dt`` from ``q`` (one controller tick).

    ``eta_d``, ``eta_d_dot`` (3, 6): the reference at t, t + dt/2 and t + dt. Returns q(t + dt) and
    the rate and DLS damping at the start, (q_next, qdot(t), lambda^2(t)). Compiled under the same
    condition as clik_rate, else RK4 of clik_rate_ref.
    """
    opts = _fast_opts(model, config)
    if opts is None:
        return clik_rk4_step_ref(model, q, eta_d, eta_d_dot, config, dt)
    q_next, qdot = np.empty(N_JOINTS), np.empty(N_JOINTS)
    params = model.c_params()
    try:
        lam2 = _c7.clik_rk4_step(params, opts, _as_f64(q), _as_f64(eta_d), _as_f64(eta_d_dot),
                                 float(dt), q_next, qdot)
    except _c7.SingularOrientationError as exc:
        raise kin.SingularOrientationError(str(exc)) from None
    return q_next, qdot, lam2


@dataclasses.dataclass
class ClikResult:
    t: np.ndarray          # (n,) s
    q: np.ndarray          # (n, 7) rad
    qd: np.ndarray         # (n, 7) rad/s
    qdd: np.ndarray        # (n, 7) rad/s^2
    eta_d: np.ndarray      # (n, 6) desired pose
    eta: np.ndarray        # (n, 6) achieved pose
    dls_lambda2: np.ndarray  # (n,) damping used (0 = plain pseudoinverse)

    @property
    def dls_active(self) -> bool:
        return bool(np.any(self.dls_lambda2 > 0))


def clik(model: Model, trajectory, q0, config: ClikConfig | None = None, dt: float = 1e-3,
         progress: Callable[[float], None] | None = None, check_limits: bool = True) -> ClikResult:
    """Integrate eq. (19) with RK4 at ``dt`` along ``trajectory`` (eq. 18) from ``q0``.

    Raises IKError if a joint leaves its limits (unless ``check_limits`` is False) or the solution
    diverges, naming the time and the point.
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise Cobot7ValueError(f"dt must be > 0 s, got {dt}")
    config = config or ClikConfig()
    q = kin.check_q(q0, "q0").copy()
    check_workspace(model, trajectory)
    t = trajectory.times(dt)
    eta_d, eta_d_dot, _ = trajectory.sample(t)
    half = trajectory.sample(t[:-1] + dt / 2)
    n = len(t)
    Q = np.empty((n, N_JOINTS))
    QD = np.empty((n, N_JOINTS))
    lam = np.zeros(n)
    # The reference at t, t + dt/2, t + dt for every step, (n - 1, 3, 6).
    E3 = np.ascontiguousarray(np.stack([eta_d[:-1], half[0], eta_d[1:]], axis=1))
    V3 = np.ascontiguousarray(np.stack([eta_d_dot[:-1], half[1], eta_d_dot[1:]], axis=1))
    opts = _fast_opts(model, config)
    params = model.c_params()
    for k in range(n):
        Q[k] = q
        if k == n - 1:
            QD[k], lam[k] = clik_rate(model, q, eta_d[k], eta_d_dot[k], config)
            break
        if opts is not None:  # compiled step, writing the rate straight into QD[k]
            q_next = np.empty(N_JOINTS)
            try:
                lam[k] = _c7.clik_rk4_step(params, opts, q, E3[k], V3[k], dt, q_next, QD[k])
            except _c7.SingularOrientationError as exc:
                raise kin.SingularOrientationError(str(exc)) from None
            q = q_next
        else:
            q, QD[k], lam[k] = clik_rk4_step(model, q, E3[k], V3[k], config, dt)
        if not np.isfinite(q).all():
            raise IKError(f"CLIK diverged at t = {t[k + 1]:.3f} s, p_d = {np.round(eta_d[k + 1, :3], 4)} m")
        if check_limits and (np.any(q < model.q_min) or np.any(q > model.q_max)):
            j = int(np.argmax(np.maximum(model.q_min - q, q - model.q_max)))
            raise IKError(f"joint {j + 1} left its limits ({np.degrees(q[j]):.2f} deg outside "
                          f"[{np.degrees(model.q_min[j]):.0f}, {np.degrees(model.q_max[j]):.0f}] deg) at "
                          f"t = {t[k + 1]:.3f} s, p_d = {np.round(eta_d[k + 1, :3], 4)} m")
        if progress is not None and k % 500 == 0:
            progress(t[k] / trajectory.t_f)
    eta = kin.pose_vector(kin.fk(model, Q))
    qdd = np.gradient(QD, dt, axis=0, edge_order=2)
    return ClikResult(t, Q, QD, qdd, eta_d, eta, lam)


# --- one-shot pose -> q ------------------------------------------------------------------------

def reach_radius(model: Model) -> float:
    """An upper bound on |E - O_1| over all q: the sum of the link offsets after joint 1."""
    return float(np.sum(model.d[1:]) + np.sum(np.abs(model.a)))


def check_workspace(model: Model, trajectory, dt: float = 0.01) -> None:
    """Raise TrajectoryError naming the first time and point that lie beyond the arm's reach."""
    t = trajectory.times(dt)
    p = trajectory.sample(t)[0][:, :3]
    dist = np.linalg.norm(p - np.array([0.0, 0.0, model.d[0]]), axis=1)
    bad = np.flatnonzero(dist > reach_radius(model))
    if bad.size:
        k = bad[0]
        raise TrajectoryError(f"the path leaves the reachable workspace at t = {t[k]:.3f} s, "
                              f"p = {np.round(p[k], 4)} m ({dist[k]:.3f} m from the shoulder, reach "
                              f"{reach_radius(model):.3f} m)")


def solve_ik(model: Model, position, eta2, q_seed, tol: float = 1e-12, max_iter: int = 200,
             limit_margin: float = 1e-3) -> np.ndarray:
    """q with fk(q) = (position, R(eta2)) inside the joint limits, found from ``q_seed`` by damped
    Newton steps on the same analytic-Jacobian machinery (minimum-norm steps stay near the seed).

    Raises IKError naming the target when it is out of reach or no in-limit solution is found.
    """
    p = np.asarray(position, float)
    eta2 = np.asarray(eta2, float)
    if p.shape != (3,) or not np.isfinite(p).all() or eta2.shape != (3,) or not np.isfinite(eta2).all():
        raise Cobot7ValueError(f"target must be a finite position (3,) and eta_2 (3,), got {p}, {eta2}")
    if abs(math.cos(eta2[1])) < kin.PITCH_SINGULARITY_TOL:
        raise kin.SingularOrientationError(f"target pitch {math.degrees(eta2[1]):.4f} deg is at +-90 deg")
    shoulder = np.array([0.0, 0.0, model.d[0]])
    if np.linalg.norm(p - shoulder) > reach_radius(model):
        raise IKError(f"target p = {np.round(p, 4)} m is {np.linalg.norm(p - shoulder):.3f} m from the "
                      f"shoulder, beyond the arm's reach of {reach_radius(model):.3f} m")
    lo, hi = model.q_min + limit_margin, model.q_max - limit_margin
    q = np.clip(kin.check_q(q_seed, "q_seed"), lo, hi)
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
    raise IKError(f"no in-limit IK solution for p = {np.round(p, 4)} m, eta_2 = {np.round(eta2, 4)} rad "
                  f"from this seed (pose error {err:.2e} after {max_iter} iterations): out of reach")
