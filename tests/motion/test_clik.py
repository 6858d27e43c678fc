"""CLIK (eq. 11-19): the paper's accuracy, null space, obstacles, DLS, the one-shot solver."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.motion import clik as ik
from cobot7_env.motion.ik import solve_ik  # 0.1's clik.solve_ik alias is gone
from cobot7_env.model import kinematics as kin
from cobot7_env.experiments.reproduce import run_kinematic
from cobot7_env.motion.trajectory import TOOL_DOWN, Line, Trajectory, TrajectoryError

from ..conftest import random_q
from cobot7_env import _c7
from cobot7_env.motion.cases import CASE_POINTS, paper_case, start_configuration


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
    """At the straight-up pose (singular, docs/model.md#robot) damping switches on and qdot stays finite."""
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
        solve_ik(model, [1.5, 0.0, 0.3], TOOL_DOWN, start_configuration(model, "line"))


def test_path_out_of_workspace_names_time_and_point(model):
    with pytest.raises(TrajectoryError, match=r"leaves the reachable workspace at t = \d\.\d{3} s, p = "):
        Trajectory(Line(CASE_POINTS["line"][0], np.array([1.4, -0.5, 0.3])), 2.0)


class _Unchecked:
    """A duck-typed trajectory that skips Trajectory's own checks: clik checks it again."""

    def __init__(self, end, t_f=2.0):
        self.A, self.end, self.t_f = CASE_POINTS["line"][0], np.asarray(end, float), t_f

    def times(self, dt):
        return np.arange(int(round(self.t_f / dt)) + 1) * dt

    def sample(self, t):
        s = np.asarray(t)[..., None] / self.t_f
        eta = np.concatenate([self.A + s * (self.end - self.A), np.broadcast_to(TOOL_DOWN, s.shape[:-1] + (3,))], -1)
        return eta, np.zeros_like(eta), np.zeros_like(eta)


def test_clik_path_out_of_workspace_names_time_and_point(model):
    with pytest.raises(TrajectoryError, match=r"leaves the reachable workspace at t = \d\.\d{3} s, p = "):
        ik.clik(model, _Unchecked([1.4, -0.5, 0.3]), start_configuration(model, "line"))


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


# --- the compiled CLIK path against the numpy reference ---------------------------------------
#
# The compiled CLIK path (csrc/c7clik.c via ik.clik_rate / ik.clik) against the numpy reference
# ik.clik_rate_ref: rates, RK4 steps, the singular pitch, the paper cases.
#
# Agreement bound: two correct floating-point implementations of eq. (19) (here: Cholesky vs
# LAPACK LU, different summation orders) can differ by about eps * kappa relative, kappa the
# condition number of the 6x6 system (and of J J^T, whose determinant sets the DLS damping). So
# the rate must agree to 1e-12 relative wherever kappa <= 1e4 (about 90 % of random in-limit
# configurations), and to 2 eps kappa elsewhere (measured: <= 0.5 eps kappa on 3000 samples).
EPS = np.finfo(float).eps
W_DIAG = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])


def _w_full():
    A = np.random.default_rng(7).normal(size=(7, 7))
    return A @ A.T + 7 * np.eye(7)


CONFIGS = {
    "default": lambda: ik.ClikConfig(),
    "no_null_space": lambda: ik.ClikConfig(null_space=False),
    "W_diag_K_vector": lambda: ik.ClikConfig(W=W_DIAG, K=np.array([50.0, 80, 100, 20, 30, 40])),
    "W_full_alpha": lambda: ik.ClikConfig(W=_w_full(), alpha=-7.5),
    "two_midrange": lambda: ik.ClikConfig(objectives=(
        (0.7, ik.JointMidrange(weights=[1, 2, 3, 0, 1, 0.5, 2])), (0.3, ik.JointMidrange()))),
}


class _PythonMidrange(ik.JointMidrange):
    """Same objective; a subclass is not a plain JointMidrange, so clik() takes the numpy path."""


def _random_reference(rng, model, q):
    eta = kin.pose_vector(kin.fk(model, q))
    eta_d = eta + rng.normal(scale=[0.05, 0.05, 0.05, 1.0, 0.5, 1.0])  # wrapped angles included
    return eta_d, rng.normal(scale=0.3, size=6)


def _kappa(model, q, config, lam2):
    JA = kin.analytic_jacobian(model, q)
    Wi = np.eye(7) if config.W_inv is None else config.W_inv
    return max(np.linalg.cond(JA @ Wi @ JA.T + lam2 * np.eye(6)), np.linalg.cond(JA @ JA.T))


def _rel(a, b):
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def _pitch_singular_q(model):
    """An in-limit q with the end-effector x axis vertical (theta = -90 deg): z6 made horizontal
    by bisection on q6, then q7 turns x7 onto +z."""
    q = model.q_mid + 0.3

    def z6z(x):
        return kin.frames(model, np.r_[q[:5], x, q[6]])[6][2, 2]

    xs = np.linspace(model.q_min[5], model.q_max[5], 200)
    vals = [z6z(x) for x in xs]
    i = next(i for i in range(len(xs) - 1) if vals[i] * vals[i + 1] < 0)
    a, b = xs[i], xs[i + 1]
    for _ in range(200):
        c = 0.5 * (a + b)
        a, b = (a, c) if z6z(a) * z6z(c) <= 0 else (c, b)
    q[5] = 0.5 * (a + b)
    R6 = kin.frames(model, q)[6][:3, :3]
    q[6] = np.arctan2(R6[2, 1], R6[2, 0])
    return q


# --- the rate ----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(CONFIGS))
def test_c_rate_matches_reference_random(model, name):
    config = CONFIGS[name]()
    assert ik._fast_opts(model, config) is not None
    rng = np.random.default_rng(101)
    n_tight = 0
    for q in random_q(model, 200, seed=100):
        eta_d, eta_d_dot = _random_reference(rng, model, q)
        qd_c, lam_c = ik.clik_rate(model, q, eta_d, eta_d_dot, config)
        qd_r, lam_r = ik.clik_rate_ref(model, q, eta_d, eta_d_dot, config)
        kappa = _kappa(model, q, config, lam_r)
        tol = 1e-12 if kappa <= 1e4 else max(1e-12, 2 * EPS * kappa)
        n_tight += kappa <= 1e4
        assert _rel(qd_c, qd_r) <= tol, (q, kappa)
        assert (lam_c > 0) == (lam_r > 0)
        assert abs(lam_c - lam_r) <= max(1e-12, 2 * EPS * kappa) * lam_r
    assert n_tight >= 150  # the flat 1e-12 bound covers most of the sample


@pytest.mark.parametrize("W", [None, W_DIAG])
def test_c_rate_matches_reference_dls_near_straight_up(model, W):
    """Near the straight-up (singular) pose the damping is on; the damped system is well
    conditioned there, so the flat 1e-12 bound holds for qdot and lambda^2."""
    config = ik.ClikConfig(W=W)
    rng = np.random.default_rng(102)
    for _ in range(200):
        q = model.q_mid + rng.uniform(-1e-2, 1e-2, 7)
        eta_d, eta_d_dot = _random_reference(rng, model, q)
        qd_c, lam_c = ik.clik_rate(model, q, eta_d, eta_d_dot, config)
        qd_r, lam_r = ik.clik_rate_ref(model, q, eta_d, eta_d_dot, config)
        assert lam_r > 0
        assert _rel(qd_c, qd_r) <= 1e-12
        assert abs(lam_c - lam_r) <= 1e-12 * lam_r


def test_c_rate_accepts_lists_and_sees_config_changes(model):
    q = start_configuration(model, "line")
    e, v, _ = paper_case("line").sample(0.7)
    config = ik.ClikConfig()
    ref = ik.clik_rate_ref(model, q, e, v, config)[0]
    np.testing.assert_allclose(ik.clik_rate(model, q, list(e), list(v), config)[0], ref, rtol=1e-12, atol=0)
    config.K = 30.0  # the packed options are dropped on assignment
    np.testing.assert_allclose(ik.clik_rate(model, q, e, v, config)[0],
                               ik.clik_rate_ref(model, q, e, v, config)[0], rtol=1e-12, atol=1e-15)
    config.null_space = False
    np.testing.assert_allclose(ik.clik_rate(model, q, e, v, config)[0],
                               ik.clik_rate_ref(model, q, e, v, config)[0], rtol=1e-12, atol=1e-15)


def test_obstacle_config_keeps_the_python_path(model):
    obstacle = ik.ObstacleDistance([[0.3, -0.3, 0.5]], [0.05])
    assert ik._fast_opts(model, ik.ClikConfig(objectives=((1.0, ik.JointMidrange()), (1.0, obstacle)))) is None
    assert ik._fast_opts(model, ik.ClikConfig(objectives=((1.0, _PythonMidrange()),))) is None


# --- the RK4 step ------------------------------------------------------------------------------



@pytest.mark.parametrize("name", ["default", "W_full_alpha", "two_midrange"])
def test_c_rk4_step_matches_python_rk4(model, name):
    config = CONFIGS[name]()
    opts = ik._fast_opts(model, config)
    params = model.c_params()
    rng = np.random.default_rng(103)
    dt = 1e-3
    for q in random_q(model, 100, seed=104, margin=0.2):
        refs = [_random_reference(rng, model, q) for _ in range(3)]
        E = np.array([r[0] for r in refs])
        V = np.array([r[1] for r in refs])
        q_r, k1_r, lam_r = ik.clik_rk4_step_ref(model, q, E, V, config, dt)
        kappa = _kappa(model, q, config, lam_r)
        if kappa > 1e4:
            continue  # the rate test covers the ill-conditioned ones
        q_c, k1_c = np.empty(7), np.empty(7)
        lam_c = _c7.clik_rk4_step(params, opts, q, E, V, dt, q_c, k1_c)
        assert _rel(k1_c, k1_r) <= 1e-12
        assert _rel(q_c - q, q_r - q) <= 1e-12  # the increment, relative
        assert abs(lam_c - lam_r) <= 1e-12 * max(lam_r, 1e-300)
        q_alias = q.copy()  # q_out may be q
        _c7.clik_rk4_step(params, opts, q_alias, E, V, dt, q_alias, k1_c)
        np.testing.assert_array_equal(q_alias, q_c)


def test_public_rk4_step_fast_equals_python(model):
    traj = paper_case("circle")
    dt = 1e-3
    t = 0.8
    E = np.array([traj.sample(t + s)[0] for s in (0.0, dt / 2, dt)])
    V = np.array([traj.sample(t + s)[1] for s in (0.0, dt / 2, dt)])
    q = start_configuration(model, "circle")
    fast = ik.clik_rk4_step(model, q, E, V, ik.ClikConfig(), dt)
    slow = ik.clik_rk4_step(model, q, E, V, ik.ClikConfig(objectives=((1.0, _PythonMidrange()),)), dt)
    assert _rel(fast[0] - q, slow[0] - q) <= 1e-12 and _rel(fast[1], slow[1]) <= 1e-12
    assert fast[2] == slow[2] == 0.0
    lists = ik.clik_rk4_step(model, q, E.tolist(), V.tolist(), ik.ClikConfig(), dt)
    np.testing.assert_array_equal(lists[0], fast[0])


# --- errors ------------------------------------------------------------------------------------

def test_singular_pitch_raises(model):
    q = _pitch_singular_q(model)
    assert np.all(q > model.q_min) and np.all(q < model.q_max)
    assert np.hypot(*kin.fk(model, q)[:2, 0]) < kin.PITCH_SINGULARITY_TOL
    config = ik.ClikConfig()
    for fn in (ik.clik_rate, ik.clik_rate_ref):
        with pytest.raises(kin.SingularOrientationError, match="90 deg"):
            fn(model, q, np.zeros(6), np.zeros(6), config)
    with pytest.raises(_c7.SingularOrientationError, match="90 deg"):
        _c7.clik_rk4_step(model.c_params(), ik._fast_opts(model, config), q, np.zeros(18), np.zeros(18),
                          1e-3, np.empty(7), np.empty(7))
    assert issubclass(_c7.SingularOrientationError, ValueError)


def test_binding_checks_its_arguments(model):
    config = ik.ClikConfig()
    opts, params = ik._fast_opts(model, config), model.c_params()
    q = start_configuration(model, "line")
    with pytest.raises(ValueError, match="opts must hold 81"):
        _c7.clik_rate(params, np.zeros(10), q, np.zeros(6), np.zeros(6), np.empty(7))
    with pytest.raises(ValueError, match=r"q\[2\] is not finite"):
        _c7.clik_rate(params, opts, np.r_[q[:2], np.nan, q[3:]], np.zeros(6), np.zeros(6), np.empty(7))
    with pytest.raises(TypeError, match="writable"):
        out = np.empty(7)
        out.setflags(write=False)
        _c7.clik_rate(params, opts, q, np.zeros(6), np.zeros(6), out)
    with pytest.raises(ValueError, match="dt is not finite"):
        _c7.clik_rk4_step(params, opts, q, np.zeros(18), np.zeros(18), float("inf"), np.empty(7), np.empty(7))


# --- the paper cases through clik() --------------------------------------------------------------

@pytest.mark.parametrize("case", ["circle", "line"])
def test_paper_cases_fast_path(model, case):
    r = run_kinematic(model, case, null_space=True)
    assert np.linalg.norm(r["eta"][:, :3] - r["eta_d"][:, :3], axis=1).max() <= 1e-10
    assert np.abs(kin.wrap_angle(r["eta_d"][:, 3:] - r["eta"][:, 3:])).max() <= 1e-9


def test_clik_fast_equals_clik_python(model):
    """The same CLIK run through the compiled RK4 step and through the numpy path."""
    traj = paper_case("line")
    q0 = start_configuration(model, "line")
    fast = ik.clik(model, traj, q0, ik.ClikConfig())
    slow = ik.clik(model, traj, q0, ik.ClikConfig(objectives=((1.0, _PythonMidrange()),)))
    assert np.abs(fast.q - slow.q).max() <= 1e-12   # measured 9e-16 rad
    assert np.abs(fast.qd - slow.qd).max() <= 1e-10  # measured 2e-13 rad/s
    np.testing.assert_array_equal(fast.dls_lambda2 > 0, slow.dls_lambda2 > 0)

def test_the_compiled_loop_equals_the_stepwise_one(model):
    # clik() without a progress callback runs _integrate_compiled (checks after the loop); with
    # one, the step-by-step loop: the same bits.
    q0 = start_configuration(model, "line")
    fast = ik.clik(model, paper_case("line"), q0, dt=0.01)
    slow = ik.clik(model, paper_case("line"), q0, dt=0.01, progress=lambda _: None)
    for a, b in ((fast.q, slow.q), (fast.qd, slow.qd), (fast.dls_lambda2, slow.dls_lambda2)):
        np.testing.assert_array_equal(a, b)


def _stepwise(params, opts, q, E3, V3, dt):
    """The knot loop clik_run replaces: clik_rk4_step per step, until one raises."""
    n = len(E3)
    Q, QD, lam = np.empty((n + 1, 7)), np.empty((n + 1, 7)), np.zeros(n + 1)
    for k in range(n):
        Q[k] = q
        q_next = np.empty(7)
        try:
            lam[k] = _c7.clik_rk4_step(params, opts, q, E3[k], V3[k], dt, q_next, QD[k])
        except ValueError as exc:  # the singular pitch (a ValueError) or a non-finite q
            return k, Q, QD, lam, exc
        q = q_next
    Q[n] = q
    return n, Q, QD, lam, None


def test_the_knot_loop_equals_its_steps_to_the_bit(model):
    # _c7.clik_run (csrc/c7clik.c c7_clik_run) against clik_rk4_step in a Python loop: the same
    # knots, rates and damping, byte for byte, and the same first failing step
    config = ik.ClikConfig()
    opts, params = ik._fast_opts(model, config), model.c_params()
    rng = np.random.default_rng(5)
    q0 = start_configuration(model, "line")
    eta0 = kin.pose_vector(kin.fk(model, q0))
    for trial, bad in enumerate([None, None, None, np.inf, 1e305]):
        n = int(rng.integers(2, 60))
        E3 = eta0 + np.cumsum(rng.normal(scale=2e-3, size=(n, 3, 6)), axis=0)
        V3 = rng.normal(scale=0.1, size=(n, 3, 6))
        if bad is not None:  # a stage state (inf) or the next start (1e305) that is not finite
            E3[n // 2, 1:] = bad
        Q, QD, lam = np.empty((n + 1, 7)), np.empty((n + 1, 7)), np.zeros(n + 1)
        done = _c7.clik_run(params, opts, q0, E3, V3, 0.01, n, Q, QD, lam)
        k, Qs, QDs, lams, exc = _stepwise(params, opts, q0, E3, V3, 0.01)
        assert done == k and (exc is None) == (bad is None) and (k < n) == (bad is not None)
        assert Q[:k + 1].tobytes() == Qs[:k + 1].tobytes()
        assert QD[:k].tobytes() == QDs[:k].tobytes() and lam[:k].tobytes() == lams[:k].tobytes()


def test_the_knot_loop_stops_at_a_start_that_is_not_finite(model):
    # a step's start (the previous step's end) that is not finite stops the loop there, where
    # clik_rk4_step raised for its q argument
    opts, params = ik._fast_opts(model, ik.ClikConfig()), model.c_params()
    q = np.r_[start_configuration(model, "line")[:3], np.nan, 0.0, 0.0, 0.0]
    Q, QD, lam = np.empty((3, 7)), np.empty((3, 7)), np.zeros(3)
    assert _c7.clik_run(params, opts, q, np.zeros(36), np.zeros(36), 1e-3, 2, Q, QD, lam) == 0
    k, _, _, _, exc = _stepwise(params, opts, q, np.zeros((2, 3, 6)), np.zeros((2, 3, 6)), 1e-3)
    assert k == 0 and "q[3] is not finite" in str(exc)


def test_the_knot_loop_stops_at_a_singular_pitch(model):
    q = _pitch_singular_q(model)
    config = ik.ClikConfig()
    opts, params = ik._fast_opts(model, config), model.c_params()
    Q, QD, lam = np.empty((3, 7)), np.empty((3, 7)), np.zeros(3)
    assert _c7.clik_run(params, opts, q, np.zeros(36), np.zeros(36), 1e-3, 2, Q, QD, lam) == 0
    np.testing.assert_array_equal(Q[0], q)


def test_the_knot_loop_checks_its_arguments(model):
    opts, params = ik._fast_opts(model, ik.ClikConfig()), model.c_params()
    q = start_configuration(model, "line")
    with pytest.raises(ValueError, match=r"Q must hold 21 float64 values, got 14"):
        _c7.clik_run(params, opts, q, np.zeros(36), np.zeros(36), 1e-3, 2, np.empty(14), np.empty(21), np.empty(3))
    with pytest.raises(ValueError, match="dt is not finite"):
        _c7.clik_run(params, opts, q, np.zeros(36), np.zeros(36), np.nan, 2, np.empty(21), np.empty(21), np.empty(3))
    with pytest.raises(ValueError, match="n must be >= 0"):
        _c7.clik_run(params, opts, q, np.zeros(0), np.zeros(0), 1e-3, -1, np.empty(0), np.empty(0), np.empty(0))
    with pytest.raises(TypeError, match="takes exactly 10 arguments"):
        _c7.clik_run(params, opts, q)
