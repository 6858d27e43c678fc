"""Paths and the timing law of eq. (26)."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.motion.cases import CASE_POINTS, paper_case
from cobot7_env.motion.trajectory import Arc, Line, Trajectory, TrajectoryError, timing_law


def test_timing_law_end_points_and_rest():
    s, sd, sdd = timing_law(np.array([0.0, 2.5, 5.0]), 5.0, 0.0, np.pi)
    np.testing.assert_allclose(s, [0.0, np.pi / 2, np.pi], atol=1e-15)
    np.testing.assert_allclose(sd[[0, 2]], 0.0, atol=1e-15)
    np.testing.assert_allclose(sdd[[0, 2]], 0.0, atol=1e-15)


def test_timing_law_derivatives_finite_differences():
    t, h = np.linspace(0.1, 2.9, 50), 1e-6
    s, sd, sdd = timing_law(t, 3.0, 0.2, 1.7)
    np.testing.assert_allclose(sd, (timing_law(t + h, 3.0, 0.2, 1.7)[0] - timing_law(t - h, 3.0, 0.2, 1.7)[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(sdd, (timing_law(t + h, 3.0, 0.2, 1.7)[1] - timing_law(t - h, 3.0, 0.2, 1.7)[1]) / (2 * h), atol=1e-7)


def test_timing_law_holds_after_t_f():
    s, sd, sdd = timing_law(7.0, 5.0, 0.0, 1.0)
    assert (s, sd, sdd) == (1.0, 0.0, 0.0)


@pytest.mark.parametrize("t_f", [0.0, -1.0, float("nan"), float("inf")])
def test_timing_law_bad_duration(t_f):
    with pytest.raises(TrajectoryError, match="t_f"):
        timing_law(0.5, t_f)


def test_paper_circle_is_half_circle_from_A_to_B():
    traj = paper_case("circle")
    A, B = CASE_POINTS["circle"]
    eta, eta_d, _ = traj.sample(np.array([0.0, traj.t_f]))
    np.testing.assert_allclose(eta[0, :3], A, atol=1e-15)
    np.testing.assert_allclose(eta[1, :3], B, atol=1e-12)
    assert traj.path.radius == pytest.approx(0.13304, abs=1e-5)
    np.testing.assert_allclose(traj.path.u, [0.9988, 0.049, 0.0], atol=1e-3)  # SPEC section 4
    p = traj.sample(np.linspace(0, traj.t_f, 101))[0][:, :3]
    np.testing.assert_allclose(np.linalg.norm(p - traj.path.center, axis=1), traj.path.radius, atol=1e-12)
    assert np.all(p[:, 0] >= min(A[0], B[0]) - 1e-12)  # bulges away from the base (+x)
    np.testing.assert_allclose(eta_d, 0.0, atol=1e-15)  # at rest at both ends


def test_paper_line_from_A_to_B_tool_down():
    traj = paper_case("line")
    A, B = CASE_POINTS["line"]
    eta = traj.sample(np.linspace(0, 3.0, 31))[0]
    np.testing.assert_allclose(eta[0, :3], A)
    np.testing.assert_allclose(eta[-1, :3], B, atol=1e-15)
    np.testing.assert_allclose(eta[:, 3:], np.tile([0, 0, np.pi], (31, 1)))
    d = np.cross(eta[:, :3] - A, B - A)
    np.testing.assert_allclose(d, 0.0, atol=1e-15)


@pytest.mark.parametrize("path", [Line(np.zeros(3), np.array([0.1, 0.2, -0.1])),
                                  Arc.from_plane([0.3, 0.0, 0.3], 0.1, [0.2, 0.3, 1.0], 0.3, 2.0)])
def test_sample_velocity_acceleration_finite_differences(path):
    traj = Trajectory(path, 2.0, np.array([0.1, 0.2, 3.0]), np.array([-0.4, -0.1, 2.5]))
    t, h = np.linspace(0.05, 1.95, 40), 1e-6
    eta, eta_d, eta_dd = traj.sample(t)
    np.testing.assert_allclose(eta_d, (traj.sample(t + h)[0] - traj.sample(t - h)[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(eta_dd, (traj.sample(t + h)[1] - traj.sample(t - h)[1]) / (2 * h), atol=1e-6)


def test_rpy_interpolation_formula_after_eq26():
    start, end = np.array([0.0, 0.0, np.pi]), np.array([0.8, 0.1, np.pi])
    traj = Trajectory(Line(np.zeros(3), np.ones(3) * 0.1), 4.0, start, end)
    t = 1.3
    sigma = (np.pi * t / 4.0 - 0.5 * np.sin(2 * np.pi * t / 4.0)) / np.pi
    np.testing.assert_allclose(traj.sample(t)[0][3:], start + (end - start) * sigma, atol=1e-15)


def test_pitch_near_90_deg_is_refused_with_time_and_point():
    with pytest.raises(TrajectoryError, match=r"pitch.*t = 2.000 s, p = "):
        Trajectory(Line(np.zeros(3), np.ones(3)), 2.0, np.zeros(3), np.array([0.0, np.radians(88.0), 0.0]))


def test_arc_rejects_bad_geometry():
    with pytest.raises(TrajectoryError, match="radius"):
        Arc(np.zeros(3), 0.0, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    with pytest.raises(TrajectoryError, match="orthonormal"):
        Arc(np.zeros(3), 0.1, np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0]))
