"""Dynamics, eqs. (20)-(23): the C core (cobot7_env._c7 via cobot7_env.model.dynamics) against the
numpy reference that implements the equations literally, and physical consistency checks."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from cobot7_env import _c7
from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError, PhysicsOverflowError

from .bad_inputs import BAD_VECTORS, assert_unchanged
from cobot7_env.model import dynamics as dyn
from cobot7_env.model import kinematics as kin
from cobot7_env.model import Model

N = 7


def _qs(model: Model, n: int, seed: int) -> np.ndarray:
    """n uniform in-limit configurations (n, 7)."""
    return np.random.default_rng(seed).uniform(model.q_min, model.q_max, size=(n, N))


def _states(model: Model, n: int, seed: int, vmax: float = 2.0, amax: float = 5.0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(model.q_min, model.q_max), rng.uniform(-vmax, vmax, N),
               rng.uniform(-amax, amax, N))


_BASE = Model.default()
MODELS = {
    "default": _BASE,
    "paper": Model.load(variant="paper"),
    "payload": _BASE.replace(payload_mass=2.0, payload_offset=[0.0, 0.0, 0.05]),
    "damped": _BASE.replace(damping=[0.5, 0.4, 0.3, 0.3, 0.2, 0.1, 0.05]),
}
model_params = pytest.mark.parametrize("model", list(MODELS.values()), ids=list(MODELS))


# --- mass matrix, eq. (21) ---------------------------------------------------------------------

def test_mass_matrix_spd_1000_random_configurations():
    model = MODELS["default"]
    for q in _qs(model, 1000, seed=1):
        M = dyn.mass_matrix(model, q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 1e-6  # smallest eigenvalue is ~1e-3 kg m^2 here
        np.linalg.cholesky(M)


@model_params
def test_mass_matrix_fast_equals_ref(model):
    for q in _qs(model, 50, seed=2):
        np.testing.assert_allclose(dyn.mass_matrix(model, q), dyn.mass_matrix_ref(model, q),
                                   rtol=0, atol=1e-12)


def test_crba_is_mass_matrix():
    assert dyn.crba is dyn.mass_matrix
    assert dyn.aba is dyn.forward_dynamics


def test_the_references_cross_product_is_numpys_to_the_bit():
    rng = np.random.default_rng(5)
    pairs = [rng.normal(size=(2, 3)) * 10.0 ** rng.integers(-8, 8) for _ in range(2000)]
    pairs += [np.array([[1e300, -1e-300, 3.0], [1e10, 7.0, -1e300]]), np.zeros((2, 3))]
    for a, b in pairs:
        assert dyn._cross(a, b).tobytes() == np.cross(a, b).tobytes(), (a, b)


def test_mass_matrix_derivatives_ref_match_central_differences():
    model, h = MODELS["payload"], 1e-6
    for q in _qs(model, 5, seed=3):
        dM = dyn.mass_matrix_derivatives_ref(model, q)
        fd = np.array([(dyn.mass_matrix_ref(model, q + h * e) - dyn.mass_matrix_ref(model, q - h * e))
                       / (2 * h) for e in np.eye(N)])
        np.testing.assert_allclose(dM, fd, rtol=0, atol=1e-8)


# --- gravity, eq. (22) ---------------------------------------------------------------------------

@model_params
def test_compute_gravity_fast_equals_ref(model):
    for q in _qs(model, 50, seed=4):
        np.testing.assert_allclose(dyn.compute_gravity(model, q), dyn.gravity_ref(model, q),
                                   rtol=0, atol=1e-11)


def test_compute_gravity_is_gradient_of_potential_energy():
    model, h = MODELS["default"], 1e-6
    for q in _qs(model, 10, seed=5):
        grad = [(dyn.potential_energy(model, q + h * e) - dyn.potential_energy(model, q - h * e))
                / (2 * h) for e in np.eye(N)]
        np.testing.assert_allclose(dyn.compute_gravity(model, q), grad, rtol=0, atol=1e-7)


def test_compute_gravity_payload_is_point_mass():
    """A point mass m at p adds -m J_p^T g0 to g and m J_p^T J_p to M (J_p: its Jacobian)."""
    base, mp, off = MODELS["default"], 2.0, np.array([0.0, 0.0, 0.05])
    loaded = base.replace(payload_mass=mp, payload_offset=off)
    for q in _qs(base, 20, seed=6):
        T = kin.frames(base, q)
        point = T[7, :3, 3] + T[7, :3, :3] @ off
        Jp = np.stack([np.cross(T[j, :3, 2], point - T[j, :3, 3]) for j in range(N)], axis=1)
        np.testing.assert_allclose(dyn.compute_gravity(loaded, q) - dyn.compute_gravity(base, q),
                                   -mp * Jp.T @ base.gravity, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dyn.mass_matrix(loaded, q) - dyn.mass_matrix(base, q),
                                   mp * Jp.T @ Jp, rtol=0, atol=1e-12)


# --- Coriolis, eq. (23) --------------------------------------------------------------------------

@model_params
def test_compute_coriolis_matrix_equals_christoffel_ref(model):
    for q, qd, _ in _states(model, 20, seed=7):
        np.testing.assert_allclose(dyn.compute_coriolis_matrix(model, q, qd),
                                   dyn.coriolis_ref(model, q, qd), rtol=0, atol=1e-10)


def test_compute_coriolis_matrix_christoffel_symmetry():
    """The Christoffel form is the one with C(q, x) y = C(q, y) x."""
    model = MODELS["payload"]
    for q, x, y in _states(model, 50, seed=8):
        np.testing.assert_allclose(dyn.compute_coriolis_matrix(model, q, x) @ y,
                                   dyn.compute_coriolis_matrix(model, q, y) @ x, rtol=0, atol=1e-12)


@model_params
def test_compute_coriolis_matrix_mdot_minus_2c_skew(model):
    """Mdot by central differences along qd. The 5-point stencil (error O(h^4) + eps/h) keeps the
    difference error near 1e-10; the 3-point one at its best h (~3e-6) is only ~2e-9."""
    h = 2e-4
    for q, qd, _ in _states(model, 50, seed=9):
        def M(s):
            return dyn.mass_matrix(model, q + s * qd)

        Mdot = (M(-2 * h) - 8 * M(-h) + 8 * M(h) - M(2 * h)) / (12 * h)
        S = Mdot - 2 * dyn.compute_coriolis_matrix(model, q, qd)
        assert np.abs(S + S.T).max() <= 1e-8


# --- inverse and forward dynamics ----------------------------------------------------------------

@model_params
def test_rnea_equals_m_qdd_plus_c_qd_plus_g(model):
    for q, qd, qdd in _states(model, 100, seed=10):
        expected = (dyn.mass_matrix(model, q) @ qdd + dyn.compute_coriolis_matrix(model, q, qd) @ qd
                    + dyn.compute_gravity(model, q) + model.damping * qd)
        np.testing.assert_allclose(dyn.rnea(model, q, qd, qdd), expected, rtol=0, atol=1e-10)


@model_params
def test_rnea_equals_ref(model):
    for q, qd, qdd in _states(model, 10, seed=11):
        np.testing.assert_allclose(dyn.rnea(model, q, qd, qdd), dyn.rnea_ref(model, q, qd, qdd),
                                   rtol=0, atol=1e-10)


def test_rnea_at_rest_is_gravity():
    model = MODELS["damped"]
    for q in _qs(model, 20, seed=12):
        np.testing.assert_allclose(dyn.rnea(model, q, np.zeros(N), np.zeros(N)),
                                   dyn.compute_gravity(model, q), rtol=0, atol=1e-12)


def test_rnea_damping_adds_b_qd():
    base, damped = MODELS["default"], MODELS["damped"]
    for q, qd, qdd in _states(base, 20, seed=13):
        np.testing.assert_allclose(dyn.rnea(damped, q, qd, qdd) - dyn.rnea(base, q, qd, qdd),
                                   damped.damping * qd, rtol=0, atol=1e-12)
        # damping is in neither C nor g
        np.testing.assert_array_equal(dyn.compute_coriolis_matrix(damped, q, qd),
                                      dyn.compute_coriolis_matrix(base, q, qd))
        np.testing.assert_array_equal(dyn.compute_gravity(damped, q), dyn.compute_gravity(base, q))


@model_params
def test_forward_dynamics_inverts_rnea(model):
    for q, qd, qdd in _states(model, 200, seed=14):
        tau = dyn.rnea(model, q, qd, qdd)
        np.testing.assert_allclose(dyn.forward_dynamics(model, q, qd, tau), qdd, rtol=0, atol=1e-9)


def test_forward_dynamics_equals_solve():
    model = MODELS["damped"]
    rng = np.random.default_rng(15)
    for q, qd, _ in _states(model, 20, seed=15):
        tau = rng.uniform(-20, 20, N)
        M = dyn.mass_matrix_ref(model, q)
        rhs = tau - dyn.coriolis_ref(model, q, qd) @ qd - dyn.gravity_ref(model, q) - model.damping * qd
        np.testing.assert_allclose(dyn.forward_dynamics(model, q, qd, tau), np.linalg.solve(M, rhs),
                                   rtol=0, atol=1e-9)


def test_forward_dynamics_not_positive_definite_raises():
    p = dyn._params(MODELS["default"]).copy()
    p[_c7.P_MASS:_c7.P_MASS + 7] = 0.0
    p[_c7.P_INERTIA:_c7.P_INERTIA + 63] = 0.0
    with pytest.raises(RuntimeError, match="not positive definite"):
        _c7.forward_dynamics(p, np.full(N, 0.5), np.zeros(N), np.zeros(N), np.empty(N))


# --- energies and integration --------------------------------------------------------------------

@model_params
def test_kinetic_energy_equals_link_sum(model):
    mass, _, inertia = model.body_inertials()
    for q, qd, _ in _states(model, 20, seed=16):
        J = dyn.com_jacobians(model, q)
        R = kin.frames(model, q)[1:, :3, :3]
        total = 0.0
        for i in range(N):
            v, w = J[i, :3] @ qd, J[i, 3:] @ qd
            Ic = R[i] @ inertia[i] @ R[i].T
            total += 0.5 * mass[i] * v @ v + 0.5 * w @ Ic @ w
        assert dyn.kinetic_energy(model, q, qd) == pytest.approx(total, rel=1e-12, abs=1e-14)
        assert dyn.kinetic_energy(model, q, qd) == pytest.approx(
            0.5 * qd @ dyn.mass_matrix(model, q) @ qd, rel=1e-13, abs=1e-14)


@pytest.mark.parametrize("variant", ["default", "payload"])
def test_rk4_step_conserves_energy_free_motion(variant):
    """Free fall under gravity (tau = 0, no damping), RK4 at 1 ms for 2 s: T + V conserved."""
    model = MODELS[variant]
    rng = np.random.default_rng(17)
    q, qd = rng.uniform(model.q_min, model.q_max), rng.uniform(-1.0, 1.0, N)
    tau = np.zeros(N)

    def energy(q, qd):
        return dyn.kinetic_energy(model, q, qd) + dyn.potential_energy(model, q)

    e0, worst = energy(q, qd), 0.0
    for _ in range(2000):
        q, qd = dyn.rk4_step(model, q, qd, tau, 1e-3)
        worst = max(worst, abs(energy(q, qd) - e0))
    assert abs(e0) > 1.0  # the relative measure below is meaningful
    assert worst / abs(e0) <= 1e-6
    assert np.abs(qd).max() > 1.0  # it did move


def test_rk4_step_equals_python_rk4():
    model = MODELS["damped"]
    rng = np.random.default_rng(18)
    dt = 2e-3
    for q, qd, _ in _states(model, 10, seed=18):
        tau = rng.uniform(-10, 10, N)

        def f(q, qd):
            return qd, dyn.forward_dynamics(model, q, qd, tau)

        k1 = f(q, qd)
        k2 = f(q + dt / 2 * k1[0], qd + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], qd + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], qd + dt * k3[1])
        q_ref = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd_ref = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        q_new, qd_new = dyn.rk4_step(model, q, qd, tau, dt)
        np.testing.assert_allclose(q_new, q_ref, rtol=0, atol=1e-13)
        np.testing.assert_allclose(qd_new, qd_ref, rtol=0, atol=1e-11)


# --- the C kinematics agree with cobot7_env.model.kinematics ------------------------------------------

def test_c7_frames_match_kinematics():
    model = MODELS["default"]
    p, T = dyn._params(model), np.empty((8, 4, 4))
    for q in _qs(model, 50, seed=19):
        _c7.frames(p, q, T)
        np.testing.assert_allclose(T, kin.frames(model, q), rtol=0, atol=1e-14)
        np.testing.assert_allclose(T, dyn._frames_ref(model, q), rtol=0, atol=1e-14)


def test_c7_fk_and_jacobian_match_kinematics():
    model = MODELS["default"]
    p, T7, J = dyn._params(model), np.empty((4, 4)), np.empty((6, 7))
    for q in _qs(model, 50, seed=20):
        _c7.fk(p, q, T7)
        _c7.jacobian(p, q, J)
        np.testing.assert_allclose(T7, kin.fk(model, q), rtol=0, atol=1e-14)
        np.testing.assert_allclose(J, kin.geometric_jacobian(model, q), rtol=0, atol=1e-14)


def test_c7_params_layout_matches_header():
    model = MODELS["payload"]
    p = dyn._params(model)
    mass, com, inertia = model.body_inertials()
    assert p.shape == (_c7.NPARAMS,) == (137,)
    np.testing.assert_array_equal(p[_c7.P_D:_c7.P_D + 7], model.d)
    np.testing.assert_array_equal(p[_c7.P_A:_c7.P_A + 7], model.a)
    np.testing.assert_array_equal(p[_c7.P_ALPHA:_c7.P_ALPHA + 7], model.alpha)
    np.testing.assert_array_equal(p[_c7.P_MASS:_c7.P_MASS + 7], mass)
    np.testing.assert_array_equal(p[_c7.P_COM:_c7.P_COM + 21], com.ravel())
    np.testing.assert_array_equal(p[_c7.P_INERTIA:_c7.P_INERTIA + 63], inertia.ravel())
    np.testing.assert_array_equal(p[_c7.P_GRAVITY:_c7.P_GRAVITY + 3], model.gravity)
    np.testing.assert_array_equal(p[_c7.P_DAMPING:_c7.P_DAMPING + 7], model.damping)
    assert dyn._params(model) is p  # cached per model object
    assert not p.flags.writeable


# --- bad inputs: one table of (function, bad input, exception, words of the message) -------------

_Q0 = np.full(N, 0.5)
_ARGS = {  # function -> its arguments after the model, with good values
    "mass_matrix": {"q": _Q0}, "compute_gravity": {"q": _Q0}, "potential_energy": {"q": _Q0},
    "compute_coriolis_matrix": {"q": _Q0, "qd": np.zeros(N)},
    "kinetic_energy": {"q": _Q0, "qd": np.zeros(N)},
    "rnea": {"q": _Q0, "qd": np.zeros(N), "qdd": np.zeros(N)},
    "forward_dynamics": {"q": _Q0, "qd": np.zeros(N), "tau": np.zeros(N)},
    "rk4_step": {"q": _Q0, "qd": np.zeros(N), "tau": np.zeros(N), "dt": 1e-3},
    "mass_matrix_ref": {"q": _Q0}, "gravity_ref": {"q": _Q0}, "com_jacobians": {"q": _Q0},
    "coriolis_ref": {"q": _Q0, "qd": np.zeros(N)},
    "rnea_ref": {"q": _Q0, "qd": np.zeros(N), "qdd": np.zeros(N)},
}
_BIG = np.full(N, 1e300)
#: Finite inputs that overflow the physics, and bad steps.
BAD_SPECIFIC = [
    ("forward_dynamics", {"qd": _BIG}, PhysicsOverflowError,
     ["forward_dynamics: qd = [1.e+300", "overflows", "the result is not finite"]),
    ("forward_dynamics", {"tau": np.full(N, 1e308)}, PhysicsOverflowError,
     ["forward_dynamics: tau = [1.e+308", "overflows", "not finite"]),
    ("rnea", {"qd": _BIG}, PhysicsOverflowError, ["rnea: qd = [1.e+300", "not finite"]),
    ("rnea", {"qdd": np.full(N, 1e308)}, PhysicsOverflowError, ["rnea: qdd = [1.e+308"]),
    ("kinetic_energy", {"qd": _BIG}, PhysicsOverflowError,
     ["kinetic_energy: qd = [1.e+300", "overflows"]),
    ("rk4_step", {"tau": _BIG}, PhysicsOverflowError,
     ["rk4_step: tau = [1.e+300", "overflows", "RK4 stage 2 of 4", "(dt = 0.001)"]),
    ("rk4_step", {"dt": 1e300}, PhysicsOverflowError,
     ["rk4_step: dt = 1e+300 overflows", "RK4 stage"]),
    ("rk4_step", {"qd": np.full(N, 1e160)}, PhysicsOverflowError,
     ["rk4_step: qd = [1.e+160", "acceleration k1 of RK4 stage 1"]),
    *[("rk4_step", {"dt": dt}, Cobot7ValueError, ["dt:", "finite step > 0", want])
      for dt, want in [(0.0, "0.0"), (-1e-3, "-0.001"), (np.nan, "nan"), (np.inf, "inf")]],
    *[("rk4_step", {"dt": dt}, Cobot7TypeError, ["dt:", "real number", want])
      for dt, want in [(None, "None"), ("1e-3", "'1e-3'"), (True, "bool"), ([1e-3], "list")]],
]
DYNAMICS_BAD = [
    (f, {name: bad}, exc, [w.format(name) for w in words])
    for f, args in _ARGS.items() for name in args if name != "dt"
    for _, bad, exc, words in BAD_VECTORS] + BAD_SPECIFIC
_IDS = [f"{f}-{'-'.join(kw)}-{i}" for i, (f, kw, _, _) in enumerate(DYNAMICS_BAD)]


@pytest.mark.parametrize("func, bad, exc, words", DYNAMICS_BAD, ids=_IDS)
def test_bad_inputs_raise_our_errors(func, bad, exc, words):
    model = MODELS["default"]
    args = {**_ARGS[func], **bad}
    before = copy.deepcopy(args)
    params = model.c_params().copy()
    with np.errstate(all="raise"):  # no numpy warning on the way either
        with pytest.raises(exc) as info:
            getattr(dyn, func)(model, *args.values())
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    assert_unchanged(args, before)  # nothing changed on a rejected call
    np.testing.assert_array_equal(model.c_params(), params)


def test_overflow_error_is_a_value_and_arithmetic_error():
    with pytest.raises(PhysicsOverflowError) as info:
        dyn.kinetic_energy(MODELS["default"], _Q0, _BIG)
    assert isinstance(info.value, (ValueError)) and isinstance(info.value, OverflowError)
    with pytest.raises(_c7.NonFiniteResultError, match=r"kinetic_energy\(\): the result is not"):
        _c7.kinetic_energy(dyn._params(MODELS["default"]), _Q0, _BIG)  # the raw C core


def test_good_inputs_of_other_types_are_accepted():
    """Lists, integer and float32 arrays and strided views are converted, not refused."""
    model = MODELS["default"]
    q = np.arange(N, dtype=np.float64)
    M = dyn.mass_matrix(model, q)
    np.testing.assert_array_equal(dyn.mass_matrix(model, list(range(N))), M)
    np.testing.assert_array_equal(dyn.mass_matrix(model, np.arange(N)), M)
    np.testing.assert_array_equal(dyn.mass_matrix(model, q.astype(np.float32)), M)
    strided = np.zeros(2 * N)
    strided[::2] = q
    np.testing.assert_array_equal(dyn.mass_matrix(model, strided[::2]), M)
    np.testing.assert_array_equal(dyn.rk4_step(model, q, q, q, np.float32(1e-3))[0],
                                  dyn.rk4_step(model, q, q, q, float(np.float32(1e-3)))[0])


def test_bad_model_raises_type_error():
    with pytest.raises(TypeError, match="model"):
        dyn.mass_matrix("cobot7", _Q0)
    with pytest.raises(TypeError, match="model"):
        dyn.mass_matrix([1, 2], _Q0)


def test_c7_buffer_checks():
    p, q, out = dyn._params(MODELS["default"]), _Q0.copy(), np.empty((7, 7))
    with pytest.raises(TypeError, match="q must be a"):
        _c7.mass_matrix(p, [0.5] * 7, out)
    with pytest.raises(TypeError, match="float64"):
        _c7.mass_matrix(p, q.astype(np.float32), out)
    with pytest.raises(ValueError, match="params must hold 137"):
        _c7.mass_matrix(p[:-1], q, out)
    with pytest.raises(ValueError, match="out must hold 49"):
        _c7.mass_matrix(p, q, np.empty(7))
    with pytest.raises(TypeError, match="writable"):
        ro = np.empty((7, 7))
        ro.setflags(write=False)
        _c7.mass_matrix(p, q, ro)
    with pytest.raises(TypeError, match="C-contiguous"):
        _c7.mass_matrix(p, np.zeros(14)[::2], out)
    with pytest.raises(TypeError, match="exactly 3 arguments"):
        _c7.mass_matrix(p, q)
    with pytest.raises(ValueError, match=r"q\[1\] is not finite"):
        _c7.mass_matrix(p, np.array([0, np.nan, 0, 0, 0, 0, 0.0]), out)
    assert _c7.mass_matrix(p, q, out) is out
