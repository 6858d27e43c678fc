"""Rigid-body dynamics of the arm, eqs. (20)-(23): Pinocchio-style free functions ``f(model, q, ...)``.

The equation of motion is

    M(q) qdd + C(q, qd) qd + g(q) + b * qd + tau_c * tanh(qd / v_eps) = tau     (eq. 20 + friction)

with M the mass matrix of eq. (21) plus the drives' armature on its diagonal, g the gravity
torques of eq. (22), C the Christoffel Coriolis matrix of eq. (23) (so that Mdot - 2C is
skew-symmetric), b the viscous joint damping ``model.joint_damping`` (the joints' and the gears')
and tau_c the gears' Coulomb friction (docs/model.md#drives; all zero by default, not in the
paper). The friction terms belong to neither C nor g: they appear in :func:`rnea` (the joint
torque needed for a motion) and hence in :func:`forward_dynamics` and :func:`rk4_step`.

Two implementations, which the tests hold equal to ~1e-10:

* ``*_ref``: readable numpy that mirrors the paper's equations literally, built on the centre-of-
  mass Jacobians of :func:`com_jacobians` (and, for C, the analytic dM/dq of
  :func:`mass_matrix_derivatives_ref` fed to the Christoffel symbols of eq. 23). Slow; the
  specification.
* the fast functions (:func:`mass_matrix`/:func:`crba`, :func:`compute_coriolis_matrix`,
  :func:`compute_gravity`, :func:`rnea`, :func:`forward_dynamics`/:func:`aba`,
  :func:`rk4_step`, energies) call the C core ``csrc/c7dyn.c`` through ``cobot7_env._c7``.
  They convert their inputs with :func:`kinematics.check_q` (any real array-like of shape (7,))
  and raise Cobot7TypeError / Cobot7ValueError naming the argument for a bad one (wrong dtype,
  shape, NaN or inf), and PhysicsOverflowError (a ValueError and an OverflowError) naming the
  input(s) when finite inputs overflow the physics (e.g. qd = 1e300): never a NaN or inf result.

Units: rad, rad/s, rad/s^2, N m, J. All vectors are in the base frame 0. Each link's mass,
centre of mass and inertia come from ``model.body_inertials()`` (payload merged into link 7).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, PhysicsOverflowError
from ._core import _c7
from .kinematics import _show, as_real_array, check_q, core_input_error
from .params import N_JOINTS, Model

__all__ = [
    "mass_matrix",
    "crba",
    "compute_coriolis_matrix",
    "compute_gravity",
    "rnea",
    "forward_dynamics",
    "aba",
    "rk4_step",
    "kinetic_energy",
    "potential_energy",
    "com_jacobians",
    "mass_matrix_ref",
    "gravity_ref",
    "mass_matrix_derivatives_ref",
    "christoffel_ref",
    "coriolis_ref",
    "rnea_ref",
]

_N = N_JOINTS
_SHAPE = (_N,)

# --- parameters, input checks and errors ----------------------------------------------------


def _params(model: Model) -> np.ndarray:
    """``model.c_params()`` (computed once per model object and cached there; Model is immutable)."""
    if not isinstance(model, Model):
        raise Cobot7TypeError(f"model: expected a cobot7_env.Model, got {type(model).__name__}")
    return model.c_params()


def _vec(x, name: str) -> np.ndarray:
    """``x`` as a C-contiguous float64 (7,) array (:func:`kinematics.check_q`, the model layer's
    one input conversion); finiteness is checked in C, and :func:`_failure` names the input."""
    return as_real_array(x, name, _SHAPE, 0, False)


def _vec_ref(x, name: str) -> np.ndarray:
    """Like :func:`_vec` but also checks finiteness in numpy (for the reference functions)."""
    return check_q(x, name)


def _dt(dt) -> float:
    """The RK4 step ``dt`` as a float: a real number, finite and > 0."""
    if type(dt) is not float:
        if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real):
            raise Cobot7TypeError(f"dt: expected a real number of seconds, got {type(dt).__name__} {_show(dt)}")
        dt = float(dt)
    if not 0.0 < dt < math.inf:
        raise Cobot7ValueError(f"dt: expected a finite step > 0 s, got {dt}")
    return dt


#: What the C core raises for a non-finite input (ValueError) or an overflowed result.
_CORE_ERRORS = (ValueError, _c7.NonFiniteResultError)


def _failure(fname: str, exc: Exception, call, inputs: dict, mention: tuple = ()) -> Exception:
    """The exception to raise for ``exc`` of the C core in ``fname``: Cobot7ValueError naming a
    non-finite input, or PhysicsOverflowError naming the input(s) whose physics overflowed. Error
    path only: ``call(**inputs)`` re-runs the C function to find which inputs overflow alone
    (the others zero, dt 1 ms). The inputs in ``mention`` are named at the end if not blamed."""
    if not isinstance(exc, _c7.NonFiniteResultError):
        return core_input_error(exc, **inputs)

    def overflows(**changed) -> bool:
        try:
            call(**{**inputs, **changed})
        except _c7.NonFiniteResultError:
            return True
        return False

    neutral = {n: (min(v, 1e-3) if n == "dt" else np.zeros_like(v)) for n, v in inputs.items()}
    suspects = [n for n in inputs if not np.array_equal(inputs[n], neutral[n])]
    blamed = [n for n in suspects if overflows(**{m: neutral[m] for m in suspects if m != n})] or suspects
    what = " and ".join(f"{n} = {_show(inputs[n])}" for n in blamed)
    detail = str(exc).split("(): ", 1)[-1]
    also = "".join(f" ({n} = {_show(inputs[n])})" for n in mention if n not in blamed)
    return PhysicsOverflowError(f"{fname}: {what} overflow{'s' if len(blamed) == 1 else ''}: {detail}{also}")


# --- fast functions (C core) ----------------------------------------------------------------


def mass_matrix(model: Model, q) -> np.ndarray:
    """M(q) (7, 7), eq. (21) with the drives' armature on its diagonal, kg m^2 (composite-rigid-
    body algorithm in C)."""
    p, out, q = _params(model), np.empty((_N, _N)), _vec(q, "q")
    try:
        _c7.mass_matrix(p, q, out)
    except _CORE_ERRORS as exc:
        raise _failure("mass_matrix", exc, lambda q: _c7.mass_matrix(p, q, out), {"q": q}) from None
    return out


crba = mass_matrix


def compute_gravity(model: Model, q) -> np.ndarray:
    """g(q) (7,), eq. (22): g = -sum_i m_i J_Ti^T g0, N m."""
    p, out, q = _params(model), np.empty(_N), _vec(q, "q")
    try:
        _c7.gravity(p, q, out)
    except _CORE_ERRORS as exc:
        raise _failure("compute_gravity", exc, lambda q: _c7.gravity(p, q, out), {"q": q}) from None
    return out


def compute_coriolis_matrix(model: Model, q, qd) -> np.ndarray:
    """C(q, qd) (7, 7), the Christoffel matrix of eq. (23) (Mdot - 2C skew), N m s.

    Computed exactly (not by differences) with the Christoffel-consistent factorisation of
    Echeandia & Wensing (2021): per link, C += m Jv^T dJv + Jw^T (Ic dJw + B(w) Jw).
    """
    p, out, q, qd = _params(model), np.empty((_N, _N)), _vec(q, "q"), _vec(qd, "qd")
    try:
        _c7.coriolis(p, q, qd, out)
    except _CORE_ERRORS as exc:
        raise _failure(
            "compute_coriolis_matrix", exc, lambda q, qd: _c7.coriolis(p, q, qd, out), {"q": q, "qd": qd}
        ) from None
    return out


def rnea(model: Model, q, qd, qdd) -> np.ndarray:
    """Inverse dynamics tau = M qdd + C qd + g + b * qd + tau_c * tanh(qd / v_eps) (7,), N m
    (recursive Newton-Euler).

    Includes the viscous friction b = ``model.joint_damping`` and the drives' armature (in M) and
    Coulomb friction tau_c: tau is the torque the joint actuators must supply.
    """
    p, out = _params(model), np.empty(_N)
    q, qd, qdd = _vec(q, "q"), _vec(qd, "qd"), _vec(qdd, "qdd")
    try:
        _c7.rnea(p, q, qd, qdd, out)
    except _CORE_ERRORS as exc:
        raise _failure(
            "rnea", exc, lambda q, qd, qdd: _c7.rnea(p, q, qd, qdd, out), {"q": q, "qd": qd, "qdd": qdd}
        ) from None
    return out


def forward_dynamics(model: Model, q, qd, tau) -> np.ndarray:
    """qdd = M^{-1} (tau - C qd - g - b * qd - tau_c * tanh(qd / v_eps)) (7,), rad/s^2 (Cholesky
    solve in C; M with the drives' armature).

    Raises PhysicsOverflowError if qdd is not finite, RuntimeError if M(q) is not positive definite.
    """
    p, out = _params(model), np.empty(_N)
    q, qd, tau = _vec(q, "q"), _vec(qd, "qd"), _vec(tau, "tau")
    try:
        _c7.forward_dynamics(p, q, qd, tau, out)
    except _CORE_ERRORS as exc:
        raise _failure(
            "forward_dynamics",
            exc,
            lambda q, qd, tau: _c7.forward_dynamics(p, q, qd, tau, out),
            {"q": q, "qd": qd, "tau": tau},
        ) from None
    return out


aba = forward_dynamics


def rk4_step(model: Model, q, qd, tau, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of length ``dt`` (s) of the forward dynamics, tau held constant.

    Returns (q_next, qd_next). Raises PhysicsOverflowError naming the input(s) and the RK4 stage
    if a stage state or acceleration, or the result, is not finite.
    """
    p, dt, q_out, qd_out = _params(model), _dt(dt), np.empty(_N), np.empty(_N)
    q, qd, tau = _vec(q, "q"), _vec(qd, "qd"), _vec(tau, "tau")
    try:
        _c7.rk4_step(p, q, qd, tau, dt, q_out, qd_out)
    except _CORE_ERRORS as exc:
        raise _failure(
            "rk4_step",
            exc,
            lambda q, qd, tau, dt: _c7.rk4_step(p, q, qd, tau, dt, np.empty(_N), np.empty(_N)),
            {"q": q, "qd": qd, "tau": tau, "dt": dt},
            ("dt",),
        ) from None
    return q_out, qd_out


def kinetic_energy(model: Model, q, qd) -> float:
    """T = 1/2 qd^T M(q) qd, J."""
    p, q, qd = _params(model), _vec(q, "q"), _vec(qd, "qd")
    try:
        return _c7.kinetic_energy(p, q, qd)
    except _CORE_ERRORS as exc:
        raise _failure("kinetic_energy", exc, lambda q, qd: _c7.kinetic_energy(p, q, qd), {"q": q, "qd": qd}) from None


def potential_energy(model: Model, q) -> float:
    """V = -sum_i m_i g0 . p_ci, J, zero at the base origin; dV/dq = g(q) and T + V is conserved
    in free undamped motion."""
    p, q = _params(model), _vec(q, "q")
    try:
        return _c7.potential_energy(p, q)
    except _CORE_ERRORS as exc:
        raise _failure("potential_energy", exc, lambda q: _c7.potential_energy(p, q), {"q": q}) from None


# --- numpy reference: the paper's equations, literally -------------------------------------


def _frames_ref(model: Model, q: np.ndarray) -> np.ndarray:
    """T_k^0(q), k = 0..7, eqs. (1)-(2): (8, 4, 4)."""
    T = np.empty((_N + 1, 4, 4))
    T[0] = np.eye(4)
    for i in range(_N):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(model.alpha[i]), np.sin(model.alpha[i])
        a, d = model.a[i], model.d[i]
        A = np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
        )
        T[i + 1] = T[i] @ A
    return T


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _link_terms(model: Model, q: np.ndarray):
    """Frames (8, 4, 4), masses (7,), world centres of mass p_ci (7, 3) and world-axes inertias
    R_i I_Ci R_i^T (7, 3, 3) of the links (payload merged into link 7)."""
    T = _frames_ref(model, q)
    mass, com, inertia = model.body_inertials()
    R = T[1:, :3, :3]
    pc = T[1:, :3, 3] + np.einsum("lab,lb->la", R, com)
    Ic = R @ inertia @ R.transpose(0, 2, 1)
    return T, mass, pc, Ic


def com_jacobians(model: Model, q) -> np.ndarray:
    """[J_Ti; J_Ri] of each link's centre of mass, (7, 6, 7), base frame (docs/model.md#equations).

    Column j <= i of link i: J_T = z_{j-1} x (p_ci - r_{O,j-1}), J_R = z_{j-1}; columns after i
    are zero (eqs. 6-7 applied to the centre of mass).
    """
    q = _vec_ref(q, "q")
    T, _, pc, _ = _link_terms(model, q)
    return _com_jacobians(T, pc)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors: np.cross's products and differences (the same bits) without its axis
    handling, which took 7/8 of the references' time (issue 29's cross-check reference: 22 s)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _com_jacobians(T: np.ndarray, pc: np.ndarray) -> np.ndarray:
    z, o = T[:, :3, 2], T[:, :3, 3]
    J = np.zeros((_N, 6, _N))
    for i in range(_N):  # link i + 1
        for j in range(i + 1):  # joint j + 1: axis z_j through o_j (0-based frames)
            J[i, :3, j] = _cross(z[j], pc[i] - o[j])
            J[i, 3:, j] = z[j]
    return J


def mass_matrix_ref(model: Model, q) -> np.ndarray:
    """Eq. (21): M = sum_i m_i J_Ti^T J_Ti + J_Ri^T R_i I_Ci R_i^T J_Ri, + diag(armature)."""
    q = _vec_ref(q, "q")
    T, mass, pc, Ic = _link_terms(model, q)
    J = _com_jacobians(T, pc)
    M = np.zeros((_N, _N))
    for i in range(_N):
        JT, JR = J[i, :3], J[i, 3:]
        M += mass[i] * JT.T @ JT + JR.T @ Ic[i] @ JR
    if model.has_drives:  # the rotors' reflected inertia (docs/model.md#drives)
        M += np.diag(model.armature)
    return M


def gravity_ref(model: Model, q) -> np.ndarray:
    """Eq. (22): g = -sum_i m_i J_Ti^T g0."""
    q = _vec_ref(q, "q")
    T, mass, pc, _ = _link_terms(model, q)
    J = _com_jacobians(T, pc)
    return -sum((mass[i] * J[i, :3].T @ model.gravity for i in range(_N)), np.zeros(_N))


def mass_matrix_derivatives_ref(model: Model, q) -> np.ndarray:
    """dM/dq, (7, 7, 7) with ``dM[k] = dM/dq_k`` (i.e. dM[k, i, j] = d m_ij / d q_k), analytic.

    Differentiates each term of eq. (21). For link l and its columns j <= l (paper indices,
    joint i has axis z_{i-1} through r_{O,i-1}):
      d z_{j-1}/dq_i   = z_{i-1} x z_{j-1}                          for i < j, else 0;
      d J_Tj/dq_i      = z_{i-1} x J_Tj                             for i <= j,
                       = z_{j-1} x (z_{i-1} x (p_cl - r_{O,i-1}))   for j < i <= l;
      d (R I R^T)/dq_i = [z_{i-1}]x Ic - Ic [z_{i-1}]x              for i <= l;
    and everything of link l is independent of q_i for i > l.
    """
    q = _vec_ref(q, "q")
    T, mass, pc, Ic = _link_terms(model, q)
    J = _com_jacobians(T, pc)
    z, o = T[:, :3, 2], T[:, :3, 3]
    dM = np.zeros((_N, _N, _N))
    for l in range(_N):  # noqa: E741  (the link index l of the sum over links, eq. (21))
        JT, JR = J[l, :3], J[l, 3:]
        for i in range(l + 1):  # derivative w.r.t. q_{i+1}
            dJT = np.zeros((3, _N))
            dJR = np.zeros((3, _N))
            for j in range(l + 1):
                if i < j:
                    dJR[:, j] = _cross(z[i], z[j])
                if i <= j:
                    dJT[:, j] = _cross(z[i], JT[:, j])
                else:
                    dJT[:, j] = _cross(z[j], _cross(z[i], pc[l] - o[i]))
            S = _skew(z[i])
            dIc = S @ Ic[l] - Ic[l] @ S
            dM[i] += mass[l] * (dJT.T @ JT + JT.T @ dJT) + dJR.T @ Ic[l] @ JR + JR.T @ Ic[l] @ dJR + JR.T @ dIc @ JR
    return dM


def christoffel_ref(model: Model, q) -> np.ndarray:
    """Christoffel symbols of the first kind, eq. (23): c[i, j, k] = c_ijk (7, 7, 7)."""
    dM = mass_matrix_derivatives_ref(model, q)  # dM[k, i, j] = d m_ij / d q_k
    d = dM.transpose(1, 2, 0)  # d[i, j, k] = d m_ij / d q_k
    # c_ijk = 1/2 (d m_ij/dq_k + d m_ik/dq_j - d m_jk/dq_i)
    return 0.5 * (d + d.transpose(0, 2, 1) - d.transpose(2, 0, 1))


def coriolis_ref(model: Model, q, qd) -> np.ndarray:
    """Eq. (23): C_ij = sum_k c_ijk qd_k, from the analytic dM/dq."""
    qd = _vec_ref(qd, "qd")
    return christoffel_ref(model, q) @ qd


def rnea_ref(model: Model, q, qd, qdd) -> np.ndarray:
    """tau = M qdd + C qd + g + b * qd + tau_c * tanh(qd / v_eps) from the references of eqs.
    (21)-(23) (M with the armature, b the joints' and the gears' viscous friction)."""
    q, qd, qdd = _vec_ref(q, "q"), _vec_ref(qd, "qd"), _vec_ref(qdd, "qdd")
    tau = (
        mass_matrix_ref(model, q) @ qdd
        + coriolis_ref(model, q, qd) @ qd
        + gravity_ref(model, q)
        + model.joint_damping * qd
    )
    return tau + model.gear_coulomb * np.tanh(qd / model.coulomb_velocity) if model.has_drives else tau
