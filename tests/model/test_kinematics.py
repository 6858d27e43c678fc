"""Kinematics, eq. (1)-(10): closed forms, finite differences, round trips, singularities."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError
from cobot7_env.model import kinematics as kin
from cobot7_env.model.robot import Robot
from cobot7_env.motion.cases import CASE_POINTS, SPEC_START_Q_DEG
from cobot7_env.motion.trajectory import TOOL_DOWN

from ..conftest import random_q
from .bad_inputs import assert_unchanged

Q100 = 100


@pytest.fixture(scope="module")
def robot():
    return Robot.default()


def test_origins_match_eq3(model):
    """O_1, O_2, O_3 equal the closed forms of eq. (3)."""
    d1, d2, d3 = model.d[:3]
    for q in random_q(model, Q100, seed=1):
        o = kin.origins(model, q)
        q1, q2 = q[0], q[1]
        np.testing.assert_allclose(o[1], [0, 0, d1], atol=1e-15)
        np.testing.assert_allclose(o[2], [d2 * np.sin(q1), -d2 * np.cos(q1), d1], atol=1e-15)
        np.testing.assert_allclose(o[3], [d2 * np.sin(q1) + d3 * np.cos(q1) * np.sin(q2),
                                          -d2 * np.cos(q1) + d3 * np.sin(q1) * np.sin(q2),
                                          d1 - d3 * np.cos(q2)], atol=1e-15)


def test_frames_batch_equals_single(model):
    qs = random_q(model, 50, seed=2)
    batch = kin.frames(model, qs)
    for q, T in zip(qs, batch):
        np.testing.assert_array_equal(kin.frames(model, q), T)


def test_fk_fast_equals_reference(model, robot):
    for q in random_q(model, Q100, seed=3):
        np.testing.assert_allclose(robot.fk(q), kin.fk(model, q), atol=1e-14)
        np.testing.assert_allclose(robot.jacobian(q), kin.geometric_jacobian(model, q), atol=1e-14)
    qs = random_q(model, 20, seed=4)
    np.testing.assert_allclose(robot.fk(qs), kin.fk(model, qs), atol=1e-14)


def _fd_twist(model, q, h=1e-6):
    """Central-difference Jacobian: linear velocity of E and angular velocity from dR R^T."""
    J = np.zeros((6, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        Tp, Tm = kin.fk(model, q + dq), kin.fk(model, q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ kin.fk(model, q)[:3, :3].T
        J[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


def test_jacobian_geometric_finite_differences(model, robot):
    for q in random_q(model, Q100, seed=5):
        np.testing.assert_allclose(robot.jacobian(q), _fd_twist(model, q), atol=1e-8)


def test_jacobian_analytic_finite_differences(model, robot):
    """J(eta_2, q) of eq. (10) is d eta / d q (away from the pitch singularity)."""
    h = 1e-6
    checked = 0
    for q in random_q(model, Q100, seed=6):
        eta = robot.pose(q)
        if abs(np.cos(eta[4])) < 0.2:
            continue
        JA = robot.analytic_jacobian(q)
        fd = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            diff = robot.pose(q + dq) - robot.pose(q - dq)
            diff[3:] = kin.wrap_angle(diff[3:])
            fd[:, i] = diff / (2 * h)
        np.testing.assert_allclose(JA, fd, atol=1e-7)
        checked += 1
    assert checked > 50


def test_Q_times_Q_inv_is_identity():
    rng = np.random.default_rng(7)
    for _ in range(200):
        eta2 = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        np.testing.assert_allclose(kin.Q(eta2) @ kin.Q_inv(eta2), np.eye(3), atol=1e-12)


def test_Q_maps_rpy_rates_to_angular_velocity():
    """omega = Q(eta_2) eta_2_dot (eq. 8), checked against dR/dt R^T by finite differences."""
    rng = np.random.default_rng(8)
    for _ in range(50):
        eta2, rate = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        h = 1e-6
        dR = (kin.rotation_from_rpy(eta2 + h * rate) - kin.rotation_from_rpy(eta2 - h * rate)) / (2 * h)
        W = dR @ kin.rotation_from_rpy(eta2).T
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], kin.Q(eta2) @ rate, atol=1e-8)


def test_rpy_round_trip():
    rng = np.random.default_rng(9)
    eta2 = rng.uniform([-np.pi, -np.pi / 2 + 1e-3, -np.pi], [np.pi, np.pi / 2 - 1e-3, np.pi], size=(500, 3))
    np.testing.assert_allclose(kin.rpy_from_rotation(kin.rotation_from_rpy(eta2)), eta2, atol=1e-9)
    R = kin.rotation_from_rpy(eta2)
    np.testing.assert_allclose(kin.rotation_from_rpy(kin.rpy_from_rotation(R)), R, atol=1e-12)


def test_rotation_from_rpy_is_zyx():
    eta2 = np.array([0.3, -0.4, 1.1])
    def rz(a): return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    def ry(a): return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    def rx(a): return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    np.testing.assert_allclose(kin.rotation_from_rpy(eta2), rz(0.3) @ ry(-0.4) @ rx(1.1), atol=1e-15)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9])
def test_Q_inv_singular_pitch_raises(theta):
    with pytest.raises(kin.SingularOrientationError, match="singular"):
        kin.Q_inv([0.2, theta, 0.1])
    with pytest.raises(kin.SingularOrientationError):
        kin.rpy_from_rotation(kin.rotation_from_rpy([0.2, theta, 0.1]))


def test_analytic_jacobian_singular_pose_raises(model):
    """A pose whose pitch is exactly 90 deg: eq. (10) refuses it instead of returning inf."""
    T7 = np.eye(4)
    T7[:3, :3] = kin.rotation_from_rpy([0.2, np.pi / 2, 0.1])
    J = kin.geometric_jacobian(model, np.radians(SPEC_START_Q_DEG["line"]))
    with pytest.raises(kin.SingularOrientationError, match="90"):
        kin.analytic_jacobian_from(T7, J)


_Q0 = np.full(7, 0.5)
_R0 = np.eye(3)
_T0 = np.eye(4)
_J0 = np.ones((6, 7))
_Q_FUNCS = {  # functions of (model, q); True: a batch (N, 7) is accepted
    "frames": True, "fk": True, "origins": True, "geometric_jacobian": False,
    "analytic_jacobian": False, "fk_fast": False, "jacobian_fast": False,
}
_NOT_Q = [  # bad values of any q ({} is the argument's name) that no function accepts
    ("nan", np.r_[np.zeros(6), np.nan], Cobot7ValueError, ["{}:", "expected finite", "nan", "index 6"]),
    ("inf", np.r_[np.inf, np.zeros(6)], Cobot7ValueError, ["{}:", "expected finite", "inf", "index 0"]),
    ("short", np.zeros(6), Cobot7ValueError, ["{}:", "expected shape (7,)", "got (6,)"]),
    ("batch of 6", np.zeros((2, 6)), Cobot7ValueError, ["{}:", "(7,)", "got (2, 6)"]),
    ("3-d", np.zeros((2, 3, 7)), Cobot7ValueError, ["{}:", "(7,)", "got (2, 3, 7)"]),
    ("0-d", np.float64(0.5), Cobot7ValueError, ["{}:", "(7,)", "got ()"]),
    ("ragged", [[0.5] * 7, [0.5] * 6], Cobot7ValueError, ["{}:", "ragged"]),
    ("complex", _Q0 + 1j, Cobot7TypeError, ["{}:", "real numbers", "complex128"]),
    ("bool", np.ones(7, bool), Cobot7TypeError, ["{}:", "dtype bool"]),
    ("str list", ["1"] * 7, Cobot7TypeError, ["{}:", "dtype <U1"]),
    ("object", np.array([None] * 7), Cobot7TypeError, ["{}:", "dtype object", "None"]),
    ("None", None, Cobot7TypeError, ["{}:", "got None"]),
]
KINEMATICS_BAD = [
    *[(f, {"q": bad}, exc, [w.format("q") for w in words])
      for f in _Q_FUNCS for _, bad, exc, words in _NOT_Q],
    *[(f, {"q": np.zeros((2, 7))}, Cobot7ValueError, ["q:", "expected shape (7,)", "got (2, 7)"])
      for f, batch in _Q_FUNCS.items() if not batch],
    *[("check_q", {"q": bad}, exc, [w.format("q") for w in words]) for _, bad, exc, words in _NOT_Q],
    ("rpy_from_rotation", {"R": np.eye(4)}, Cobot7ValueError, ["R:", "(..., 3, 3)", "got (4, 4)"]),
    ("rpy_from_rotation", {"R": np.full((3, 3), np.nan)}, Cobot7ValueError, ["R:", "finite", "nan"]),
    ("rpy_from_rotation", {"R": np.eye(3) * 1j}, Cobot7TypeError, ["R:", "complex128"]),
    ("rpy_from_rotation", {"R": [[1, 0, 0], [0, 1, 0], [0, 0]]}, Cobot7ValueError, ["R:", "ragged"]),
    ("pose_vector", {"T7": np.eye(3)}, Cobot7ValueError, ["T7:", "(4, 4) or (N, 4, 4)", "got (3, 3)"]),
    ("pose_vector", {"T7": np.r_[np.eye(4)[:3], [[0, 0, 0, np.inf]]]}, Cobot7ValueError, ["T7:", "inf"]),
    ("pose_vector", {"T7": "eye"}, Cobot7TypeError, ["T7:", "<U3"]),
    ("manipulability", {"J": np.ones(7)}, Cobot7ValueError, ["J:", "(n, n)", "got (7,)"]),
    ("manipulability", {"J": np.full((6, 7), np.nan)}, Cobot7ValueError, ["J:", "finite"]),
    ("manipulability", {"J": None}, Cobot7TypeError, ["J:", "None"]),
    ("manipulability", {"J": np.ones((6, 7), bool)}, Cobot7TypeError, ["J:", "bool"]),
    ("analytic_jacobian_from", {"T7": _T0, "J": np.ones((7, 6))}, Cobot7ValueError,
     ["J:", "(6, 7)", "got (7, 6)"]),
    ("analytic_jacobian_from", {"T7": _T0[:3], "J": _J0}, Cobot7ValueError, ["T7:", "(4, 4)"]),
    ("analytic_jacobian_from", {"T7": _T0 + 0j, "J": _J0}, Cobot7TypeError, ["T7:", "complex"]),
]


@pytest.mark.parametrize("func, args, exc, words", KINEMATICS_BAD,
                         ids=[f"{f}-{i}" for i, (f, *_) in enumerate(KINEMATICS_BAD)])
def test_bad_inputs_raise_our_errors(model, func, args, exc, words):
    before = copy.deepcopy(args)
    fn = getattr(kin, func)
    with pytest.raises(exc) as info:
        fn(model, *args.values()) if func in _Q_FUNCS else fn(*args.values())
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    assert_unchanged(args, before)


@pytest.mark.parametrize("case", ["circle", "line"])
def test_spec_seeds_are_near_start_point_tool_down(model, robot, case):
    """The cases' seeds (2-decimal degrees) put E within a few mm of A with the tool down."""
    q = np.radians(SPEC_START_Q_DEG[case])
    T = robot.fk(q)
    assert np.linalg.norm(T[:3, 3] - CASE_POINTS[case][0]) < 5e-3
    np.testing.assert_allclose(T[:3, :3], kin.rotation_from_rpy(TOOL_DOWN), atol=5e-3)
    assert 0.05 < robot.manipulability(q) < 0.2
