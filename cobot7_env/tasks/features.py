"""What observations, rewards and infos are built from: the :class:`Features` of an arm state
against a task's reference (:func:`features`, the hot path of every env step, compiled in
csrc/c7task.c with :func:`_features_ref` its numpy reference), the joint-state layout every task's
observation starts with, and the joint-limit terms (:func:`limit_contacts`, :func:`limit_closeness`).

The reference itself (:class:`cobot7_env.tasks.base.Reference`) is :mod:`cobot7_env.tasks.base`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model import kinematics as kin
from ..model._core import _c7
from ..model.params import N_JOINTS, Model
from .base import Reference

#: A joint within this distance of a limit, or past it, is on its stop (rad): the engines' stops
#: leave a resting joint on the limit to round-off (ideal, FMU, PyBullet) or past it (MuJoCo).
LIMIT_CONTACT_TOL_RAD = 1e-6


def limit_contacts(model: Model, q: np.ndarray) -> int:
    """How many joints are on a limit stop: within LIMIT_CONTACT_TOL_RAD of q_min or q_max, or past it."""
    c = _consts(model)
    return int(np.count_nonzero((q <= c.contact_low) | (q >= c.contact_high)))


class _Consts:
    """A model's numbers the per-step features use, computed once (the same bits as inline)."""

    def __init__(self, model: Model):
        self.model, self.params = model, model.c_params()
        self.q_min, self.q_max, self.q_mid, self.qd_max = model.q_min, model.q_max, model.q_mid, model.qd_max
        self.q_range = model.q_max - model.q_min
        self.contact_low = model.q_min + LIMIT_CONTACT_TOL_RAD
        self.contact_high = model.q_max - LIMIT_CONTACT_TOL_RAD
        # the joint constants of csrc/c7task.h (C7_FEAT_C_*): q_mid, range, qd_max, q_min, q_max
        self.packed = np.concatenate([self.q_mid, self.q_range, self.qd_max, self.q_min, self.q_max])


_CONSTS: dict = {}


def _consts(model: Model) -> _Consts:
    c = _CONSTS.get(id(model))
    if c is None or c.model is not model:
        if len(_CONSTS) > 64:  # models are few; a long-lived process making many drops the old ones
            _CONSTS.clear()
        c = _CONSTS[id(model)] = _Consts(model)
    return c


#: Joint-limit closeness starts within this fraction of a joint's range of a limit (0.1: 35 deg).
LIMIT_ZONE = 0.1


def limit_closeness(margin: np.ndarray) -> float:
    """sum_j max(0, 1 - margin_j / LIMIT_ZONE)^2: 0 away from the limits, 1 per joint at a limit."""
    x = np.maximum(0.0, 1.0 - margin / LIMIT_ZONE)
    return float(np.dot(x, x))


@dataclasses.dataclass
class Features:
    """What observations, rewards and infos are built from, at one instant (base frame).

    Attributes:
        q_norm: 2 (q - q_mid) / (q_max - q_min) (7,).  qd_norm: qd / qd_max (7,).
        p: end-effector position (3,), m.  eta2: its Z-Y-X angles (3,), rad.
        position_error: p_d - p (3,), m.  orientation_error: wrap(eta2_d - eta2) (3,), rad.
        angle: geodesic angle between the desired and actual orientation, rad.
        margin: kinematics.limit_margin(q) (7,).  phase: min(t / t_f, 1).  eta_d_dot: reference rate (6,).
        v: end-effector linear velocity J_T qd (3,), m/s.
    """

    q_norm: np.ndarray
    qd_norm: np.ndarray
    p: np.ndarray
    eta2: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    angle: float
    margin: np.ndarray
    phase: float
    eta_d_dot: np.ndarray
    v: np.ndarray


# The observation layout every task shares: its vector starts with the normalised joint state.
#: Indices of Features.q_norm and of Features.qd_norm in a task's observation vector.
JOINT_POSITIONS = slice(0, N_JOINTS)
JOINT_VELOCITIES = slice(N_JOINTS, 2 * N_JOINTS)


def joint_state_from_obs(model: Model, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, qd), rad and rad/s, of an observation vector: the inverse of Features.q_norm, .qd_norm."""
    return (
        model.q_mid + 0.5 * obs[JOINT_POSITIONS] * (model.q_max - model.q_min),
        obs[JOINT_VELOCITIES] * model.qd_max,
    )


def features(model: Model, q: np.ndarray, qd: np.ndarray, reference: Reference, tick: int) -> Features:
    """Features of the state (q, qd) against the reference at ``tick``.

    The hot path of every env step: for float64 (7,) arrays, one compiled call (csrc/c7task.c,
    the same operations on the same numbers as :func:`_features_ref`, so the same bits) gives the
    pose, the Jacobian and the elementwise numbers; the Z-Y-X angles (math.hypot), the angle
    (np.arcsin) and v (a BLAS product) stay Python's, whose functions are not the C library's, and
    the orientation error wraps by the C core's copy of kin.wrap_angle. Any other input, or a pose
    that is not finite, takes :func:`_features_ref`."""
    c = _consts(model)
    i = reference.index(tick)
    eta_d = reference.eta[i]
    T, J, out = np.empty((4, 4)), np.empty((6, N_JOINTS)), np.empty(_c7.FEAT_N)
    try:
        done = _c7.features(c.params, c.packed, q, qd, eta_d, reference.R[i], T, J, out)
    except (TypeError, ValueError):  # not float64 (7,) C arrays, or not finite
        done = False
    if not done:
        return _features_ref(model, q, qd, reference, tick)
    eta2 = kin._rpy_one(T[:3, :3], False)
    d = out[_R_DIFF].reshape(3, 3)  # R - R_d: kin.rotation_angle's ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2)
    chord = np.sqrt(np.add.reduce(d * d, axis=(-2, -1))) / _TWO_SQRT2
    wrap = _c7.wrap_angle  # wrap(eta2_d - eta2) of three floats: kin.wrap_angle's bits
    orientation_error = np.array([wrap(a - b) for a, b in zip(eta_d[3:].tolist(), eta2.tolist())])
    return Features(
        out[_Q_NORM],
        out[_QD_NORM],
        out[_P],
        eta2,
        out[_POS_ERROR],
        orientation_error,
        float(2.0 * np.arcsin(min(max(chord, 0.0), 1.0))),  # angle; np.clip without its wrapper
        out[_MARGIN],
        min(tick * reference.dt / reference.t_f, 1.0),  # margin, phase
        reference.eta_dot[i] if tick < reference.n else np.zeros(6),
        J[:3] @ qd,
    )  # eta_d_dot, v


def _features_ref(model: Model, q: np.ndarray, qd: np.ndarray, reference: Reference, tick: int) -> Features:
    """:func:`features` in numpy (the reference of csrc/c7task.c), for any input: the C core
    straight on float64 (7,) arrays (anything else through the checked kinematics functions), and
    the kinematics helpers' numpy operations inline (rpy_from_rotation, wrap_angle, rotation_angle,
    limit_margin: the same bits)."""
    c = _consts(model)
    i = reference.index(tick)
    try:
        T = _c7.fk(c.params, q, np.empty((4, 4)))
        J = _c7.jacobian(c.params, q, np.empty((6, N_JOINTS)))
    except (TypeError, ValueError):  # not a float64 (7,) C array, or not finite: the checked path
        T, J = kin.fk_fast(model, q), kin.jacobian_fast(model, q)
    R = T[:3, :3]
    eta2 = kin._rpy_one(R, False)
    eta_d = reference.eta[i]
    d = R - reference.R[i]  # kin.rotation_angle: ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2)
    chord = np.sqrt(np.add.reduce(d * d, axis=(-2, -1))) / _TWO_SQRT2
    x = eta_d[3:] - eta2
    return Features(
        q_norm=2.0 * (q - c.q_mid) / c.q_range,
        qd_norm=qd / c.qd_max,
        p=T[:3, 3].copy(),
        eta2=eta2,
        position_error=eta_d[:3] - T[:3, 3],
        orientation_error=np.pi - np.mod(np.pi - x, 2 * np.pi),  # kin.wrap_angle
        angle=float(2.0 * np.arcsin(min(max(chord, 0.0), 1.0))),  # np.clip, without its wrapper
        margin=np.minimum(q - c.q_min, c.q_max - q) / c.q_range,  # kin.limit_margin
        phase=min(tick * reference.dt / reference.t_f, 1.0),
        eta_d_dot=reference.eta_dot[i] if tick < reference.n else np.zeros(6),
        v=J[:3] @ qd,
    )


#: The fields of c7_task_features' output (csrc/c7task.h).
_Q_NORM, _QD_NORM, _MARGIN = (slice(k, k + N_JOINTS) for k in (_c7.FEAT_Q_NORM, _c7.FEAT_QD_NORM, _c7.FEAT_MARGIN))
_POS_ERROR, _P, _R_DIFF = (
    slice(_c7.FEAT_POS_ERROR, _c7.FEAT_POS_ERROR + 3),
    slice(_c7.FEAT_P, _c7.FEAT_P + 3),
    slice(_c7.FEAT_R_DIFF, _c7.FEAT_R_DIFF + 9),
)
_TWO_SQRT2 = 2.0 * np.sqrt(2.0)
