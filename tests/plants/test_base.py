"""The plant protocol and registry (plants/base.py): every registered plant satisfies it, and a free
fall agrees between the engines to their integration error."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.plants import base
from cobot7_env.plants.base import Plant, make_plant, plant_factory, plant_names, register_plant
from cobot7_env.plants.ideal import IdealPlant

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])  # inside every joint's limits
QD0 = np.array([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.4])
METHODS = ("reset", "step", "step_many", "state", "close")


def test_builtin_names():
    assert {"pybullet", "ideal", "fmu", "mujoco"} <= set(plant_names())


@pytest.mark.parametrize("name", ["pybullet", "ideal", "fmu", "mujoco"])
def test_registered_factories_have_the_protocol(name):
    if name == "fmu":
        pytest.importorskip("fmpy")
    cls = plant_factory(name)
    for method in METHODS:
        assert callable(getattr(cls, method, None)), (name, method)


@pytest.mark.parametrize("name", ["pybullet", "ideal", "mujoco"])
def test_instances_satisfy_the_protocol(model, name):
    if name == "mujoco":
        pytest.importorskip("mujoco")
    with make_plant(name, model, dt=1e-3) as plant:
        assert isinstance(plant, Plant) and plant.dt == 1e-3
        plant.reset(Q0, QD0)
        q, qd = plant.state()
        np.testing.assert_allclose(q, Q0, atol=1e-12)
        np.testing.assert_allclose(qd, QD0, atol=1e-12)
        q[:] = 0.0  # fresh arrays: changing them changes nothing
        np.testing.assert_allclose(plant.state()[0], Q0, atol=1e-12)
    plant.close()  # idempotent


def test_unknown_and_bad_registrations(model):
    with pytest.raises(ValueError, match="unknown"):
        make_plant("no_such_engine", model)
    with pytest.raises(TypeError):
        register_plant("", IdealPlant)
    with pytest.raises(TypeError):
        register_plant("x", 42)


def test_a_new_engine_is_one_registration(model, monkeypatch):
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    made = []

    def factory(m, *, dt, **opts):
        made.append(opts)
        return IdealPlant(m, dt)

    register_plant("counting", factory)
    from cobot7_env.envs.arm import Arm
    from cobot7_env.envs.core import Cobot7Env
    from cobot7_env.tasks.track import TrackTask

    arm = Arm(model, plant="counting", plant_options={"tag": 1})
    env = Cobot7Env(arm, TrackTask(model, "line", arm.dt))
    env.reset(seed=0)
    env.step(np.zeros(7))
    env.close()
    assert made == [{"tag": 1}]


def _fall(name, model, dt, t=0.2):
    with make_plant(name, model, dt=dt) as plant:
        plant.reset(Q0, QD0)
        plant.step_many(np.zeros(7), int(round(t / dt)))
        return plant.state()


def test_free_fall_agrees_to_the_integration_error(model):
    # PyBullet integrates with semi-implicit Euler (first order): its error e(dt) ~ c dt, so
    # e(dt) ~ 2 |x(dt) - x(dt/2)| (Richardson). The ideal plant's RK4 is fourth order: its own
    # error is |x(dt) - x(dt/2)| * 16/15, negligible here. If both integrate the same rigid-body
    # model, PyBullet - RK4 must be PyBullet's Richardson estimate, to its next-order terms (10 %).
    dt = 1e-3
    q_rk, qd_rk = _fall("ideal", model, dt)
    q_rk2, _ = _fall("ideal", model, dt / 2)
    q_pb, qd_pb = _fall("pybullet", model, dt)
    q_pb2, qd_pb2 = _fall("pybullet", model, dt / 2)
    rk4_error = np.abs(q_rk - q_rk2).max() * 16 / 15
    assert rk4_error < 1e-8
    est_q, est_qd = 2 * np.abs(q_pb - q_pb2).max(), 2 * np.abs(qd_pb - qd_pb2).max()
    assert np.abs(q_pb - q_rk).max() == pytest.approx(est_q, rel=0.1, abs=rk4_error)
    assert np.abs(qd_pb - qd_rk).max() == pytest.approx(est_qd, rel=0.1)
    assert est_q < 1e-2  # and the fall did move: 0.2 s from QD0 under gravity
    assert np.abs(q_rk - Q0).max() > 0.1
