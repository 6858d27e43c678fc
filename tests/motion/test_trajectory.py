"""Paths and the timing law of eq. (26)."""
from __future__ import annotations

import numpy as np
import pytest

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


@pytest.mark.parametrize("path", [Line(np.array([0.3, -0.3, 0.3]), np.array([0.4, -0.1, 0.2])),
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
    with pytest.raises(TrajectoryError, match=r"pitch theta = 85\.\d{3} deg at t = 1\.650 s, p = "):
        Trajectory(Line(np.array([0.3, -0.3, 0.3]), np.array([0.4, -0.2, 0.35])), 2.0, np.zeros(3),
                   np.array([0.0, np.radians(88.0), 0.0]))


def test_arc_rejects_bad_geometry():
    with pytest.raises(TrajectoryError, match="radius"):
        Arc(np.zeros(3), 0.0, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    with pytest.raises(TrajectoryError, match="orthonormal"):
        Arc(np.zeros(3), 0.1, np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0]))


def test_the_compiled_sample_equals_numpys_to_the_bit():
    # sample() runs csrc/c7ctrl.c's c7_path_sample (through _c7.path_sample) on every path the C
    # checks accept: the same bits as _sample, its numpy form, for lines and arcs of any sweep and
    # RPY change, scalar and array times before, inside and after the motion
    from cobot7_env.tasks.track import random_trajectory

    rng = np.random.default_rng(23)
    trajs = [random_trajectory(rng) for _ in range(40)] + [
        Trajectory(Arc.from_plane([0.4, 0.0, 0.4], 0.1, [0.3, 0.2, 1.0], 0.4, -4.0), 2.0,
                   np.array([0.2, 0.3, 3.0]), np.array([-0.3, -0.1, 2.5])),
        Trajectory(Line(np.array([0.3, -0.3, 0.3]), np.array([0.3, -0.3, 0.3])), 0.5)]
    for traj in trajs:
        s0, s1 = traj.path.s_range
        for t in (0.0, traj.t_f, -0.5, traj.t_f + 0.3, np.arange(4001) * 1e-3,
                  np.linspace(-0.5, traj.t_f + 0.5, 66).reshape(6, 11)):
            got, want = traj.sample(t), traj._sample(np.asarray(t, dtype=np.float64), traj.t_f, s0, s1)
            for a, b in zip(got, want):
                assert a.shape == b.shape and a.tobytes() == b.tobytes()


def test_a_path_the_c_checks_refuse_takes_the_numpy_form():
    # a full circle from 1.72 rad: s1 - s0 rounds above 2 pi, which c7_path_sample refuses
    from cobot7_env.model._core import _c7

    traj = Trajectory(Arc.from_plane([0.35, -0.2, 0.3], 0.05, [0.0, 0.0, 1.0], 1.72, 2 * np.pi), 2.0)
    t = np.linspace(0.0, 2.0, 11)
    assert _c7.path_sample(traj._c_path(), t, np.empty(66), np.empty(66), np.empty(66), 11) != 0
    for a, b in zip(traj.sample(t), traj._sample(t, 2.0, *traj.path.s_range)):
        assert a.tobytes() == b.tobytes()
    with pytest.raises(ValueError, match="path must hold 26 float64 values"):
        _c7.path_sample(np.zeros(3), t, np.empty(66), np.empty(66), np.empty(66), 11)


@pytest.mark.parametrize("start_angle, sweep", [(1.0, 1e-300), (-3.0, -1e-17), (1e6, 1e-12)])
def test_an_arc_whose_sweep_does_not_change_its_start_is_refused(start_angle, sweep):
    """A sweep too small to move start_angle in floats is a zero-length arc: refused where it is
    given (Trajectory used to divide by its empty s_range)."""
    with pytest.raises(TrajectoryError, match=r"^arc sweep: .*start_angle \+ sweep == start_angle"):
        Arc(np.array([0.4, 0.0, 0.5]), 0.1, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
            start_angle, sweep)
    arc = Arc(np.array([0.4, 0.0, 0.5]), 0.1, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
              start_angle, 1e-3)  # a sweep that moves start_angle is an arc
    assert arc.s_range[1] > arc.s_range[0]
