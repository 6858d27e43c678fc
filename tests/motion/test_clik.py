"""CLIK (eq. 11-19): the paper's accuracy, null space, obstacles, DLS, the one-shot solver."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.motion import clik as ik
from cobot7_env.model import kinematics as kin
from cobot7_env.experiments.reproduce import null_space_experiment, obstacle_experiment, run_kinematic
from cobot7_env.motion.cases import CASE_POINTS, start_configuration
from cobot7_env.motion.trajectory import TOOL_DOWN, Line, Trajectory, TrajectoryError

from ..conftest import random_q


@pytest.fixture(scope="module", params=["circle", "line"])
def case_run(request, model):
    return request.param, run_kinematic(model, request.param, null_space=True)


def test_clik_paper_case_position_error(case_run):
    _, r = case_run
    assert np.linalg.norm(r["eta"][:, :3] - r["eta_d"][:, :3], axis=1).max() <= 1e-10


def test_clik_paper_case_orientation_error(case_run):
    _, r = case_run
    assert np.abs(kin.wrap_angle(r["eta_d"][:, 3:] - r["eta"][:, 3:])).max() <= 1e-9


def test_clik_paper_case_stays_inside_limits(model, case_run):
    _, r = case_run
    assert np.all(r["q"] > model.q_min) and np.all(r["q"] < model.q_max)
    assert not r["dls_active"]


def test_clik_velocity_matches_reference_twist(model, case_run):
    """J(eta_2, q) qd reproduces the reference eta_dot (the feedback term is ~0 on the path)."""
    _, r = case_run
    for k in range(0, len(r["t"]), 400):
        JA = kin.analytic_jacobian(model, r["q"][k])
        np.testing.assert_allclose(JA @ r["qd"][k], _ref_rate(case_run[0], r["t"][k]), atol=1e-7)


def _ref_rate(case, t):
    from cobot7_env.motion.cases import paper_case

    return paper_case(case).sample(t)[1]


def test_null_space_raises_margin_from_poor_start(model):
    """Documented experiment (reproduce.poorly_centred_start): >= 3x the margin without it."""
    out = null_space_experiment(model)
    assert out["min_limit_margin_with"] >= 3 * out["min_limit_margin_without"]
    assert out["max_position_error_m_with"] <= 1e-9


def test_null_space_term_leaves_the_task_alone(model):
    """(I - J+ J) z0 does not move the end effector: J qdot equals the task-space command."""
    config = ik.ClikConfig(K=0.0)
    for q in random_q(model, 20, seed=31, margin=0.3):
        eta = kin.pose_vector(kin.fk(model, q))
        if abs(np.cos(eta[4])) < 0.3:
            continue
        v = np.array([0.01, -0.02, 0.03, 0.0, 0.0, 0.0])
        qdot, lam2 = ik.clik_rate(model, q, eta, v, config)
        if lam2 == 0.0:
            np.testing.assert_allclose(kin.analytic_jacobian(model, q) @ qdot, v, atol=1e-10)


def test_obstacle_objective_increases_clearance(model):
    out = obstacle_experiment(model)
    assert out["min_clearance_with_m"] > out["min_clearance_without_m"] + 0.005
    assert out["max_position_error_m_with"] <= 1e-10


def test_obstacle_gradient_finite_differences(model):
    obstacle = ik.ObstacleDistance([[0.3, -0.3, 0.5]], [0.05], beta=None)
    q = start_configuration(model, "line")
    _, grad = obstacle.value_and_gradient(model, q)
    h = 1e-7
    fd = [(obstacle.min_distance(model, q + h * e) - obstacle.min_distance(model, q - h * e)) / (2 * h)
          for e in np.eye(7)]
    np.testing.assert_allclose(grad, fd, atol=1e-6)


def test_midrange_gradient_finite_differences(model):
    obj = ik.JointMidrange(weights=[1, 2, 1, 0.5, 1, 1, 3])
    q = random_q(model, 1, seed=32)[0]
    _, grad = obj.value_and_gradient(model, q)
    h = 1e-6
    fd = [(obj.value_and_gradient(model, q + h * e)[0] - obj.value_and_gradient(model, q - h * e)[0]) / (2 * h)
          for e in np.eye(7)]
    np.testing.assert_allclose(grad, fd, atol=1e-9)


def test_weighted_pseudoinverse_eq12(model):
    """With W, qdot minimises qdot^T W qdot among exact solutions: compare with the closed form."""
    W = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    q = start_configuration(model, "line")
    eta = kin.pose_vector(kin.fk(model, q))
    v = np.array([0.02, 0.01, -0.01, 0.0, 0.0, 0.0])
    qdot, _ = ik.clik_rate(model, q, eta, v, ik.ClikConfig(K=0.0, W=W, null_space=False))
    J = kin.analytic_jacobian(model, q)
    Wi = np.linalg.inv(W)
    np.testing.assert_allclose(qdot, Wi @ J.T @ np.linalg.solve(J @ Wi @ J.T, v), atol=1e-12)


def test_dls_activates_near_singularity(model):
    """At the straight-up pose (singular, SPEC section 1) the damping switches on and qdot stays finite."""
    q = model.q_mid + 1e-4
    eta = kin.pose_vector(kin.fk(model, q))
    qdot, lam2 = ik.clik_rate(model, q, eta, np.array([0.05, 0, 0, 0, 0, 0]), ik.ClikConfig())
    assert lam2 > 0 and np.isfinite(qdot).all() and np.abs(qdot).max() < 50


def test_solve_ik_reaches_pose_inside_limits(model):
    A = CASE_POINTS["circle"][0]
    q = start_configuration(model, "circle")
    T = kin.fk(model, q)
    np.testing.assert_allclose(T[:3, 3], A, atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], kin.rotation_from_rpy(TOOL_DOWN), atol=1e-12)
    assert np.all(q > model.q_min) and np.all(q < model.q_max)


def test_solve_ik_out_of_reach_raises(model):
    with pytest.raises(ik.IKError, match="beyond the arm's reach"):
        ik.solve_ik(model, [1.5, 0.0, 0.3], TOOL_DOWN, start_configuration(model, "line"))


def test_clik_path_out_of_workspace_names_time_and_point(model):
    traj = Trajectory(Line(CASE_POINTS["line"][0], np.array([1.4, -0.5, 0.3])), 2.0)
    with pytest.raises(TrajectoryError, match=r"leaves the reachable workspace at t = \d\.\d{3} s, p = "):
        ik.clik(model, traj, start_configuration(model, "line"))


def test_clik_limit_violation_raises(model):
    """Pushing joint 3 away from mid-range (negative alpha) drives it into its limit."""
    A = CASE_POINTS["line"][0]
    cfg = ik.ClikConfig(alpha=-150.0, objectives=((1.0, ik.JointMidrange(weights=[0, 0, 1, 0, 0, 0, 0])),))
    with pytest.raises(ik.IKError, match="joint 3 left its limits"):
        ik.clik(model, Trajectory(Line(A, A), 4.0), start_configuration(model, "line"), cfg)


def test_obstacle_softmin_gradient_finite_differences(model):
    obstacle = ik.ObstacleDistance([[0.3, -0.3, 0.5], [0.1, -0.3, 0.6]], [0.05, 0.02])
    q = start_configuration(model, "line")
    value, grad = obstacle.value_and_gradient(model, q)
    assert obstacle.min_distance(model, q) - np.log(60) / obstacle.beta <= value <= obstacle.min_distance(model, q)
    h = 1e-7
    fd = [(obstacle.value_and_gradient(model, q + h * e)[0] - obstacle.value_and_gradient(model, q - h * e)[0]) / (2 * h)
          for e in np.eye(7)]
    np.testing.assert_allclose(grad, fd, atol=1e-6)
