"""Forward and differential kinematics, the paper's eq. (1)-(10).

Readable numpy, batched where useful. The controller's hot path uses the C core
(``cobot7_env._c7``) for FK and the Jacobian; ``tests/test_kinematics.py`` checks both.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import Cobot7ValueError, SingularOrientationError
from ._core import _c7
from .params import N_JOINTS, Model

#: |cos(theta)| below which the Z-Y-X angles are treated as singular (theta = +-pi/2).
PITCH_SINGULARITY_TOL = _c7.PITCH_SINGULARITY_TOL  # csrc/c7geom.h, shared with the FMU


def check_q(q: np.ndarray, name: str = "q", batch: bool = False) -> np.ndarray:
    """Return ``q`` as float64 of shape (7,) (or (N, 7) when ``batch``); raise ValueError otherwise."""
    arr = np.asarray(q, dtype=np.float64)
    ok = arr.shape == (N_JOINTS,) or (batch and arr.ndim == 2 and arr.shape[1] == N_JOINTS)
    if not ok:
        want = f"({N_JOINTS},)" + (f" or (N, {N_JOINTS})" if batch else "")
        raise Cobot7ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise Cobot7ValueError(f"{name}: contains NaN or inf: {arr.tolist()}")
    return arr


def dh_transform(theta, d: float, a: float, alpha: float) -> np.ndarray:
    """A_i^{i-1}(theta_i), eq. (1); ``theta`` scalar or (N,), result (4, 4) or (N, 4, 4)."""
    theta = np.asarray(theta, dtype=np.float64)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    A = np.zeros(theta.shape + (4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, d
    A[..., 3, 3] = 1.0
    return A


def frames(model: Model, q) -> np.ndarray:
    """T_k^0(q) for k = 0..7, eq. (2): (8, 4, 4), or (N, 8, 4, 4) for a batch q of (N, 7)."""
    q = check_q(q, batch=True)
    T = np.empty(q.shape[:-1] + (N_JOINTS + 1, 4, 4))
    T[..., 0, :, :] = np.eye(4)
    for i in range(N_JOINTS):
        A = dh_transform(q[..., i], model.d[i], model.a[i], model.alpha[i])
        T[..., i + 1, :, :] = T[..., i, :, :] @ A
    return T


def fk(model: Model, q) -> np.ndarray:
    """Pose of frame 7 (the end effector E), (4, 4) or (N, 4, 4)."""
    return frames(model, q)[..., N_JOINTS, :, :]


def origins(model: Model, q) -> np.ndarray:
    """Frame origins r_{O_k}^{(0)} for k = 0..7, (8, 3) (or (N, 8, 3)), m, base frame."""
    return frames(model, q)[..., :3, 3]


def point_jacobian(T: np.ndarray, point: np.ndarray, upto: int = N_JOINTS) -> np.ndarray:
    """Geometric Jacobian (6, 7) of a point rigidly attached to link ``upto``, eq. (6)-(7).

    Column i (1-based) is [z_{i-1} x (p - r_{O_{i-1}}); z_{i-1}] for i <= upto, zero after.
    ``T`` are the frames (8, 4, 4) of one configuration.
    """
    J = np.zeros((6, N_JOINTS))
    z = T[:upto, :3, 2]
    o = T[:upto, :3, 3]
    J[:3, :upto] = np.cross(z, point - o).T
    J[3:, :upto] = z.T
    return J


def geometric_jacobian(model: Model, q) -> np.ndarray:
    """[J_T; J_R] (6, 7) of the end effector, eq. (6)-(7), base frame."""
    T = frames(model, q)
    return point_jacobian(T, T[N_JOINTS, :3, 3])


# --- orientation: Z-Y-X angles eta_2 = [psi, theta, phi], R = Rz(psi) Ry(theta) Rx(phi) --------

def rotation_from_rpy(eta2) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi) (SPEC section 2), (3, 3) or batched (N, 3, 3)."""
    eta2 = np.asarray(eta2, dtype=np.float64)
    cps, sps = np.cos(eta2[..., 0]), np.sin(eta2[..., 0])
    cth, sth = np.cos(eta2[..., 1]), np.sin(eta2[..., 1])
    cph, sph = np.cos(eta2[..., 2]), np.sin(eta2[..., 2])
    R = np.empty(eta2.shape[:-1] + (3, 3))
    R[..., 0, 0] = cps * cth
    R[..., 0, 1] = cps * sth * sph - sps * cph
    R[..., 0, 2] = cps * sth * cph + sps * sph
    R[..., 1, 0] = sps * cth
    R[..., 1, 1] = sps * sth * sph + cps * cph
    R[..., 1, 2] = sps * sth * cph - cps * sph
    R[..., 2, 0] = -sth
    R[..., 2, 1] = cth * sph
    R[..., 2, 2] = cth * cph
    return R


def rpy_from_rotation(R, strict: bool = True) -> np.ndarray:
    """eta_2 = [psi, theta, phi] of a rotation, theta in [-pi/2, pi/2], psi, phi in (-pi, pi].

    Raises SingularOrientationError at theta = +-pi/2 (gimbal lock: psi and phi are not
    separately defined) unless ``strict`` is False, when phi = 0 is chosen there. One rotation
    (3, 3) takes a scalar path (~10x faster, the environments call it every step); batches
    (..., 3, 3) are vectorised. The C core's copy is ``c7_rpy_from_rotation`` (tests compare).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape == (3, 3):
        return _rpy_one(R, strict)
    cth = np.hypot(R[..., 0, 0], R[..., 1, 0])
    theta = np.arctan2(-R[..., 2, 0], cth)
    singular = cth < PITCH_SINGULARITY_TOL
    if strict and np.any(singular):
        raise SingularOrientationError(
            f"pitch theta = {np.degrees(np.max(np.abs(theta))):.6f} deg is at +-90 deg: the Z-Y-X "
            "angles are singular there (eq. 8-9)")
    psi = np.where(singular, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), np.arctan2(R[..., 1, 0], R[..., 0, 0]))
    phi = np.where(singular, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    return np.stack([psi, theta, phi], axis=-1)


def _rpy_one(R: np.ndarray, strict: bool) -> np.ndarray:
    cth = math.hypot(R[0, 0], R[1, 0])
    theta = math.atan2(-R[2, 0], cth)
    if cth < PITCH_SINGULARITY_TOL:
        if strict:
            raise SingularOrientationError(
                f"pitch theta = {math.degrees(abs(theta)):.6f} deg is at +-90 deg: the Z-Y-X "
                "angles are singular there (eq. 8-9)")
        return np.array([math.atan2(-R[0, 1], R[1, 1]), theta, 0.0])
    return np.array([math.atan2(R[1, 0], R[0, 0]), theta, math.atan2(R[2, 1], R[2, 2])])


def limit_margin(model: Model, q) -> np.ndarray:
    """Distance to the nearer joint limit as a fraction of the range, per joint: 0 at a limit,
    0.5 at mid-range, negative beyond. ``q`` (7,) or (N, 7); no input checks (hot path)."""
    q = np.asarray(q, dtype=np.float64)
    return np.minimum(q - model.q_min, model.q_max - q) / (model.q_max - model.q_min)


def wrap_angle(x):
    """Wrap to (-pi, pi] (SPEC section 2, orientation differences)."""
    x = np.asarray(x, dtype=np.float64)
    return np.pi - np.mod(np.pi - x, 2 * np.pi)


def Q(eta2) -> np.ndarray:
    """Q(eta_2) of eq. (8): omega = Q(eta_2) eta_2_dot."""
    psi, theta, _ = np.asarray(eta2, dtype=np.float64)
    cps, sps, cth, sth = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    return np.array([[0.0, -sps, cps * cth],
                     [0.0, cps, sps * cth],
                     [1.0, 0.0, -sth]])


def Q_inv(eta2) -> np.ndarray:
    """Q^{-1}(eta_2) of eq. (9); raises SingularOrientationError at theta = +-pi/2."""
    psi, theta, _ = np.asarray(eta2, dtype=np.float64)
    cth = np.cos(theta)
    if abs(cth) < PITCH_SINGULARITY_TOL:
        raise SingularOrientationError(
            f"Q(eta_2) is singular at pitch theta = {np.degrees(theta):.6f} deg (+-90 deg, eq. 9)")
    cps, sps, tth = np.cos(psi), np.sin(psi), np.tan(theta)
    return np.array([[cps * tth, sps * tth, 1.0],
                     [-sps, cps, 0.0],
                     [cps / cth, sps / cth, 0.0]])


def analytic_jacobian_from(T7: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """J(eta_2, q) of eq. (10) from the pose and geometric Jacobian; returns (J_A, eta_2)."""
    eta2 = rpy_from_rotation(T7[:3, :3])
    JA = np.empty_like(J)
    JA[:3] = J[:3]
    JA[3:] = Q_inv(eta2) @ J[3:]
    return JA, eta2


def analytic_jacobian(model: Model, q) -> np.ndarray:
    """J(eta_2, q) = [J_T; Q^{-1}(eta_2) J_R] (6, 7), eq. (10)."""
    T = frames(model, q)
    return analytic_jacobian_from(T[N_JOINTS], point_jacobian(T, T[N_JOINTS, :3, 3]))[0]


def fk_fast(model: Model, q) -> np.ndarray:
    """fk() through the C core (one configuration); equal to fk() to rounding."""
    return _c7.fk(model.c_params(), check_q(q), np.empty((4, 4)))


def jacobian_fast(model: Model, q) -> np.ndarray:
    """geometric_jacobian() through the C core (one configuration)."""
    return _c7.jacobian(model.c_params(), check_q(q), np.empty((6, N_JOINTS)))


def pose_vector(T7: np.ndarray, strict: bool = True) -> np.ndarray:
    """eta = [eta_1; eta_2] = [x, y, z, psi, theta, phi] of a pose (4, 4), or (N, 6) of (N, 4, 4)."""
    return np.concatenate([T7[..., :3, 3], rpy_from_rotation(T7[..., :3, :3], strict)], axis=-1)


def rotation_angle(Ra, Rb):
    """Angle (rad) of the rotation between Ra and Rb, (3, 3) or batched (..., 3, 3).

    ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2): accurate for tiny angles, unlike acos of the trace.
    """
    chord = np.linalg.norm(np.asarray(Ra) - np.asarray(Rb), axis=(-2, -1)) / (2.0 * np.sqrt(2.0))
    return 2.0 * np.arcsin(np.clip(chord, 0.0, 1.0))


def manipulability(J: np.ndarray) -> float:
    """sqrt(det(J J^T)) (Yoshikawa)."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
