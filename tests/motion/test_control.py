"""Computed torque (eq. 24-25) and the plants: error dynamics, saturation, tracking targets."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import dynamics as dyn
from cobot7_env.motion.control import ComputedTorqueController, computed_torque
from cobot7_env.plants.ideal import IdealPlant
from cobot7_env.plants.pybullet import PyBulletPlant
from cobot7_env.experiments.reproduce import run_dynamic, run_kinematic

from ..conftest import random_q


def test_computed_torque_is_eq25(model):
    rng = np.random.default_rng(41)
    for q in random_q(model, 20, seed=42):
        qd, q_d, qd_d, qdd_d = rng.normal(size=(4, 7)) * [[1], [0.1], [1], [1]] + [[0], [0], [0], [0]]
        q_d = q + 0.01 * q_d
        y = qdd_d + 40 * (qd_d - qd) + 400 * (q_d - q)
        expected = dyn.mass_matrix(model, q) @ y + dyn.compute_coriolis_matrix(model, q, qd) @ qd + dyn.compute_gravity(model, q)
        np.testing.assert_allclose(computed_torque(model, q, qd, q_d, qd_d, qdd_d), expected, atol=1e-10)


def test_error_dynamics_are_critically_damped(model):
    """On the ideal plant, e'' + Kd e' + Kp e = 0: a step error decays as (1 + 20 t) e^{-20 t}.

    The torque is held over each 1 ms tick (zero-order hold), which shifts the discrete response
    by ~omega dt = 2 %; a wrong gain or a missing term would be far outside that."""
    q_d = random_q(model, 1, seed=43, margin=0.5)[0]
    plant = IdealPlant(model)
    e0 = 1e-3
    plant.reset(q_d - e0)
    ctl = ComputedTorqueController(model, saturate=False)
    ctl.set_goal(q_d)
    for k in range(200):
        q, qd = plant.state()
        plant.step(ctl.run_controller(q, qd))
    t = 0.2
    expected = e0 * (1 + 20 * t) * np.exp(-20 * t)
    np.testing.assert_allclose(q_d - plant.state()[0], expected, rtol=3e-2)


def test_saturation_is_flagged_and_clipped(model):
    q = random_q(model, 1, seed=44, margin=0.5)[0]
    ctl = ComputedTorqueController(model)
    ctl.set_goal(q + 1.0)
    tau = ctl.run_controller(q, np.zeros(7))
    assert ctl.saturated and np.all(np.abs(tau) <= model.tau_max)
    ctl.set_goal(q, np.zeros(7), np.zeros(7))
    ctl.run_controller(q, np.zeros(7))
    assert not ctl.saturated


@pytest.mark.parametrize("case", ["circle", "line"])
@pytest.mark.parametrize("plant_cls", [PyBulletPlant, IdealPlant])
def test_dynamic_stage_tracks_within_paper_error(model, case, plant_cls):
    kinr = run_kinematic(model, case)
    plant = plant_cls(model)
    try:
        r = run_dynamic(case, plant, model=model, kinematic=kinr)
    finally:
        plant.close()
    err = np.linalg.norm(r["eta"][:, :3] - r["eta_d"][:, :3], axis=1)
    assert err.max() <= 1e-4
    assert r["saturated_ticks"] == 0
    assert np.all(r["q"] > model.q_min) and np.all(r["q"] < model.q_max)


def test_pybullet_plant_free_fall_matches_model(model):
    """With zero torque PyBullet and the model's forward dynamics agree over 50 ms (both 1 ms steps)."""
    q0 = random_q(model, 1, seed=45, margin=0.5)[0]
    pb, ideal = PyBulletPlant(model), IdealPlant(model)
    try:
        for p in (pb, ideal):
            p.reset(q0)
        for _ in range(50):
            pb.step(np.zeros(7))
            ideal.step(np.zeros(7))
        fall = np.abs(ideal.state()[0] - q0).max()
        assert fall > 1e-2  # it did fall
        # PyBullet's semi-implicit Euler vs RK4: first-order apart, ~1 % of the motion here.
        assert np.abs(pb.state()[0] - ideal.state()[0]).max() < 0.03 * fall
    finally:
        pb.close()


def test_pybullet_plant_damping_applied(model):
    """Gravity compensated, one tick: PyBullet's velocities are the exact solution over the tick of
    M qdd = f - B qd with M and the undamped force f frozen (scipy's expm of -A dt, A = M^-1 B):
    expm(-A dt) qd0 + A^-1 (I - expm(-A dt)) M^-1 f, M^-1 f the undamped acceleration (Coriolis)."""
    linalg = pytest.importorskip("scipy.linalg")
    damped = model.replace(damping=np.full(7, 2.0))
    q0 = random_q(model, 1, seed=46, margin=0.5)[0]
    qd0 = np.full(7, 0.5)
    g = dyn.compute_gravity(model, q0)
    plant = PyBulletPlant(damped)
    try:
        plant.reset(q0, qd0)
        plant.step(g)
        qd = plant.state()[1]
    finally:
        plant.close()
    a = np.linalg.solve(dyn.mass_matrix(model, q0), np.diag(damped.damping))
    decay = linalg.expm(-a * 1e-3)
    rest = dyn.forward_dynamics(model, q0, qd0, g)  # undamped: the Coriolis acceleration
    np.testing.assert_allclose(qd, decay @ qd0 + np.linalg.solve(a, np.eye(7) - decay) @ rest, rtol=1e-3, atol=1e-4)
    assert np.all(qd < qd0)  # and it did decelerate every joint


def test_pybullet_under_stiff_damping_reaches_the_steady_speed_of_the_torque(model):
    """A constant torque on joint 7 under b = 1 N m s/rad on every joint (b dt / I = 1.9 there),
    no gravity: the speed settles at tau / b, as the continuous dynamics say (an exact flow of the
    start velocity alone, the torque's increment of each tick left undamped, settles 2.2x higher)."""
    weightless = model.replace(gravity=np.zeros(3), damping=np.full(7, 1.0))
    tau = np.zeros(7)
    tau[6] = 0.01
    plant = PyBulletPlant(weightless)
    try:
        plant.reset(np.radians([0.0, 180.0, 0.0, 180.0, 0.0, 180.0, 0.0]))
        plant.step_many(tau, 300)
        qd = plant.state()[1]
    finally:
        plant.close()
    assert qd[6] == pytest.approx(0.01, rel=0.01)
    assert np.abs(qd[:6]).max() < 1e-4


def test_plant_rejects_bad_state(model):
    plant = IdealPlant(model)
    with pytest.raises(ValueError, match="q0"):
        plant.reset(np.full(7, np.nan))
    with pytest.raises(ValueError, match="tau"):
        plant.reset(np.zeros(7) + 1.0)
        plant.step(np.zeros(6))
