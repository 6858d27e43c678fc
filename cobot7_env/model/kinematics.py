"""Forward and differential kinematics, the paper's eq. (1)-(10).

Readable numpy, batched where useful. The controller's hot path uses the C core
(``cobot7_env._c7``) for FK and the Jacobian; ``tests/test_kinematics.py`` checks both.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, SingularOrientationError
from ._core import _c7
from .params import N_JOINTS, Model

#: |cos(theta)| below which the Z-Y-X angles are treated as singular (theta = +-pi/2).
PITCH_SINGULARITY_TOL: float = _c7.PITCH_SINGULARITY_TOL  # csrc/c7geom.h, shared with the FMU


_SHAPE_Q = (N_JOINTS,)
_F64 = np.dtype(np.float64)
_BATCH = (0, 1)  # lead of check_q(batch=True): (7,) or (N, 7)


def as_real_array(
    x, name: str, shape: tuple = _SHAPE_Q, lead: int | tuple[int, ...] | None = 0, finite: bool = True
) -> np.ndarray:
    """``x`` as a C-contiguous float64 array: THE input conversion of the model layer.

    Accepts any array-like of real numbers (float or integer dtype: lists, tuples, views of any
    strides, Fortran order, float32, int, read-only; copied only when needed). ``shape`` is the
    trailing shape (None: any length) after ``lead`` batch axes (an int, a tuple of the counts
    allowed, or None: any number).
    Raises Cobot7TypeError for None, bool, complex, str and object data (object arrays are
    refused: their elements could be anything) and Cobot7ValueError for a wrong shape, a ragged
    sequence or (if ``finite``) NaN or inf; each message names ``name``, the value and what was
    expected. ``finite=False`` is for callers whose C core checks finiteness itself (cheaper).
    """
    exact_ok = lead == 0 or lead is None or (type(lead) is tuple and 0 in lead)
    if type(x) is np.ndarray and x.dtype is _F64 and x.shape == shape and exact_ok and x.flags.c_contiguous:
        a = x  # the hot path: nothing to convert
    else:
        if type(x) is not np.ndarray or x.dtype.kind != "f":
            x = _as_real(x, name, shape, lead)
        a = np.asarray(x, dtype=np.float64, order="C")  # no copy if float64 C-contiguous
        if not (a.shape == shape and exact_ok):
            _check_shape(a, name, shape, lead)
    # a Python sum of a few values is ~4x cheaper than np.isfinite(a).all(); it can only give a
    # false alarm (a finite sum overflowing), which the exact check below then clears
    if finite and (a.size > 32 or not math.isfinite(sum(a.ravel().tolist()))) and not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise Cobot7ValueError(
            f"{name}: expected finite values, got {a[tuple(bad)]} at index "
            f"{tuple(bad.tolist()) if a.ndim > 1 else int(bad[0])} (NaN or "
            f"inf): {_show(a)}"
        )
    return a


def _check_shape(a: np.ndarray, name: str, shape: tuple, lead) -> None:
    nd = a.ndim - len(shape)
    if (nd < 0 if lead is None else nd != lead if type(lead) is int else nd not in lead) or any(
        w is not None and w != n for w, n in zip(shape, a.shape[nd:])
    ):
        raise Cobot7ValueError(f"{name}: expected shape {_want(shape, lead)}, got {a.shape}: {_show(a)}")


def check_q(q, name: str = "q", batch: bool = False, finite: bool = True) -> np.ndarray:
    """``q`` as float64 of shape (7,) (or (N, 7) when ``batch``), finite (see :func:`as_real_array`)."""
    return as_real_array(q, name, _SHAPE_Q, _BATCH if batch else 0, finite)


def _as_real(x, name: str, shape: tuple, lead) -> np.ndarray:
    """``x`` as an array of a real (float or integer) dtype, or our exception."""
    want = _want(shape, lead)
    if x is None:
        raise Cobot7TypeError(f"{name}: expected an array of real numbers of shape {want}, got None")
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):  # a ragged nested sequence
        raise Cobot7ValueError(
            f"{name}: expected an array of real numbers of shape {want}, got a ragged nested sequence {_show(x)}"
        ) from None
    if a.dtype.kind not in "fiu":
        raise Cobot7TypeError(
            f"{name}: expected real numbers (a float or integer array of shape {want}), got dtype {a.dtype}: {_show(x)}"
        )
    return a


def _want(shape: tuple, lead) -> str:
    """``(7,)``, ``(N, 7)``, ``(7,) or (N, 7)``, ``(..., 3, 3)``."""
    if type(lead) is tuple:
        return " or ".join(_want(shape, n) for n in lead)
    dims = ", ".join("n" if w is None else str(w) for w in shape)
    pre = "" if lead == 0 else "N, " if lead == 1 else "..., "
    return f"({pre}{dims}{',' if len(shape) == 1 and not pre else ''})"


def _show(x, limit: int = 160) -> str:
    """A short repr of an input for messages."""
    r = (
        np.array2string(x, threshold=24, separator=", ", max_line_width=1 << 30)
        if isinstance(x, np.ndarray)
        else repr(x)
    )
    return r if len(r) <= limit else r[: limit - 3] + "..."


def core_input_error(exc: Exception, **inputs) -> Exception:
    """The exception to raise for a ValueError of the C core (which checks finiteness itself):
    our Cobot7ValueError naming the first non-finite input, else ``exc`` itself."""
    for name, x in inputs.items():
        try:
            as_real_array(x, name, np.shape(x), 0)
        except Cobot7ValueError as ours:
            return ours
    return exc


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
    return frames(model, q)[..., N_JOINTS, :, :]  # checked by frames()


def origins(model: Model, q) -> np.ndarray:
    """Frame origins r_{O_k}^{(0)} for k = 0..7, (8, 3) (or (N, 8, 3)), m, base frame."""
    return frames(model, q)[..., :3, 3]


def point_jacobian(T: np.ndarray, point: np.ndarray, upto: int = N_JOINTS) -> np.ndarray:
    """Geometric Jacobian (6, 7) of a point rigidly attached to link ``upto``, eq. (6)-(7).

    Column i (1-based) is [z_{i-1} x (p - r_{O_{i-1}}); z_{i-1}] for i <= upto, zero after.
    ``T`` are the frames (8, 4, 4) of one configuration.
    """
    return point_jacobians(T, np.asarray(point)[None, :], np.array([upto]))[0]


def point_jacobians(T: np.ndarray, points: np.ndarray, upto: np.ndarray) -> np.ndarray:
    """``point_jacobian`` of n points (n, 3) at once, point k attached to link ``upto[k]``: (n, 6, 7)."""
    z = T[:N_JOINTS, :3, 2]  # (7, 3)
    r = points[:, None, :] - T[None, :N_JOINTS, :3, 3]  # (n, 7, 3)
    on = np.arange(N_JOINTS)[None, :] < np.asarray(upto)[:, None]  # (n, 7): the columns up to the link
    J = np.zeros((len(points), 6, N_JOINTS))
    # z x r spelled out as np.cross computes it (the same products and differences, so the same
    # bits), without its axis handling, which took 9/10 of the obstacle objective's time
    J[:, 0] = np.where(on, z[:, 1] * r[..., 2] - z[:, 2] * r[..., 1], 0.0)
    J[:, 1] = np.where(on, z[:, 2] * r[..., 0] - z[:, 0] * r[..., 2], 0.0)
    J[:, 2] = np.where(on, z[:, 0] * r[..., 1] - z[:, 1] * r[..., 0], 0.0)
    J[:, 3:] = np.where(on[:, None, :], z.T[None], 0.0)
    return J


def geometric_jacobian(model: Model, q) -> np.ndarray:
    """[J_T; J_R] (6, 7) of the end effector, eq. (6)-(7), base frame."""
    T = frames(model, check_q(q))
    return point_jacobian(T, T[N_JOINTS, :3, 3])


# --- orientation: Z-Y-X angles eta_2 = [psi, theta, phi], R = Rz(psi) Ry(theta) Rx(phi) --------


def rotation_from_rpy(eta2) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi) (docs/model.md#equations), (3, 3) or batched (N, 3, 3)."""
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
    return _rpy(as_real_array(R, "R", (3, 3), None), strict)


def _rpy(R: np.ndarray, strict: bool) -> np.ndarray:
    """:func:`rpy_from_rotation` of a checked float64 array."""
    if R.shape == (3, 3):
        return _rpy_one(R, strict)
    cth = np.hypot(R[..., 0, 0], R[..., 1, 0])
    theta = np.arctan2(-R[..., 2, 0], cth)
    singular = cth < PITCH_SINGULARITY_TOL
    if strict and np.any(singular):
        raise SingularOrientationError(
            f"pitch theta = {np.degrees(np.max(np.abs(theta))):.6f} deg is at +-90 deg: the Z-Y-X "
            "angles are singular there (eq. 8-9)"
        )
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
                "angles are singular there (eq. 8-9)"
            )
        return np.array([math.atan2(-R[0, 1], R[1, 1]), theta, 0.0])
    return np.array([math.atan2(R[1, 0], R[0, 0]), theta, math.atan2(R[2, 1], R[2, 2])])


def limit_margin(model: Model, q) -> np.ndarray:
    """Distance to the nearer joint limit as a fraction of the range, per joint: 0 at a limit,
    0.5 at mid-range, negative beyond. ``q`` (7,) or (N, 7); no input checks (hot path)."""
    q = np.asarray(q, dtype=np.float64)
    return np.minimum(q - model.q_min, model.q_max - q) / (model.q_max - model.q_min)


def wrap_angle(x):
    """Wrap to (-pi, pi] (docs/model.md#equations, orientation differences)."""
    x = np.asarray(x, dtype=np.float64)
    return np.pi - np.mod(np.pi - x, 2 * np.pi)


def Q(eta2) -> np.ndarray:
    """Q(eta_2) of eq. (8): omega = Q(eta_2) eta_2_dot."""
    psi, theta, _ = np.asarray(eta2, dtype=np.float64)
    cps, sps, cth, sth = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    return np.array([[0.0, -sps, cps * cth], [0.0, cps, sps * cth], [1.0, 0.0, -sth]])


def Q_inv(eta2) -> np.ndarray:
    """Q^{-1}(eta_2) of eq. (9); raises SingularOrientationError at theta = +-pi/2."""
    psi, theta, _ = np.asarray(eta2, dtype=np.float64)
    cth = np.cos(theta)
    if abs(cth) < PITCH_SINGULARITY_TOL:
        raise SingularOrientationError(
            f"Q(eta_2) is singular at pitch theta = {np.degrees(theta):.6f} deg (+-90 deg, eq. 9)"
        )
    cps, sps, tth = np.cos(psi), np.sin(psi), np.tan(theta)
    return np.array([[cps * tth, sps * tth, 1.0], [-sps, cps, 0.0], [cps / cth, sps / cth, 0.0]])


def analytic_jacobian_from(T7: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """J(eta_2, q) of eq. (10) from the pose (4, 4) and geometric Jacobian (6, 7); returns (J_A, eta_2)."""
    return _analytic_jacobian_from(as_real_array(T7, "T7", (4, 4)), as_real_array(J, "J", (6, N_JOINTS)))


def _analytic_jacobian_from(T7: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    eta2 = _rpy(T7[:3, :3], True)
    JA = np.empty_like(J)
    JA[:3] = J[:3]
    JA[3:] = Q_inv(eta2) @ J[3:]
    return JA, eta2


def analytic_jacobian(model: Model, q) -> np.ndarray:
    """J(eta_2, q) = [J_T; Q^{-1}(eta_2) J_R] (6, 7), eq. (10)."""
    T = frames(model, check_q(q))
    return _analytic_jacobian_from(T[N_JOINTS], point_jacobian(T, T[N_JOINTS, :3, 3]))[0]


def fk_fast(model: Model, q) -> np.ndarray:
    """fk() through the C core (one configuration); equal to fk() to rounding."""
    q = check_q(q, finite=False)  # the C core checks finiteness
    try:
        return _c7.fk(model.c_params(), q, np.empty((4, 4)))
    except ValueError as exc:
        raise core_input_error(exc, q=q) from None


def jacobian_fast(model: Model, q) -> np.ndarray:
    """geometric_jacobian() through the C core (one configuration)."""
    q = check_q(q, finite=False)  # the C core checks finiteness
    try:
        return _c7.jacobian(model.c_params(), q, np.empty((6, N_JOINTS)))
    except ValueError as exc:
        raise core_input_error(exc, q=q) from None


def pose_vector(T7: np.ndarray, strict: bool = True) -> np.ndarray:
    """eta = [eta_1; eta_2] = [x, y, z, psi, theta, phi] of a pose (4, 4), or (N, 6) of (N, 4, 4)."""
    return _pose_vector(as_real_array(T7, "T7", (4, 4), _BATCH), strict)


def _pose_vector(T7: np.ndarray, strict: bool = True) -> np.ndarray:
    return np.concatenate([T7[..., :3, 3], _rpy(T7[..., :3, :3], strict)], axis=-1)


def rotation_angle(Ra, Rb):
    """Angle (rad) of the rotation between Ra and Rb, (3, 3) or batched (..., 3, 3).

    ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2): accurate for tiny angles, unlike acos of the trace.
    """
    chord = np.linalg.norm(np.asarray(Ra) - np.asarray(Rb), axis=(-2, -1)) / (2.0 * np.sqrt(2.0))
    return 2.0 * np.arcsin(np.clip(chord, 0.0, 1.0))


def manipulability(J: np.ndarray) -> float:
    """sqrt(det(J J^T)) (Yoshikawa) of a finite Jacobian (m, n), e.g. the geometric one (6, 7)."""
    return _manipulability(as_real_array(J, "J", (None, None)))


def _manipulability(J: np.ndarray) -> float:
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
