"""PyBulletPlant and PyBulletSim (plants/pybullet.py): step_many, damping, rendering, clients."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.plants.ideal import IdealPlant
from cobot7_env.plants.pybullet import PyBulletPlant, PyBulletSim

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])


def test_step_many_equals_repeated_steps(model):
    a, b = PyBulletPlant(model), PyBulletPlant(model)
    for p in (a, b):
        p.reset(Q0)
    tau = np.array([1.0, 2.0, 0.5, 0.5, 0.1, 0.1, 0.0])
    a.step_many(tau, 10)
    for _ in range(10):
        b.step(tau)
    np.testing.assert_array_equal(a.state()[0], b.state()[0])
    np.testing.assert_array_equal(a.state()[1], b.state()[1])
    a.close()
    b.close()


def test_damping_is_applied_by_the_plant(model):
    # With the model's damping b the PyBullet plant must slow down like the model's RK4 does
    # (PyBullet's own joint damping is off: the plant subtracts b qd itself).
    damped = model.replace(damping=np.full(7, 0.05))  # b dt / I stays small: explicit damping is stable
    free, pb, ideal = PyBulletPlant(model), PyBulletPlant(damped), IdealPlant(damped)
    qd0 = np.full(7, 0.5)
    for p in (free, pb, ideal):
        p.reset(Q0, qd0)
        p.step_many(np.zeros(7), 50)
    drop = np.abs(free.state()[1] - ideal.state()[1]).max()
    assert np.abs(pb.state()[1] - ideal.state()[1]).max() < 0.05 * drop
    free.close()
    pb.close()


def test_renderer_draws_markers(model):
    plant = PyBulletPlant(model)
    plant.reset(Q0)
    sim = plant.renderer
    assert isinstance(sim, PyBulletSim)
    body = sim.add_marker((0.3, -0.4, 0.3), 0.02)
    sim.move_body(body, (0.3, -0.3, 0.3))
    image = sim.render(64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8 and image.std() > 1
    plant.close()
    plant.close()
    assert plant.sim.client is None


def test_no_dead_helpers():
    assert not hasattr(PyBulletSim, "link_pose") and not hasattr(PyBulletSim, "add_polyline")


def test_reset_checks_its_input(model):
    plant = PyBulletPlant(model)
    with pytest.raises(ValueError):
        plant.reset(np.zeros(5))
    plant.close()


# --- copies and half-built objects ---------------------------------------------------------------

@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copy_has_its_own_client_and_continues_bit_for_bit(model, how):
    import copy
    import pickle

    a = PyBulletPlant(model.replace(damping=np.full(7, 0.2)))
    a.reset(Q0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        a.step(rng.uniform(-20.0, 20.0, 7))
    b = pickle.loads(pickle.dumps(a)) if how == "pickle" else copy.deepcopy(a)
    assert b.sim.client._client != a.sim.client._client
    for tau in rng.uniform(-20.0, 20.0, (300, 7)):
        a.step(tau)
        b.step(tau)
    for x, y in zip(a.state(), b.state()):
        np.testing.assert_array_equal(x, y, strict=True)
    b.close()
    a.step(np.zeros(7))  # closing the copy left the original's client open
    assert np.isfinite(a.state()[0]).all()
    a.close()
    closed = copy.deepcopy(a)  # a closed plant copies as closed: no client is opened
    assert closed.sim.client is None
    closed.close()


def test_half_built_sim_deletes_quietly(monkeypatch):
    import gc
    import sys

    unraisable = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    sim = PyBulletSim.__new__(PyBulletSim)  # what a failed copy or __init__ leaves behind
    sim.close()
    del sim
    gc.collect()
    assert unraisable == []


SIZE_CASES = [(-5, 24, "width", "-5", ValueError), (32, 0, "height", "0", ValueError),
              (8193, 24, "width", "8193", ValueError), (32, 10 ** 6, "height", "1000000", ValueError),
              (32.0, 24, "width", "32.0", TypeError), (32, "24", "height", "'24'", TypeError),
              (True, 24, "width", "True", TypeError)]


@pytest.mark.parametrize(("width", "height", "name", "value", "exc"), SIZE_CASES)
def test_render_checks_its_size_before_pybullet(model, width, height, name, value, exc):
    # TinyRenderer aborts the process (std::bad_alloc, exit 134) on these; a clear error instead.
    from cobot7_env.errors import Cobot7Error
    from cobot7_env.plants.pybullet import MAX_IMAGE_SIZE

    sim = PyBulletSim(model)
    with pytest.raises(exc, match=rf"{name}: expected .*pixels in \[1, {MAX_IMAGE_SIZE}\], got {value}") as info:
        sim.render(width, height)
    assert isinstance(info.value, Cobot7Error)
    assert sim.render(np.int64(8), 6).shape == (6, 8, 3)
    sim.close()


def test_render_size_limit_is_the_envs():
    from cobot7_env.envs._checks import MAX_FRAME_SIZE
    from cobot7_env.plants.pybullet import MAX_IMAGE_SIZE

    assert MAX_FRAME_SIZE == MAX_IMAGE_SIZE


def test_the_urdf_limits_are_held(model):
    """PyBullet's limit constraint: a joint driven into its limit passes it by about one tick of its
    travel (speed x dt) and, pushed on, rests on it; limit_stops=False is refused (the URDF always
    has its limits)."""
    from cobot7_env.errors import Cobot7ValueError
    from cobot7_env.model import dynamics as dyn

    plant = PyBulletPlant(model, limit_stops=True)
    q = Q0.copy()
    q[6] = model.q_max[6] - 0.05
    plant.reset(q)
    excess, speed = [], 0.0
    for _ in range(300):
        q, qd = plant.state()
        if q[6] < model.q_max[6]:
            speed = qd[6]  # the speed at contact: the last one before the limit
        tau = dyn.compute_gravity(model, q)
        tau[6] += 3.0
        plant.step(tau)
        excess.append(plant.state()[0][6] - model.q_max[6])
    assert 0.0 < max(excess) <= 1.5 * speed * plant.dt
    assert abs(excess[-1]) < 1e-9
    plant.close()
    with pytest.raises(Cobot7ValueError, match="limit_stops: PyBullet always holds the URDF's joint limits"):
        PyBulletPlant(model, limit_stops=False)
