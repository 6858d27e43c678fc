"""Exact dynamics derivatives of cobot7_env/csrc/c7deriv.c (for the FMU's directional
derivatives): against Pinocchio's analytical derivatives on urdf/cobot7.urdf, against central
differences of c7_forward_dynamics, against c7_mass_matrix / c7_rnea, and the error codes.

c7deriv.c and c7dyn.c are compiled here into a temporary shared library and called by ctypes."""
from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest

from cobot7_env.export.urdf import REPO_URDF
from cobot7_env.model import Model

from ..conftest import random_q

N = 7
CSRC = REPO_URDF.parents[1] / "cobot7_env" / "csrc"
C7_OK, C7_ERR_NULL, C7_ERR_NOT_PD, C7_ERR_NONFINITE_INPUT = 0, 1, 2, 4
DAMPING = [0.5, 0.4, 0.3, 0.3, 0.2, 0.1, 0.05]
MODELS = {"undamped": Model.default(), "damped": Model.default().replace(damping=DAMPING)}
_P = ctypes.POINTER(ctypes.c_double)


def _ptr(a):
    return None if a is None else a.ctypes.data_as(_P)


class Lib:
    """The C functions with numpy in and out (outputs prefilled with NaN: unwritten shows)."""

    def __init__(self, path):
        self.dll = ctypes.CDLL(str(path))
        for name in ("c7_rnea_derivatives", "c7_forward_dynamics_derivatives", "c7_rnea",
                     "c7_forward_dynamics", "c7_mass_matrix"):
            getattr(self.dll, name).restype = ctypes.c_int

    def call(self, name, *args):
        return getattr(self.dll, name)(*[_ptr(a) for a in args])

    def fdd(self, p, q, qd, tau):
        """(qdd, dqdd_dq, dqdd_dqd, Minv) of c7_forward_dynamics_derivatives."""
        out = [np.full(N, np.nan)] + [np.full((N, N), np.nan) for _ in range(3)]
        assert self.call("c7_forward_dynamics_derivatives", p, q, qd, tau, *out) == C7_OK
        return out

    def rnead(self, p, q, qd, qdd):
        """(tau, dtau_dq, dtau_dqd) of c7_rnea_derivatives."""
        out = [np.full(N, np.nan), np.full((N, N), np.nan), np.full((N, N), np.nan)]
        assert self.call("c7_rnea_derivatives", p, q, qd, qdd, *out) == C7_OK
        return out

    def vec(self, name, p, *args):
        out = np.full(N * N if name == "c7_mass_matrix" else N, np.nan)
        assert self.call(name, p, *args, out) == C7_OK
        return out.reshape(N, N) if name == "c7_mass_matrix" else out


@pytest.fixture(scope="module")
def lib(tmp_path_factory, c_compiler) -> Lib:
    so = tmp_path_factory.mktemp("c7deriv") / "libc7deriv.so"
    subprocess.run([c_compiler, "-std=c99", "-O2", "-fPIC", "-shared", str(CSRC / "c7deriv.c"),
                    str(CSRC / "c7dyn.c"), "-o", str(so), "-lm"], check=True)
    return Lib(so)


def _states(model: Model, n: int, seed: int):
    """n (q, qd, tau): in-limit q (conftest.random_q), |qd| <= 2 rad/s, |tau| <= 30 N m."""
    rng = np.random.default_rng(seed + 1000)
    return [(q, rng.uniform(-2, 2, N), rng.uniform(-30, 30, N)) for q in random_q(model, n, seed)]


def _rel(a, ref) -> float:
    """max |a - ref| / max |ref| (elementwise error on the scale of the reference)."""
    assert np.all(np.isfinite(a)) and np.abs(ref).max() > 0
    return float(np.abs(a - ref).max() / np.abs(ref).max())


# --- against Pinocchio ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pin_model():
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(REPO_URDF))
    return pin, model, model.createData()


def _sym_upper(A):
    return np.triu(A) + np.triu(A, 1).T


def test_urdf_matches_c_model_in_pinocchio(lib, pin_model):
    """Precondition of the comparisons: same joint order, zero offsets, gravity, inertias."""
    pin, pm, pd = pin_model
    model = MODELS["undamped"]
    p = model.c_params()
    assert pm.nq == pm.nv == N
    np.testing.assert_array_equal(pm.gravity.linear, model.gravity)
    for q, qd, tau in _states(model, 20, seed=1):
        qdd = np.random.default_rng(int(1e3 * q[0]) % 1000).uniform(-5, 5, N)
        assert _rel(lib.vec("c7_rnea", p, q, qd, qdd), pin.rnea(pm, pd, q, qd, qdd)) <= 1e-12
        assert _rel(lib.vec("c7_mass_matrix", p, q), _sym_upper(pin.crba(pm, pd, q))) <= 1e-12


@pytest.mark.parametrize("name", list(MODELS))
def test_forward_dynamics_derivatives_match_pinocchio_aba_derivatives(lib, pin_model, name):
    """Pinocchio has no viscous damping: qdd = ABA(q, qd, tau - b qd), so
    d qdd/d qd = ddq_dv - Minv diag(b); d qdd/d q = ddq_dq; d qdd/d tau = Minv."""
    pin, pm, pd = pin_model
    model = MODELS[name]
    p, b = model.c_params(), model.damping
    worst = 0.0
    for q, qd, tau in _states(model, 24, seed=2):
        qdd, dq, dqd, Minv = lib.fdd(p, q, qd, tau)
        pin.computeABADerivatives(pm, pd, q, qd, tau - b * qd)
        pMinv = _sym_upper(pd.Minv)
        errs = [_rel(qdd, pd.ddq), _rel(dq, pd.ddq_dq), _rel(dqd, pd.ddq_dv - pMinv @ np.diag(b)),
                _rel(Minv, pMinv)]
        worst = max(worst, *errs)
        assert max(errs) <= 1e-9, (name, q, qd, tau, errs)
    assert worst > 0.0  # the comparison is not vacuous (two independent computations)


@pytest.mark.parametrize("name", list(MODELS))
def test_rnea_derivatives_match_pinocchio_rnea_derivatives(lib, pin_model, name):
    pin, pm, pd = pin_model
    model = MODELS[name]
    p, b = model.c_params(), model.damping
    rng = np.random.default_rng(3)
    for q, qd, _ in _states(model, 24, seed=3):
        qdd = rng.uniform(-5, 5, N)
        tau, dq, dqd = lib.rnead(p, q, qd, qdd)
        pin.computeRNEADerivatives(pm, pd, q, qd, qdd)
        errs = [_rel(tau, pd.tau + b * qd), _rel(dq, pd.dtau_dq),
                _rel(dqd, pd.dtau_dv + np.diag(b))]
        assert max(errs) <= 1e-9, (name, q, qd, qdd, errs)


# --- against central differences of the C forward dynamics --------------------------------------

@pytest.mark.parametrize("name", list(MODELS))
def test_forward_dynamics_derivatives_match_central_differences(lib, name):
    model = MODELS[name]
    p = model.c_params()

    def fd(q, qd, tau):
        return lib.vec("c7_forward_dynamics", p, q, qd, tau)

    def jac(f, x):
        """Central differences, step 1e-6 max(1, |x_j|)."""
        cols = []
        for j in range(N):
            e = np.zeros(N)
            e[j] = 1e-6 * max(1.0, abs(x[j]))
            cols.append((f(x + e) - f(x - e)) / (2 * e[j]))
        return np.array(cols).T

    rng = np.random.default_rng(4)
    for q, qd, _ in _states(model, 20, seed=4):
        # tau = rnea(q, qd, a), |a| <= 10 rad/s^2: the random tau of _states reach |qdd| ~ 5e4
        # rad/s^2 on the light distal links, where the rounding error of the differences
        # (eps |qdd| / h ~ 1e-5) is above the tolerance. The exact values are compared with
        # Pinocchio at those states above.
        tau = lib.vec("c7_rnea", p, q, qd, rng.uniform(-10, 10, N))
        qdd, dq, dqd, Minv = lib.fdd(p, q, qd, tau)
        assert _rel(dq, jac(lambda x: fd(x, qd, tau), q)) <= 1e-6
        assert _rel(dqd, jac(lambda x: fd(q, x, tau), qd)) <= 1e-6
        assert _rel(Minv, jac(lambda x: fd(q, qd, x), tau)) <= 1e-6


# --- consistency with c7dyn.c --------------------------------------------------------------------

def test_minv_is_inverse_of_mass_matrix_and_values_equal_c7dyn(lib):
    model = MODELS["damped"]
    p = model.c_params()
    rng = np.random.default_rng(5)
    for q, qd, tau in _states(model, 20, seed=5):
        qdd, _, _, Minv = lib.fdd(p, q, qd, tau)
        M = lib.vec("c7_mass_matrix", p, q)
        np.testing.assert_array_equal(Minv, Minv.T)
        assert _rel(Minv @ M, np.eye(N)) <= 1e-12
        assert _rel(Minv, np.linalg.inv(M)) <= 1e-11
        np.testing.assert_array_equal(qdd, lib.vec("c7_forward_dynamics", p, q, qd, tau))
        a = rng.uniform(-5, 5, N)
        tau_d, _, _ = lib.rnead(p, q, qd, a)
        # the same operations in the same order as c7_rnea: equal to the bit (no FMA contraction)
        np.testing.assert_array_equal(tau_d, lib.vec("c7_rnea", p, q, qd, a))


def test_optional_outputs_may_be_null_and_change_nothing(lib):
    model = MODELS["damped"]
    p = model.c_params()
    (q, qd, tau), = _states(model, 1, seed=6)
    full = lib.fdd(p, q, qd, tau)
    for keep in range(1, 4):     # one Jacobian at a time, the others NULL
        out = [np.full(N, np.nan)] + [np.full((N, N), np.nan) if k == keep else None
                                      for k in range(1, 4)]
        assert lib.call("c7_forward_dynamics_derivatives", p, q, qd, tau, *out) == C7_OK
        np.testing.assert_array_equal(out[0], full[0])
        np.testing.assert_array_equal(out[keep], full[keep])
    qdd = np.full(N, np.nan)
    assert lib.call("c7_forward_dynamics_derivatives", p, q, qd, tau, qdd, None, None, None) == 0
    np.testing.assert_array_equal(qdd, full[0])
    tau_r, dq, dqd = lib.rnead(p, q, qd, full[0])
    for out in ([np.full(N, np.nan), dq * np.nan, None], [np.full(N, np.nan), None, dqd * np.nan]):
        assert lib.call("c7_rnea_derivatives", p, q, qd, full[0], *out) == C7_OK
        np.testing.assert_array_equal(out[0], tau_r)
        np.testing.assert_array_equal(out[1] if out[1] is not None else out[2],
                                      dq if out[1] is not None else dqd)


# --- bad inputs -----------------------------------------------------------------------------------

def _args(fn):
    model = MODELS["damped"]
    (q, qd, tau), = _states(model, 1, seed=7)
    ins = [model.c_params(), q, qd, tau]
    n_jac = 3 if fn == "c7_forward_dynamics_derivatives" else 2
    outs = [np.zeros(N)] + [np.zeros((N, N)) for _ in range(n_jac)]
    return ins, outs


@pytest.mark.parametrize("fn", ["c7_forward_dynamics_derivatives", "c7_rnea_derivatives"])
@pytest.mark.parametrize("which", [0, 1, 2, 3])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_input_is_refused(lib, fn, which, bad):
    ins, outs = _args(fn)
    ins[which] = ins[which].copy()
    ins[which][2 if which else 100] = bad    # p: a damping entry; vectors: entry 2
    assert lib.call(fn, *ins, *outs) == C7_ERR_NONFINITE_INPUT


@pytest.mark.parametrize("fn", ["c7_forward_dynamics_derivatives", "c7_rnea_derivatives"])
def test_null_required_pointer_is_refused(lib, fn):
    ins, outs = _args(fn)
    args = ins + outs
    assert lib.call(fn, *args) == C7_OK
    for k in range(5):          # p, q, qd, tau|qdd, qdd|tau: the required ones
        bad = list(args)
        bad[k] = None
        assert lib.call(fn, *bad) == C7_ERR_NULL, k
    nan_and_null = list(args)
    nan_and_null[1] = np.full(N, np.nan)
    nan_and_null[0] = None
    assert lib.call(fn, *nan_and_null) == C7_ERR_NULL   # NULL is checked first


def test_singular_mass_matrix_is_refused(lib):
    p = MODELS["undamped"].c_params().copy()
    p[21:28] = 0.0          # C7_P_MASS
    p[49:112] = 0.0         # C7_P_INERTIA: M = 0
    ins, outs = _args("c7_forward_dynamics_derivatives")
    assert lib.call("c7_forward_dynamics_derivatives", p, *ins[1:], *outs) == C7_ERR_NOT_PD
