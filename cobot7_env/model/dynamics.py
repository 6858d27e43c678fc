"""Rigid-body dynamics of the arm, eqs. (20)-(23): Pinocchio-style free functions ``f(model, q, ...)``.

The equation of motion is

    M(q) qdd + C(q, qd) qd + g(q) + b * qd = tau                                  (eq. 20 + damping)

with M the mass matrix of eq. (21), g the gravity torques of eq. (22), C the Christoffel
Coriolis matrix of eq. (23) (so that Mdot - 2C is skew-symmetric) and b the viscous joint
damping ``model.damping`` (zero by default; not in the paper). The damping term belongs to
neither C nor g: it appears in :func:`rnea` (the joint torque needed for a motion) and hence in
:func:`forward_dynamics` and :func:`rk4_step`.

Two implementations, which the tests hold equal to ~1e-10:

* ``*_ref``: readable numpy that mirrors the paper's equations literally, built on the centre-of-
  mass Jacobians of :func:`com_jacobians` (and, for C, the analytic dM/dq of
  :func:`mass_matrix_derivatives_ref` fed to the Christoffel symbols of eq. 23). Slow; the
  specification.
* the fast functions (:func:`mass_matrix`/:func:`crba`, :func:`compute_coriolis_matrix`,
  :func:`compute_gravity`, :func:`rnea`, :func:`forward_dynamics`/:func:`aba`,
  :func:`rk4_step`, energies) call the C core ``csrc/c7dyn.c`` through ``cobot7_env._c7``.
  They check their inputs (shape (7,), finite) and raise ``ValueError`` naming the argument.

Units: rad, rad/s, rad/s^2, N m, J. All vectors are in the base frame 0. Each link's mass,
centre of mass and inertia come from ``model.body_inertials()`` (payload merged into link 7).
"""
from __future__ import annotations

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError
from .params import N_JOINTS, Model

from ._core import _c7

__all__ = [
    "mass_matrix", "crba", "compute_coriolis_matrix", "compute_gravity", "rnea",
    "forward_dynamics", "aba", "rk4_step", "kinetic_energy", "potential_energy",
    "com_jacobians", "mass_matrix_ref", "gravity_ref", "mass_matrix_derivatives_ref",
    "christoffel_ref", "coriolis_ref", "rnea_ref",
]

_N = N_JOINTS
_SHAPE = (_N,)

# --- parameters and input checks ------------------------------------------------------------

def _params(model: Model) -> np.ndarray:
    """``model.c_params()`` (computed once per model object and cached there; Model is immutable)."""
    if not isinstance(model, Model):
        raise Cobot7TypeError(f"model: expected a cobot7_env.Model, got {type(model).__name__}")
    return model.c_params()


def _vec(x, name: str) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (7,). Finiteness is checked in C."""
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise Cobot7ValueError(f"{name}: not a numeric array ({exc})") from None
    if a.shape != _SHAPE:
        raise Cobot7ValueError(f"{name}: expected shape (7,), got {a.shape}")
    return a


def _vec_ref(x, name: str) -> np.ndarray:
    """Like :func:`_vec` but also checks finiteness in numpy (for the reference functions)."""
    a = _vec(x, name)
    if not np.all(np.isfinite(a)):
        raise Cobot7ValueError(f"{name}: contains a non-finite value {a.tolist()}")
    return a


# --- fast functions (C core) ----------------------------------------------------------------

def mass_matrix(model: Model, q) -> np.ndarray:
    """M(q) (7, 7), eq. (21), kg m^2 (composite-rigid-body algorithm in C)."""
    out = np.empty((_N, _N))
    _c7.mass_matrix(_params(model), _vec(q, "q"), out)
    return out


crba = mass_matrix


def compute_gravity(model: Model, q) -> np.ndarray:
    """g(q) (7,), eq. (22): g = -sum_i m_i J_Ti^T g0, N m."""
    out = np.empty(_N)
    _c7.gravity(_params(model), _vec(q, "q"), out)
    return out


def compute_coriolis_matrix(model: Model, q, qd) -> np.ndarray:
    """C(q, qd) (7, 7), the Christoffel matrix of eq. (23) (Mdot - 2C skew), N m s.

    Computed exactly (not by differences) with the Christoffel-consistent factorisation of
    Echeandia & Wensing (2021): per link, C += m Jv^T dJv + Jw^T (Ic dJw + B(w) Jw).
    """
    out = np.empty((_N, _N))
    _c7.coriolis(_params(model), _vec(q, "q"), _vec(qd, "qd"), out)
    return out


def rnea(model: Model, q, qd, qdd) -> np.ndarray:
    """Inverse dynamics tau = M qdd + C qd + g + b * qd (7,), N m (recursive Newton-Euler).

    Includes the viscous joint damping b = ``model.damping``: tau is the torque the joint
    actuators must supply.
    """
    out = np.empty(_N)
    _c7.rnea(_params(model), _vec(q, "q"), _vec(qd, "qd"), _vec(qdd, "qdd"), out)
    return out


def forward_dynamics(model: Model, q, qd, tau) -> np.ndarray:
    """qdd = M^{-1} (tau - C qd - g - b * qd) (7,), rad/s^2 (Cholesky solve in C).

    Raises RuntimeError if M(q) is not positive definite.
    """
    out = np.empty(_N)
    _c7.forward_dynamics(_params(model), _vec(q, "q"), _vec(qd, "qd"), _vec(tau, "tau"), out)
    return out


aba = forward_dynamics


def rk4_step(model: Model, q, qd, tau, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of length ``dt`` (s) of the forward dynamics, tau held constant.

    Returns (q_next, qd_next).
    """
    dt = float(dt)
    if not dt > 0.0 or dt == float("inf"):
        raise Cobot7ValueError(f"dt: must be finite and > 0, got {dt}")
    q_out, qd_out = np.empty(_N), np.empty(_N)
    _c7.rk4_step(_params(model), _vec(q, "q"), _vec(qd, "qd"), _vec(tau, "tau"), dt,
                 q_out, qd_out)
    return q_out, qd_out


def kinetic_energy(model: Model, q, qd) -> float:
    """T = 1/2 qd^T M(q) qd, J."""
    return _c7.kinetic_energy(_params(model), _vec(q, "q"), _vec(qd, "qd"))


def potential_energy(model: Model, q) -> float:
    """V = -sum_i m_i g0 . p_ci, J, zero at the base origin; dV/dq = g(q) and T + V is conserved
    in free undamped motion."""
    return _c7.potential_energy(_params(model), _vec(q, "q"))


# --- numpy reference: the paper's equations, literally -------------------------------------

def _frames_ref(model: Model, q: np.ndarray) -> np.ndarray:
    """T_k^0(q), k = 0..7, eqs. (1)-(2): (8, 4, 4)."""
    T = np.empty((_N + 1, 4, 4))
    T[0] = np.eye(4)
    for i in range(_N):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(model.alpha[i]), np.sin(model.alpha[i])
        a, d = model.a[i], model.d[i]
        A = np.array([[ct, -st * ca, st * sa, a * ct],
                      [st, ct * ca, -ct * sa, a * st],
                      [0.0, sa, ca, d],
                      [0.0, 0.0, 0.0, 1.0]])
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
    """[J_Ti; J_Ri] of each link's centre of mass, (7, 6, 7), base frame (SPEC section 2).

    Column j <= i of link i: J_T = z_{j-1} x (p_ci - r_{O,j-1}), J_R = z_{j-1}; columns after i
    are zero (eqs. 6-7 applied to the centre of mass).
    """
    q = _vec_ref(q, "q")
    T, _, pc, _ = _link_terms(model, q)
    return _com_jacobians(T, pc)


def _com_jacobians(T: np.ndarray, pc: np.ndarray) -> np.ndarray:
    z, o = T[:, :3, 2], T[:, :3, 3]
    J = np.zeros((_N, 6, _N))
    for i in range(_N):            # link i + 1
        for j in range(i + 1):     # joint j + 1: axis z_j through o_j (0-based frames)
            J[i, :3, j] = np.cross(z[j], pc[i] - o[j])
            J[i, 3:, j] = z[j]
    return J


def mass_matrix_ref(model: Model, q) -> np.ndarray:
    """Eq. (21): M = sum_i m_i J_Ti^T J_Ti + J_Ri^T R_i I_Ci R_i^T J_Ri."""
    q = _vec_ref(q, "q")
    T, mass, pc, Ic = _link_terms(model, q)
    J = _com_jacobians(T, pc)
    M = np.zeros((_N, _N))
    for i in range(_N):
        JT, JR = J[i, :3], J[i, 3:]
        M += mass[i] * JT.T @ JT + JR.T @ Ic[i] @ JR
    return M


def gravity_ref(model: Model, q) -> np.ndarray:
    """Eq. (22): g = -sum_i m_i J_Ti^T g0."""
    q = _vec_ref(q, "q")
    T, mass, pc, _ = _link_terms(model, q)
    J = _com_jacobians(T, pc)
    return -sum(mass[i] * J[i, :3].T @ model.gravity for i in range(_N))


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
    for l in range(_N):
        JT, JR = J[l, :3], J[l, 3:]
        for i in range(l + 1):                     # derivative w.r.t. q_{i+1}
            dJT = np.zeros((3, _N))
            dJR = np.zeros((3, _N))
            for j in range(l + 1):
                if i < j:
                    dJR[:, j] = np.cross(z[i], z[j])
                if i <= j:
                    dJT[:, j] = np.cross(z[i], JT[:, j])
                else:
                    dJT[:, j] = np.cross(z[j], np.cross(z[i], pc[l] - o[i]))
            S = _skew(z[i])
            dIc = S @ Ic[l] - Ic[l] @ S
            dM[i] += (mass[l] * (dJT.T @ JT + JT.T @ dJT)
                      + dJR.T @ Ic[l] @ JR + JR.T @ Ic[l] @ dJR + JR.T @ dIc @ JR)
    return dM


def christoffel_ref(model: Model, q) -> np.ndarray:
    """Christoffel symbols of the first kind, eq. (23): c[i, j, k] = c_ijk (7, 7, 7)."""
    dM = mass_matrix_derivatives_ref(model, q)   # dM[k, i, j] = d m_ij / d q_k
    d = dM.transpose(1, 2, 0)                    # d[i, j, k] = d m_ij / d q_k
    # c_ijk = 1/2 (d m_ij/dq_k + d m_ik/dq_j - d m_jk/dq_i)
    return 0.5 * (d + d.transpose(0, 2, 1) - d.transpose(2, 0, 1))


def coriolis_ref(model: Model, q, qd) -> np.ndarray:
    """Eq. (23): C_ij = sum_k c_ijk qd_k, from the analytic dM/dq."""
    qd = _vec_ref(qd, "qd")
    return christoffel_ref(model, q) @ qd


def rnea_ref(model: Model, q, qd, qdd) -> np.ndarray:
    """tau = M qdd + C qd + g + b * qd from the references of eqs. (21)-(23)."""
    q, qd, qdd = _vec_ref(q, "q"), _vec_ref(qd, "qd"), _vec_ref(qdd, "qdd")
    return (mass_matrix_ref(model, q) @ qdd + coriolis_ref(model, q, qd) @ qd
            + gravity_ref(model, q) + model.damping * qd)
