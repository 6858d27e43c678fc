"""``Robot``, the public math facade: each method is the model layer's algorithm, on its model."""
from __future__ import annotations

import copy
import os

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from cobot7_env import Robot
from cobot7_env.errors import Cobot7Error, Cobot7TypeError, Cobot7ValueError, PhysicsOverflowError
from cobot7_env.model import Model
from cobot7_env.model import dynamics as dyn
from cobot7_env.model import kinematics as kin

from ..conftest import random_q
from .bad_inputs import BAD_VECTORS, assert_unchanged


@pytest.fixture(scope="module")
def robot():
    return Robot.default()


def test_kinematics_equal_the_numpy_references(robot):
    for q in random_q(robot.model, 20, seed=3):
        T = kin.fk(robot.model, q)  # numpy, eq. (1)-(2): independent of the C path Robot uses
        assert np.allclose(robot.fk(q), T, rtol=0, atol=1e-12)
        assert np.allclose(robot.jacobian(q), kin.geometric_jacobian(robot.model, q), rtol=0, atol=1e-12)
        assert np.allclose(robot.pose(q), kin.pose_vector(T), rtol=0, atol=1e-12)
    Q = random_q(robot.model, 5, seed=4)
    assert np.allclose(robot.fk(Q), kin.fk(robot.model, Q), rtol=0, atol=1e-12)


def test_dynamics_equal_the_paper_equations(robot):
    rng = np.random.default_rng(5)
    for q in random_q(robot.model, 10, seed=6):
        qd, qdd = rng.uniform(-2, 2, 7), rng.uniform(-5, 5, 7)
        M = robot.mass_matrix(q)
        assert np.allclose(M, dyn.mass_matrix_ref(robot.model, q), rtol=1e-10, atol=1e-12)
        tau = robot.inverse_dynamics(q, qd, qdd)
        assert np.allclose(tau, dyn.rnea_ref(robot.model, q, qd, qdd), rtol=1e-10, atol=1e-10)
        assert np.allclose(robot.forward_dynamics(q, qd, tau), qdd, rtol=1e-8, atol=1e-8)
        assert robot.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ M @ qd, rel=1e-12)


def test_limit_margin_is_zero_at_a_limit_and_half_at_mid_range(robot):
    assert np.allclose(robot.limit_margin(robot.q_mid), 0.5)
    assert np.allclose(robot.limit_margin(robot.q_min), 0.0) and np.allclose(robot.limit_margin(robot.q_max), 0.0)
    q = robot.q_min + 0.25 * (robot.q_max - robot.q_min)
    assert np.allclose(robot.limit_margin(np.stack([q, robot.q_mid])), [[0.25] * 7, [0.5] * 7])


def test_with_model_changes_only_the_copy(robot):
    heavy = robot.with_model(payload_mass=2.0)
    q = robot.q_mid
    assert heavy.model.payload_mass == 2.0 and robot.model.payload_mass == 0.0
    # 2 kg more at the flange: more gravity torque on the shoulder when the arm is tilted
    q_tilted = q + np.array([0, 0.5, 0, 0, 0, 0, 0])
    assert abs(heavy.gravity(q_tilted)[1]) > abs(robot.gravity(q_tilted)[1])


def test_robot_needs_a_model():
    with pytest.raises(Cobot7TypeError, match="model: expected a cobot7_env.Model, got dict"):
        Robot({})


# --- bad inputs of every method: (method, arguments, exception, words of the message) -----------

_Q0, _Z, _BIG = np.full(7, 0.5), np.zeros(7), np.full(7, 1e300)
_METHODS = {  # method -> good arguments; the q of the first five may also be a batch (N, 7)
    "fk": {"q": _Q0}, "frames": {"q": _Q0}, "pose": {"q": _Q0}, "limit_margin": {"q": _Q0},
    "jacobian": {"q": _Q0}, "analytic_jacobian": {"q": _Q0}, "manipulability": {"q": _Q0},
    "mass_matrix": {"q": _Q0}, "gravity": {"q": _Q0}, "potential_energy": {"q": _Q0},
    "coriolis_matrix": {"q": _Q0, "qd": _Z}, "kinetic_energy": {"q": _Q0, "qd": _Z},
    "inverse_dynamics": {"q": _Q0, "qd": _Z, "qdd": _Z},
    "forward_dynamics": {"q": _Q0, "qd": _Z, "tau": _Z},
}
_BATCHED = ("fk", "frames", "pose", "limit_margin")  # a tuple: ordered ids under any hash seed (xdist)
ROBOT_BAD = [
    *[(m, {name: bad}, exc, [w.format(name) for w in words])
      for m, args in _METHODS.items() for name in args
      for _, bad, exc, words in BAD_VECTORS
      if not (m in _BATCHED and isinstance(bad, np.ndarray) and bad.shape == (2, 7))],
    ("forward_dynamics", {"qd": _BIG}, PhysicsOverflowError,
     ["forward_dynamics: qd = [1.e+300", "overflows", "the result is not finite"]),
    ("forward_dynamics", {"tau": np.full(7, 1e308)}, PhysicsOverflowError, ["tau = [1.e+308"]),
    ("inverse_dynamics", {"qd": _BIG}, PhysicsOverflowError, ["rnea: qd = [1.e+300", "overflows"]),
    ("kinetic_energy", {"qd": _BIG}, PhysicsOverflowError, ["kinetic_energy: qd = [1.e+300"]),
    *[(m, {"q": np.zeros((2, 6))}, Cobot7ValueError, ["q:", "(7,) or (N, 7)", "got (2, 6)"])
      for m in _BATCHED],
]


@pytest.mark.parametrize("method, bad, exc, words", ROBOT_BAD,
                         ids=[f"{m}-{i}" for i, (m, *_) in enumerate(ROBOT_BAD)])
def test_bad_inputs_raise_our_errors(robot, method, bad, exc, words):
    args = {**_METHODS[method], **bad}
    before, params = copy.deepcopy(args), robot.model.c_params().copy()
    with pytest.raises(exc) as info:
        getattr(robot, method)(*args.values())
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    assert_unchanged(args, before)
    np.testing.assert_array_equal(robot.model.c_params(), params)


# --- accepted layouts give the float64 C-contiguous result, bit for bit ---------------------------

def _layouts(x: np.ndarray) -> dict:
    """``x`` (float32-exact values) in every accepted layout."""
    rev = x[..., ::-1].copy()[..., ::-1]  # a reversed (negative-stride) view equal to x
    ro = x.copy()
    ro.setflags(write=False)
    out = {"reversed view": rev, "float32": x.astype(np.float32), "read-only": ro,
           "list": x.tolist(), "tuple": tuple(map(tuple, x)) if x.ndim == 2 else tuple(x)}
    if x.ndim == 2:
        out["Fortran order"] = np.asfortranarray(x)
    if np.all(x == np.round(x)):
        out["int"] = x.astype(np.int64)
    return out


@pytest.mark.parametrize("method, values", [
    (m, v) for m in _METHODS for v in ["float32-exact", "integers", "batch"]
    if v != "batch" or m in _BATCHED])
def test_accepted_layouts_equal_the_contiguous_float64_call(robot, method, values):
    rng = np.random.default_rng(7)
    if values == "batch":
        x = rng.uniform(-2, 2, (3, 7)).astype(np.float32).astype(np.float64)
    elif values == "integers":
        x = rng.integers(-3, 4, 7).astype(np.float64)
    else:
        x = rng.uniform(-2, 2, 7).astype(np.float32).astype(np.float64)
    fn = getattr(robot, method)
    n = len(_METHODS[method])
    want = fn(*[x] * n)
    for name, lay in _layouts(x).items():
        np.testing.assert_array_equal(fn(*[lay] * n), want, err_msg=name)


# --- property: a result equal to the numpy reference, or our own exception -----------------------

_M = Model.default()
#: (fast, reference, number of (7,) inputs). The C core and the numpy references are independent
#: implementations of the same formulas, so they differ by rounding: a few eps (2.2e-16) times
#: the size of the terms summed, not of the result (large velocity terms ~ |qd|^2 cancel), times
#: cond(M) <~ 1e4 for the forward dynamics. Hence the tolerance of the property test:
#: rtol 1e-9 plus atol 1e-11 (1 + s)^2 with s the largest |qd|, |qdd| or |tau| drawn.
PAIRS = {
    "fk_fast": (lambda q: kin.fk_fast(_M, q), lambda q: kin.fk(_M, q), 1),
    "jacobian_fast": (lambda q: kin.jacobian_fast(_M, q),
                      lambda q: kin.geometric_jacobian(_M, q), 1),
    "mass_matrix": (lambda q: dyn.mass_matrix(_M, q), lambda q: dyn.mass_matrix_ref(_M, q), 1),
    "gravity": (lambda q: dyn.compute_gravity(_M, q), lambda q: dyn.gravity_ref(_M, q), 1),
    "rnea": (lambda q, qd, qdd: dyn.rnea(_M, q, qd, qdd),
             lambda q, qd, qdd: dyn.rnea_ref(_M, q, qd, qdd), 3),
    "kinetic_energy": (lambda q, qd: dyn.kinetic_energy(_M, q, qd),
                       lambda q, qd: 0.5 * qd @ dyn.mass_matrix_ref(_M, q) @ qd, 2),
    "forward_dynamics": (lambda q, qd, tau: dyn.forward_dynamics(_M, q, qd, tau),
                         lambda q, qd, tau: np.linalg.solve(
                             dyn.mass_matrix_ref(_M, q), tau - dyn.rnea_ref(_M, q, qd, 0 * qd)), 3),
}
# mostly good inputs (so that most examples reach the comparison), some bad dtypes and shapes
_DTYPES = [np.float64] * 8 + [np.float32, np.int64, np.int32, np.uint8, np.bool_, np.complex128,
                              object]
_SHAPES = [(7,)] * 12 + [(6,), (2, 7), (), (7, 1)]
_floats = st.one_of(st.floats(-10, 10), st.floats(-1e6, 1e6),
                    st.floats(allow_nan=False, allow_infinity=False))


@st.composite
def _arrays(draw):
    shape, dtype = draw(st.sampled_from(_SHAPES)), draw(st.sampled_from(_DTYPES))
    values = draw(st.lists(_floats, min_size=int(np.prod(shape)), max_size=int(np.prod(shape))))
    with np.errstate(all="ignore"):
        a = np.array(values, dtype=np.float64).reshape(shape).astype(dtype)
    layout = draw(st.sampled_from(["C", "reversed", "list"]))
    if layout == "reversed" and a.ndim:
        a = a[..., ::-1].copy()[..., ::-1]
    return a.tolist() if layout == "list" else a


@settings(max_examples=int(os.environ.get('COBOT7_HYPOTHESIS_EXAMPLES', 200)), deadline=None)
@given(pair=st.sampled_from(list(PAIRS)), data=st.data())
def test_result_equals_reference_or_our_exception(pair, data):
    fast, ref, n = PAIRS[pair]
    args = [data.draw(_arrays(), label=f"arg{i}") for i in range(n)]
    try:
        got = np.asarray(fast(*args))
    except Cobot7Error:
        event("our exception")
        return  # our exception: a bad input or an overflow, named
    event("compared")
    assert np.all(np.isfinite(got)), got  # never NaN or inf
    with np.errstate(all="ignore"):
        want = np.asarray(ref(*[np.asarray(a, dtype=np.float64) for a in args]))
    if np.all(np.isfinite(want)):
        s = max([float(np.max(np.abs(np.asarray(a, dtype=float)))) for a in args[1:]], default=0.0)
        if s < 1e150:  # beyond, (1 + s)^2 (the size of the terms summed) overflows: any finite result
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-11 * (1.0 + s) ** 2)
