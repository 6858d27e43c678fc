"""``Robot``, the public math facade: each method is the model layer's algorithm, on its model."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env import Robot
from cobot7_env.errors import Cobot7TypeError
from cobot7_env.model import dynamics as dyn
from cobot7_env.model import kinematics as kin

from ..conftest import random_q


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
