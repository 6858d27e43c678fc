"""What every task shares: the joint reference the expert tracks, and the dense reward terms.

A task's reference is a Cartesian trajectory (docs/model.md#cases timing law) plus the joint trajectory
the paper's CLIK (eq. 19, with its null-space joint-limit term) turns it into. The joint trajectory is
integrated with RK4 at ``knot_dt`` (10 ms) by :func:`cobot7_env.motion.clik.clik` and interpolated to every
1 ms physics tick with quintic Hermite polynomials on (q, qdot, qddot) at the knots: 4 CLIK evaluations per
10 ms instead of 40, and an end-effector error of the interpolated reference below 1e-7 m on the
paper's paths (tests/envs/test_expert.py checks the tracking end to end).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from ..errors import Cobot7TypeError, require_one_of
from ..model import kinematics as kin
from ..model._core import _c7
from ..model.params import N_JOINTS, Model
from ..motion import checks
from ..motion import clik as ik

KNOT_DT_S = 0.01
#: The knot CLIK's tracking bounds: at 10 ms knots the paper's law reaches ~1.2e-6 m on the tasks'
#: paths (measured over 400 random paths and Reach lines), above clik()'s 1 ms defaults.
KNOT_POSITION_TOL_M, KNOT_ORIENTATION_TOL_RAD = 1e-4, 1e-3


@dataclasses.dataclass(frozen=True)
class Reference:
    """A reference sampled at every physics tick k = 0..n (t = k dt); after tick n it holds at rest.

    Attributes:
        dt: physics step, s.  t_f: duration of the motion, s.
        eta: (n + 1, 6) desired pose [x, y, z, psi, theta, phi], m and rad, base frame.
        eta_dot: (n + 1, 6) its time derivative, m/s and rad/s (Z-Y-X angle rates).
        R: (n + 1, 3, 3) desired rotation.
        q, qd, qdd: (n + 1, 7) joint reference from CLIK, rad, rad/s, rad/s^2, computed on first
            use by ``joint_solver`` (a task whose agent never needs them does not pay for CLIK).
    """

    dt: float
    t_f: float
    eta: np.ndarray
    eta_dot: np.ndarray
    R: np.ndarray
    joint_solver: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]] = dataclasses.field(repr=False, compare=False)

    @functools.cached_property
    def _joint(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.joint_solver()

    @property
    def q(self) -> np.ndarray:
        return self._joint[0]

    @property
    def qd(self) -> np.ndarray:
        return self._joint[1]

    @property
    def qdd(self) -> np.ndarray:
        return self._joint[2]

    @property
    def n(self) -> int:
        return len(self.eta) - 1

    def index(self, tick: int) -> int:
        return min(tick, self.n)

    def joint(self, tick: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) at a tick; at rest at the end point after the motion."""
        q, qd, qdd = self._joint
        if tick >= self.n:
            return q[-1], self._zero, self._zero
        return q[tick], qd[tick], qdd[tick]

    @functools.cached_property
    def _zero(self) -> np.ndarray:
        return np.zeros(N_JOINTS)

    # --- pickling (copies of an env carry their reference) ---------------------------------------
    def __reduce__(self):
        # A reference a cache can rebuild bit for bit (``pickle_as``, e.g. a paper case's) pickles
        # as that recipe; any other as its arrays, with the joint part if solved, else its solver.
        recipe = self.__dict__.get("_pickle_as")
        if recipe is not None:
            return recipe
        return _restore_reference, ({k: v for k, v in self.__dict__.items() if k != "_zero"},)

    def __deepcopy__(self, memo) -> Reference:
        return self  # immutable (read-only arrays; the lazy joint part is the same whoever solves it)

    def pickle_as(self, function, *args) -> Reference:
        """Pickle (and deep-copy) this reference as ``function(*args)``, which must return an equal
        reference (a per-process cache's): the copy then shares the cached arrays. Returns self."""
        object.__setattr__(self, "_pickle_as", (function, args))
        return self


def _restore_reference(state: dict) -> Reference:
    ref = object.__new__(Reference)
    ref.__dict__.update(state)
    for value in (ref.eta, ref.eta_dot, ref.R, *state.get("_joint", ())):
        value.setflags(write=False)  # as make_reference leaves them (the arrays are shared)
    return ref


# Quintic Hermite basis on s in [0, 1]: rows multiply (y0, h y0', h^2 y0'', y1, h y1', h^2 y1''),
# columns are the coefficients of s^0 .. s^5.
_QUINTIC = np.array(
    [
        [1, 0, 0, -10, 15, -6],
        [0, 1, 0, -6, 8, -3],
        [0, 0, 0.5, -1.5, 1.5, -0.5],
        [0, 0, 0, 10, -15, 6],
        [0, 0, 0, -4, 7, -3],
        [0, 0, 0, 0.5, -1, 0.5],
    ],
    dtype=np.float64,
)


def hermite(t_knots: np.ndarray, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray, t: np.ndarray):
    """Quintic Hermite interpolation through (y, y', y'') at the knots: (y, y', y'') at times t.
    The polynomial coefficients are computed once per interval, then evaluated at each time (the
    same operations on the same numbers as per time, so the same bits, ~3x faster): compiled
    (csrc/c7task.c, the same bits, ~4x faster again) for float64 values of two or more dimensions,
    else by :func:`_hermite_eval` (numpy's einsum sums one dimension in another order)."""
    i = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    hk = (t_knots[1:] - t_knots[:-1])[:, None]  # (intervals, 1)
    terms = np.stack([y[:-1], hk * yd[:-1], hk * hk * ydd[:-1], y[1:], hk * yd[1:], hk * hk * ydd[1:]], axis=1)
    coeff = np.ascontiguousarray(np.einsum("bk,mbj->mkj", _QUINTIC, terms))  # (intervals, 6, dims)
    h = hk[i]
    s = (t - t_knots[i])[:, None] / h
    pw = s ** np.arange(6)  # (m, 6): s^0..s^5
    m, dims = len(pw), coeff.shape[2]
    if dims < 2 or coeff.dtype != np.float64 or pw.dtype != np.float64 or h.dtype != np.float64:
        return _hermite_eval(pw, coeff[i], h)
    val, d1, d2 = np.empty((m, dims)), np.empty((m, dims)), np.empty((m, dims))
    _c7.hermite_eval(pw, coeff, i.astype(np.float64), np.ascontiguousarray(h), val, d1, d2, m, dims, len(coeff))
    return val, d1, d2


def _hermite_eval(pw: np.ndarray, coeff: np.ndarray, h: np.ndarray):
    """:func:`hermite`'s evaluation in numpy (the reference of csrc/c7task.c): the value and its
    first two derivatives from the powers s^0..s^5 (m, 6), each time's coefficients (m, 6, dims)
    and its interval's length h (m, 1)."""
    zero = np.zeros_like(pw[:, :1])
    dpw = np.arange(6) * np.concatenate([zero, pw[:, :5]], axis=1)
    ddpw = np.arange(6) * np.arange(-1, 5) * np.concatenate([zero, zero, pw[:, :4]], axis=1)
    val = np.einsum("mk,mkj->mj", pw, coeff)
    d1 = np.einsum("mk,mkj->mj", dpw, coeff) / h
    d2 = np.einsum("mk,mkj->mj", ddpw, coeff) / (h * h)
    return val, d1, d2


def make_reference(
    model: Model, trajectory, q0: np.ndarray, dt: float = 1e-3, knot_dt: float = KNOT_DT_S, lazy: bool = False
) -> Reference:
    """The reference of ``trajectory`` from ``q0`` at every tick. The joint part raises ik.IKError
    if CLIK leaves the joint limits: here, or with ``lazy`` on first use."""
    n = int(round(trajectory.t_f / dt))
    t = np.arange(n + 1) * dt
    q0 = np.array(q0, dtype=np.float64)

    eta, eta_dot, _ = trajectory.sample(t)
    eta, eta_dot, R = _frozen((eta, eta_dot, kin.rotation_from_rpy(eta[:, 3:])))
    ref = Reference(dt, float(trajectory.t_f), eta, eta_dot, R, _JointSolver(model, trajectory, q0, t, knot_dt))
    if not lazy:
        ref.q  # noqa: B018  (solve now)
    return ref


def _frozen(arrays):
    out = tuple(np.ascontiguousarray(a) for a in arrays)
    for a in out:
        a.setflags(write=False)
    return out


class _JointSolver:
    """The joint part of a reference: CLIK at the knots, quintic Hermite at the ticks' times ``t``.
    A class, not a closure, so that a lazy reference (Reach's) pickles unsolved."""

    def __init__(self, model: Model, trajectory, q0: np.ndarray, t: np.ndarray, knot_dt: float):
        self.model, self.trajectory, self.q0, self.t, self.knot_dt = model, trajectory, q0, t, knot_dt

    def __call__(self):
        trajectory = self.trajectory
        n_knots = max(int(round(trajectory.t_f / self.knot_dt)), 1)
        res = ik.clik(
            self.model,
            _Retimed(trajectory, trajectory.t_f / n_knots),
            self.q0,
            dt=trajectory.t_f / n_knots,
            position_tol=KNOT_POSITION_TOL_M,
            orientation_tol=KNOT_ORIENTATION_TOL_RAD,
        )
        return _frozen(hermite(res.t, res.q, res.qd, res.qdd, self.t))


class _Retimed:
    """A trajectory whose ``times`` match the knot step exactly (clik() rounds t_f / dt)."""

    def __init__(self, trajectory, step: float):
        self._trajectory, self._step = trajectory, step
        self.t_f = trajectory.t_f

    def sample(self, t):
        return self._trajectory.sample(t)

    def times(self, dt: float) -> np.ndarray:
        return np.arange(int(round(self.t_f / self._step)) + 1) * self._step


def model_key(model: Model) -> bytes:
    """A hashable key of the model numbers a reference depends on (for per-process caches)."""
    return model.c_params().tobytes() + model.q_min.tobytes() + model.q_max.tobytes()


@dataclasses.dataclass(frozen=True)
class RewardWeights:
    """Base of a task's reward weights (one field per reward term, the task's defaults); the
    fields become floats and must be finite real numbers (of either sign; not bool or str)."""

    def __post_init__(self):
        for field in dataclasses.fields(self):
            x = check_real(f"{type(self).__name__}.{field.name}", getattr(self, field.name))
            object.__setattr__(self, field.name, x)


def check_real(name: str, value, positive: bool = False) -> float:
    """``value`` as a float: a finite real number (``positive``: > 0), by the motion layer's check
    (Cobot7TypeError for a non-number, bool and str too; Cobot7ValueError for NaN, inf or <= 0)."""
    what = "a finite real number" + (" > 0" if positive else "")
    return checks.real(name, value, what, low=0.0 if positive else None, low_open=positive)


#: What a joint limit does in the envs (``joint_limits``): "terminate" (the v0 default: a joint
#: beyond its limit ends the episode) or "enforce" (the plant's limit stops hold the joints, the
#: reward's ``limit_contact`` term costs each joint on a stop and the episode goes on).
JOINT_LIMITS = ("terminate", "enforce")
DEFAULT_JOINT_LIMITS = "terminate"
#: A joint within this distance of a limit, or past it, is on its stop (rad): the engines' stops
#: leave a resting joint on the limit to round-off (ideal, FMU, PyBullet) or past it (MuJoCo).
LIMIT_CONTACT_TOL_RAD = 1e-6


def check_joint_limits(value) -> str:
    """``joint_limits``: one of :data:`JOINT_LIMITS`."""
    if not isinstance(value, str):
        raise Cobot7TypeError(
            f"joint_limits: expected one of {JOINT_LIMITS} (a str), got {value!r} ({type(value).__name__})"
        )
    return require_one_of("joint_limits", value, JOINT_LIMITS)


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
