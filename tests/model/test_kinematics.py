"""Kinematics, eq. (1)-(10): closed forms, finite differences, round trips, singularities."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.model.robot import Robot
from cobot7_env.motion.cases import CASE_POINTS, SPEC_START_Q_DEG
from cobot7_env.motion.trajectory import TOOL_DOWN

from ..conftest import random_q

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


@pytest.mark.parametrize("bad, message", [
    (np.zeros(6), r"expected shape \(7,\)"),
    (np.full(7, np.nan), "NaN or inf"),
    (np.r_[np.zeros(6), np.inf], "NaN or inf"),
])
def test_fk_bad_input_raises(robot, bad, message):
    with pytest.raises(ValueError, match=message):
        robot.fk(bad)
    with pytest.raises(ValueError, match=message):
        robot.jacobian(bad)


@pytest.mark.parametrize("case", ["circle", "line"])
def test_spec_seeds_are_near_start_point_tool_down(model, robot, case):
    """The SPEC seeds (2-decimal degrees) put E within a few mm of A with the tool down."""
    q = np.radians(SPEC_START_Q_DEG[case])
    T = robot.fk(q)
    assert np.linalg.norm(T[:3, 3] - CASE_POINTS[case][0]) < 5e-3
    np.testing.assert_allclose(T[:3, :3], kin.rotation_from_rpy(TOOL_DOWN), atol=5e-3)
    assert 0.05 < robot.manipulability(q) < 0.2
