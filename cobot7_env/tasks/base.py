"""What every task shares: the joint reference the expert tracks, and the checks of the reward
weights and of the ``joint_limits`` option. The features a task's observation and reward are built
from (and the joint-limit reward terms) are :mod:`cobot7_env.tasks.features`.

A task's reference is a Cartesian trajectory (docs/model.md#cases timing law) plus the joint trajectory
the paper's CLIK (eq. 19, with its null-space joint-limit term) turns it into. The joint trajectory is
integrated with RK4 at ``knot_dt`` (10 ms) by :func:`cobot7_env.motion.clik.clik` and interpolated to every
1 ms physics tick with quintic Hermite polynomials on (q, qdot, qddot) at the knots: 4 CLIK evaluations per
10 ms instead of 40, and an end-effector error of the interpolated reference below 1e-7 m on the
paper's paths (tests/envs/test_expert.py checks the tracking end to end).

That joint part runs in C, csrc/c7ref.c c7_task_reference, the function the policy FMU calls too
(so that the env's reference and the FMU's are the same bits by construction); the numpy pipeline
(:func:`joint_reference_numpy`: :func:`cobot7_env.motion.clik.clik`, then :func:`hermite`) is its
oracle (tests/tasks/test_c7ref.py), and raises the errors: a reference the C refuses is run again
there, which raises the exception and message it always has.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, order_of, require_one_of
from ..model import kinematics as kin
from ..model._core import _c7
from ..model.params import N_JOINTS, Model
from ..motion import checks
from ..motion import clik as ik
from ..motion.workspace import FLOOR_Z_M, PITCH_COS_MIN, reach_radius, shoulder

KNOT_DT_S = 0.01
#: The knot CLIK's tracking bounds: at 10 ms knots the paper's law reaches ~1.2e-6 m on the tasks'
#: paths (measured over 400 random paths and Reach lines), above clik()'s 1 ms defaults.
KNOT_POSITION_TOL_M, KNOT_ORIENTATION_TOL_RAD = 1e-4, 1e-3
#: Most ticks in one reference: it holds 43 float64 per tick (pose, rate, rotation, q, qd, qdd,
#: time), so 10^6 ticks (1000 s at 1 kHz) are ~350 MB.
MAX_REFERENCE_TICKS = 1_000_000
_REFERENCE_BYTES_PER_TICK = 43 * 8


def check_reference_ticks(name: str, t_f: float, dt: float) -> int:
    """The number of ticks of a reference of ``t_f`` s at ``dt`` s (given as ``name``), refused
    beyond :data:`MAX_REFERENCE_TICKS` with what it would cost."""
    ticks = t_f / dt
    if not ticks <= MAX_REFERENCE_TICKS:
        raise Cobot7ValueError(
            f"{name} = {t_f!r} s: {order_of(ticks)} ticks of reference at dt = {dt:g} s "
            f"({order_of(ticks * _REFERENCE_BYTES_PER_TICK)} bytes); expected at most {order_of(MAX_REFERENCE_TICKS)} "
            f"ticks ({MAX_REFERENCE_TICKS * dt:g} s at this dt)"
        )
    return int(round(ticks))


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
    pw = _powers((t - t_knots[i])[:, None] / h)  # (m, 6): s^0..s^5
    m, dims = len(pw), coeff.shape[2]
    if dims < 2 or coeff.dtype != np.float64 or pw.dtype != np.float64 or h.dtype != np.float64:
        return _hermite_eval(pw, coeff[i], h)
    val, d1, d2 = np.empty((m, dims)), np.empty((m, dims)), np.empty((m, dims))
    _c7.hermite_eval(pw, coeff, i.astype(np.float64), np.ascontiguousarray(h), val, d1, d2, m, dims, len(coeff))
    return val, d1, d2


def _powers(s: np.ndarray) -> np.ndarray:
    """s^0..s^5 (m, 6) of s (m, 1) by repeated products, s^k = s^(k-1) * s: IEEE products, so
    the same bits in numpy and in C (csrc/c7ref.c). Not ``s ** np.arange(6)``: numpy's power
    calls SVML's pow on AVX-512 machines and libm's elsewhere, which differ in the last bit."""
    pw = np.empty((len(s), 6))
    pw[:, 0] = 1.0
    for k in range(1, 6):
        pw[:, k] = pw[:, k - 1] * s[:, 0]
    return pw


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
    n = check_reference_ticks("trajectory.t_f", trajectory.t_f, dt)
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
        model, trajectory, q0, t = self.model, self.trajectory, self.q0, self.t
        c_path = getattr(trajectory, "_c_path", None)
        if c_path is not None and q0.shape == (N_JOINTS,) and np.isfinite(q0).all():
            q, qd, qdd = (np.empty((len(t), N_JOINTS)) for _ in range(3))
            dt = float(t[1]) if len(t) > 1 else 1.0  # t = k dt (make_reference): t[1] is dt
            ropts = reference_opts(model, self.knot_dt)
            rc = _c7.task_reference(
                model.c_params(), knot_clik_opts(model), ropts, c_path(), q0, dt, q, qd, qdd, len(t)
            )
            if rc == 0:
                return _frozen((q, qd, qdd))
            joint_reference_numpy(model, trajectory, q0, t, self.knot_dt)  # raises the refusal's error
            raise RuntimeError(f"c7_task_reference refused (c7 error {rc}) a reference the numpy pipeline accepts")
        return _frozen(joint_reference_numpy(model, trajectory, q0, t, self.knot_dt))


def knot_clik_opts(model: Model) -> np.ndarray:
    """The knot CLIK's options (csrc/c7clik.h): the default ClikConfig's, packed for ``model``."""
    opts = ik._pack_opts(model, ik.ClikConfig())
    assert opts is not None  # the default objectives are JointMidrange: the compiled law applies
    return opts


def reference_opts(model: Model, knot_dt: float = KNOT_DT_S) -> np.ndarray:
    """The options of csrc/c7ref.h: the knot step, the knot CLIK's tracking bounds and
    ``model``'s workspace (motion/workspace.py: the reach sphere, the pitch margin, the floor)."""
    ropts = np.empty(_c7.REF_NOPTS)
    ropts[_c7.REF_KNOT_DT] = knot_dt
    ropts[_c7.REF_POS_TOL] = KNOT_POSITION_TOL_M
    ropts[_c7.REF_ORI_TOL] = KNOT_ORIENTATION_TOL_RAD
    ropts[_c7.REF_CENTRE : _c7.REF_CENTRE + 3] = shoulder(model)
    ropts[_c7.REF_REACH] = reach_radius(model)
    ropts[_c7.REF_PITCH_COS] = PITCH_COS_MIN
    ropts[_c7.REF_FLOOR_Z] = FLOOR_Z_M
    return ropts


def joint_reference_numpy(model: Model, trajectory, q0: np.ndarray, t: np.ndarray, knot_dt: float = KNOT_DT_S):
    """The joint reference (q, qd, qdd) at the times ``t`` in numpy (the oracle of csrc/c7ref.c,
    and where its errors are raised): :func:`cobot7_env.motion.clik.clik` at the knots, then
    :func:`hermite`."""
    n_knots = max(int(round(trajectory.t_f / knot_dt)), 1)
    res = ik.clik(
        model,
        _Retimed(trajectory, trajectory.t_f / n_knots),
        q0,
        dt=trajectory.t_f / n_knots,
        position_tol=KNOT_POSITION_TOL_M,
        orientation_tol=KNOT_ORIENTATION_TOL_RAD,
    )
    return hermite(res.t, res.q, res.qd, res.qdd, t)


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
    fields become floats and must be finite real numbers (of either sign; not bool or str) of at
    most MAX_REWARD_WEIGHT in size."""

    def __post_init__(self):
        for field in dataclasses.fields(self):
            x = check_weight(f"{type(self).__name__}.{field.name}", getattr(self, field.name))
            object.__setattr__(self, field.name, x)


#: Largest reward weight, either sign: a term is at most ~10^13 on a state within the plants'
#: runaway bounds (plants/base.py), so a weighted sum stays far inside float64 (a weight of 1e308
#: times a term of 2 is inf).
MAX_REWARD_WEIGHT = 1e6


def check_weight(name: str, value) -> float:
    """A reward weight: a finite real number in [-MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT]."""
    bound = f"{MAX_REWARD_WEIGHT:g}"
    what = f"a finite real number in [-{bound}, {bound}] (a larger weight overflows the reward)"
    return checks.real(name, value, what, low=-MAX_REWARD_WEIGHT, high=MAX_REWARD_WEIGHT)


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


def check_joint_limits(value) -> str:
    """``joint_limits``: one of :data:`JOINT_LIMITS`."""
    if not isinstance(value, str):
        raise Cobot7TypeError(
            f"joint_limits: expected one of {JOINT_LIMITS} (a str), got {value!r} ({type(value).__name__})"
        )
    return require_one_of("joint_limits", value, JOINT_LIMITS)
