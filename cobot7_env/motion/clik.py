"""Closed-loop inverse kinematics (CLIK), the paper's eq. (11)-(19), and a one-shot pose -> q solver.

qdot = J_W^+ (eta_d_dot + K (eta_d - eta(q))) + (I - J_W^+ J) z0     eq. (19), docs/model.md#equations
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
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, IKError, SingularOrientationError, TrajectoryError  # noqa: F401  (re-exported: callers catch them from here)
from ..model import kinematics as kin
from ..model._core import _c7
from ..model.params import N_JOINTS, Model
from ..model.spec import SPEC
from . import checks
from .clik_checks import _check_limits, _check_tracking, _first_failure
from .objectives import JointMidrange, ObstacleDistance  # noqa: F401  (their home before objectives.py)
from .workspace import check_samples, check_workspace, reach_radius, shoulder  # noqa: F401  (their home before workspace.py)

#: Default bounds on CLIK's tracking error |p_d - p| (m) and angle(R_d, R) (rad): far above the
#: ~1e-11 m of the paper's paths at 1 ms, far below anything a user would call following the path.
POSITION_TOL_M = 1e-6
ORIENTATION_TOL_RAD = 1e-5


# --- the CLIK law --------------------------------------------------------------------------------


@dataclasses.dataclass
class ClikConfig:
    """Gains and options of eq. (19) (defaults: docs/model.md#gains, data/cobot7.toml [clik])."""

    K: float | np.ndarray = SPEC.clik_K  # feedback gain, scalar or (6,) diagonal, 1/s
    alpha: float = SPEC.clik_alpha  # null-space gain of eq. (15)
    objectives: Sequence[tuple[float, Any]] = ((1.0, JointMidrange()),)  # (weight, objective) pairs
    W: np.ndarray | None = None  # (7, 7) SPD weighting of eq. (12); None = I
    dls_threshold: float = SPEC.dls_threshold  # manipulability below which damping starts
    dls_lambda_max: float = SPEC.dls_lambda_max  # damping at manipulability 0
    null_space: bool = True  # False: eq. (19) without the z0 term

    def __setattr__(self, name, value):
        # Any change drops the packed options of the compiled path (see _fast_opts).
        self.__dict__.pop("_c_opts", None)
        object.__setattr__(self, name, value)

    def __post_init__(self):
        K = np.asarray(self.K, dtype=np.float64) if not isinstance(self.K, (str, bytes, bool)) else None
        if K is None or K.shape not in ((), (6,)) or not np.isfinite(K).all() or not (K >= 0).all():
            raise Cobot7ValueError(f"ClikConfig.K: expected a finite gain >= 0 (1/s), a number or (6,), got {self.K!r}")
        self.K = float(K) if K.shape == () else K
        self.alpha = checks.real("ClikConfig.alpha", self.alpha, "a finite null-space gain")
        self.objectives = _check_objectives(self.objectives)
        self.dls_threshold = checks.real(
            "ClikConfig.dls_threshold", self.dls_threshold, "a finite manipulability >= 0", low=0.0
        )
        self.dls_lambda_max = checks.real(
            "ClikConfig.dls_lambda_max", self.dls_lambda_max, "a finite damping >= 0", low=0.0
        )
        if not isinstance(self.null_space, (bool, np.bool_)):
            raise Cobot7TypeError(f"ClikConfig.null_space: expected True or False, got {self.null_space!r}")
        self.W_inv = None if self.W is None else np.linalg.inv(_check_W(self.W))


def _check_W(W) -> np.ndarray:
    try:
        W = np.asarray(W, dtype=np.float64)
    except (TypeError, ValueError):
        W = None
    if (
        W is None
        or W.shape != (7, 7)
        or not np.isfinite(W).all()
        or not np.allclose(W, W.T)
        or np.linalg.eigvalsh(W)[0] <= 0
    ):
        raise Cobot7ValueError(
            f"ClikConfig.W: expected None or a symmetric positive-definite (7, 7) "
            f"matrix, got {W.tolist() if W is not None else W!r}"
        )
    return W


def _check_objectives(objectives) -> tuple:
    """A tuple of (finite weight, objective with value_and_gradient) pairs."""
    try:
        pairs = tuple(tuple(pair) for pair in objectives)
    except TypeError:
        raise Cobot7TypeError(
            f"ClikConfig.objectives: expected (weight, objective) pairs, got {objectives!r}"
        ) from None
    for i, pair in enumerate(pairs):
        if len(pair) != 2 or not callable(getattr(pair[1], "value_and_gradient", None)):
            raise Cobot7TypeError(
                f"ClikConfig.objectives[{i}]: expected a (weight, objective) pair with a "
                f"value_and_gradient method (JointMidrange, ObstacleDistance), got {pair!r}"
            )
        checks.real(f"ClikConfig.objectives[{i}] weight", pair[0], "a finite weight")
    return tuple((float(w), obj) for w, obj in pairs)


def z0_term(model: Model, q: np.ndarray, config: ClikConfig, T=None) -> np.ndarray:
    """z0 = alpha * sum w_k grad phi_k (eq. 15)."""
    grad = np.zeros(N_JOINTS)
    for weight, objective in config.objectives:
        grad += weight * objective.value_and_gradient(model, q, T)[1]
    return config.alpha * grad


def pose_error(eta_d: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """eta_d - eta with the angle differences wrapped to (-pi, pi] (docs/model.md#equations)."""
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
        opts[_c7.CLIK_K : _c7.CLIK_K + 6] = _broadcast(config.K, (6,), "ClikConfig.K")
        opts[_c7.CLIK_ALPHA] = config.alpha
        opts[_c7.CLIK_C : _c7.CLIK_C + N_JOINTS] = c
        opts[_c7.CLIK_QMIN : _c7.CLIK_QMIN + N_JOINTS] = model.q_min
        opts[_c7.CLIK_QMAX : _c7.CLIK_QMAX + N_JOINTS] = model.q_max
        opts[_c7.CLIK_NULL] = 1.0 if config.null_space else 0.0
        opts[_c7.CLIK_DLS_W0] = config.dls_threshold
        opts[_c7.CLIK_DLS_LAM] = config.dls_lambda_max
        if config.W_inv is not None:
            opts[_c7.CLIK_HAS_W] = 1.0
            opts[_c7.CLIK_WINV : _c7.CLIK_WINV + N_JOINTS * N_JOINTS] = np.ravel(config.W_inv)
        opts.setflags(write=False)
    return opts


def _as_f64(x) -> np.ndarray:
    """The buffers the compiled step reads: C-contiguous float64 (a no-op for such arrays)."""
    return np.ascontiguousarray(x, dtype=np.float64)


def clik_rate(
    model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray, config: ClikConfig
) -> tuple[np.ndarray, float]:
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


def clik_rate_ref(
    model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray, config: ClikConfig
) -> tuple[np.ndarray, float]:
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
        lam2 = config.dls_lambda_max**2 * (1.0 - w / config.dls_threshold) ** 2
        A = A + lam2 * np.eye(6)
    # J+ v + (I - J+ J) z0 = z0 + J+ (v - J z0): one solve instead of forming J+.
    return z0 + JWi.T @ np.linalg.solve(A, v - JA @ z0), lam2


def clik_rk4_step_ref(
    model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray, config: ClikConfig, dt: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`clik_rk4_step` in numpy: classical RK4 stages of :func:`clik_rate_ref` (the
    specification the compiled step is tested against)."""
    q = np.asarray(q, dtype=np.float64)
    E, V = np.asarray(eta_d, dtype=np.float64), np.asarray(eta_d_dot, dtype=np.float64)
    k1, lam2 = clik_rate_ref(model, q, E[0], V[0], config)
    k2 = clik_rate_ref(model, q + 0.5 * dt * k1, E[1], V[1], config)[0]
    k3 = clik_rate_ref(model, q + 0.5 * dt * k2, E[1], V[1], config)[0]
    k4 = clik_rate_ref(model, q + dt * k3, E[2], V[2], config)[0]
    return q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), k1, lam2


def clik_rk4_step(
    model: Model, q: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray, config: ClikConfig, dt: float
) -> tuple[np.ndarray, np.ndarray, float]:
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
        lam2 = _c7.clik_rk4_step(params, opts, _as_f64(q), _as_f64(eta_d), _as_f64(eta_d_dot), float(dt), q_next, qdot)
    except _c7.SingularOrientationError as exc:
        raise kin.SingularOrientationError(str(exc)) from None
    return q_next, qdot, lam2


@dataclasses.dataclass
class ClikResult:
    t: np.ndarray  # (n,) s
    q: np.ndarray  # (n, 7) rad
    qd: np.ndarray  # (n, 7) rad/s
    qdd: np.ndarray  # (n, 7) rad/s^2
    eta_d: np.ndarray  # (n, 6) desired pose
    eta: np.ndarray  # (n, 6) achieved pose
    dls_lambda2: np.ndarray  # (n,) damping used (0 = plain pseudoinverse)

    @property
    def dls_active(self) -> bool:
        return bool(np.any(self.dls_lambda2 > 0))


def clik(
    model: Model,
    trajectory,
    q0,
    config: ClikConfig | None = None,
    dt: float = 1e-3,
    progress: Callable[[float], None] | None = None,
    check_limits: bool = True,
    position_tol: float = POSITION_TOL_M,
    orientation_tol: float = ORIENTATION_TOL_RAD,
) -> ClikResult:
    """Integrate eq. (19) with RK4 at ``dt`` along ``trajectory`` (eq. 18) from ``q0``.

    The arguments are checked first (Cobot7ValueError / Cobot7TypeError naming the one at fault),
    and the reference at every step against the workspace (TrajectoryError naming the time and the
    point). Raises IKError, naming the time and the point, if a joint is outside its limits at t = 0
    or leaves them (unless ``check_limits`` is False), if the solution diverges, or if the tracking
    error exceeds ``position_tol`` (m) or ``orientation_tol`` (rad; math.inf turns a check off).
    """
    config, q, dt = _check_clik_args(model, trajectory, q0, config, dt, progress, check_limits)
    position_tol = _tolerance("position_tol", position_tol, "m")
    orientation_tol = _tolerance("orientation_tol", orientation_tol, "rad")
    t, eta_d, eta_d_dot, E3, V3 = _reference(model, trajectory, dt)
    if check_limits:
        _check_limits(model, q, "q0: ", 0.0, eta_d[0])
    Q, QD, lam = _integrate(model, config, q, t, eta_d, eta_d_dot, E3, V3, dt, progress, check_limits, trajectory.t_f)
    T7 = kin.fk(model, Q)
    eta = kin.pose_vector(T7, strict=False)
    _check_tracking(t, eta_d, T7, lam, position_tol, orientation_tol)
    qdd = np.gradient(QD, dt, axis=0, edge_order=2)
    return ClikResult(t, Q, QD, qdd, eta_d, eta, lam)


def _tolerance(name: str, value, unit: str) -> float:
    if not checks._is_real(value) or not float(value) > 0:
        raise (Cobot7ValueError if checks._is_real(value) else Cobot7TypeError)(
            f"{name}: expected a tolerance > 0 {unit} (math.inf for none), got {value!r}"
        )
    return float(value)


def _check_clik_args(model, trajectory, q0, config, dt, progress, check_limits):
    if not isinstance(model, Model):
        raise Cobot7TypeError(f"model: expected a Model, got {type(model).__name__}")
    if not all(hasattr(trajectory, a) for a in ("t_f", "times", "sample")):
        raise Cobot7TypeError(f"trajectory: expected a Trajectory (t_f, times, sample), got {trajectory!r}")
    t_f = checks.duration("trajectory.t_f", trajectory.t_f)
    dt = checks.duration("dt", dt)
    if dt > t_f / 2:
        raise Cobot7ValueError(
            f"dt: expected a step of at most t_f / 2 = {t_f / 2:g} s (two steps along "
            f"the trajectory, t_f = {t_f:g} s), got {dt:g} s"
        )
    if config is None:
        config = ClikConfig()
    elif not isinstance(config, ClikConfig):
        raise Cobot7TypeError(f"config: expected a ClikConfig or None, got {type(config).__name__}")
    if progress is not None and not callable(progress):
        raise Cobot7TypeError(f"progress: expected a callable or None, got {progress!r}")
    if not isinstance(check_limits, (bool, np.bool_)):
        raise Cobot7TypeError(f"check_limits: expected True or False, got {check_limits!r}")
    return config, kin.check_q(q0, "q0").copy(), dt


def _reference(model: Model, trajectory, dt: float):
    """Times, the reference and its rate at them, and at t, t + dt/2, t + dt per step (n - 1, 3, 6)."""
    t = np.asarray(trajectory.times(dt), dtype=np.float64)
    if t.ndim != 1 or len(t) < 3 or not np.isfinite(t).all():
        raise Cobot7ValueError(f"trajectory.times(dt): expected >= 3 finite times (s), got {t!r}")
    eta_d, eta_d_dot, _ = trajectory.sample(t)
    half = trajectory.sample(t[:-1] + dt / 2)
    check_samples(t, eta_d, shoulder(model), reach_radius(model))
    for label, (tt, v) in (
        ("rate", (t, eta_d_dot)),
        ("half-step pose", (t[:-1] + dt / 2, half[0])),
        ("half-step rate", (t[:-1] + dt / 2, half[1])),
    ):
        if not np.isfinite(v).all():
            k = int(np.argmax(~np.isfinite(v).all(axis=1)))
            raise TrajectoryError(f"the reference {label} is not finite at t = {tt[k]:.3f} s: {v[k].tolist()}")
    E3 = np.ascontiguousarray(np.stack([eta_d[:-1], half[0], eta_d[1:]], axis=1))
    V3 = np.ascontiguousarray(np.stack([eta_d_dot[:-1], half[1], eta_d_dot[1:]], axis=1))
    return t, eta_d, eta_d_dot, E3, V3


def _integrate(model, config, q, t, eta_d, eta_d_dot, E3, V3, dt, progress, check_limits, t_f):
    """The RK4 loop of :func:`clik`: Q, QD (n, 7) and the DLS damping (n,)."""
    opts = _fast_opts(model, config)
    if opts is not None and progress is None:
        return _integrate_compiled(model, config, opts, q, t, eta_d, eta_d_dot, E3, V3, dt, check_limits)
    n = len(t)
    Q, QD, lam = np.empty((n, N_JOINTS)), np.empty((n, N_JOINTS)), np.zeros(n)
    opts = _fast_opts(model, config)
    params = model.c_params()
    for k in range(n):
        Q[k] = q
        try:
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
        except kin.SingularOrientationError as exc:
            raise kin.SingularOrientationError(
                f"CLIK at t = {t[k]:.3f} s, p_d = {np.round(eta_d[k, :3], 4)} m: {exc}"
            ) from None
        if not np.isfinite(q).all():
            raise IKError(f"CLIK diverged at t = {t[k + 1]:.3f} s, p_d = {np.round(eta_d[k + 1, :3], 4)} m")
        if check_limits:
            _check_limits(model, q, "", t[k + 1], eta_d[k + 1])
        if progress is not None and k % 500 == 0:
            progress(t[k] / t_f)
    return Q, QD, lam


def _integrate_compiled(model, config, opts, q, t, eta_d, eta_d_dot, E3, V3, dt, check_limits):
    """:func:`_integrate`'s loop for the compiled step and no progress callback, in one C call
    (csrc/c7clik.c, c7_clik_run: the same steps, the same bits), with the finiteness and limit
    checks done on the whole result afterwards (or on the steps so far, when a step fails), so
    that the first failure raises as before."""
    n = len(t)
    Q, QD, lam = np.empty((n, N_JOINTS)), np.empty((n, N_JOINTS)), np.zeros(n)
    params = model.c_params()
    k = _c7.clik_run(params, opts, q, E3, V3, dt, n - 1, Q, QD, lam)  # Q[0..k] set
    try:
        if k < n - 1:  # step k failed: alone, it raises the stepwise loop's error (same inputs)
            _c7.clik_rk4_step(params, opts, Q[k], E3[k], V3[k], dt, np.empty(N_JOINTS), np.empty(N_JOINTS))
            raise RuntimeError(f"clik: step {k} failed in the knot loop but not alone")  # not reached
        _first_failure(model, Q, t, eta_d, n, check_limits)
        QD[k], lam[k] = clik_rate(model, Q[k], eta_d[k], eta_d_dot[k], config)
    except (_c7.SingularOrientationError, kin.SingularOrientationError, ValueError) as exc:
        _first_failure(model, Q, t, eta_d, k + 1, check_limits)  # an earlier step's failure first
        if isinstance(exc, (_c7.SingularOrientationError, kin.SingularOrientationError)):
            raise kin.SingularOrientationError(
                f"CLIK at t = {t[k]:.3f} s, p_d = {np.round(eta_d[k, :3], 4)} m: {exc}"
            ) from None
        raise
    return Q, QD, lam
