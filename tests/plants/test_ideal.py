"""IdealPlant (plants/ideal.py): the model's RK4, step_many, copies and input checks."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import dynamics as dyn
from cobot7_env.plants.ideal import IdealPlant

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])


def test_step_is_the_model_rk4(model):
    plant = IdealPlant(model, dt=1e-3)
    plant.reset(Q0)
    tau = np.linspace(-2.0, 2.0, 7)
    plant.step(tau)
    q, qd = dyn.rk4_step(model, Q0, np.zeros(7), tau, 1e-3)
    np.testing.assert_array_equal(plant.state()[0], q)
    np.testing.assert_array_equal(plant.state()[1], qd)


def test_step_many_equals_repeated_steps(model):
    a, b = IdealPlant(model), IdealPlant(model)
    for p in (a, b):
        p.reset(Q0, np.full(7, 0.1))
    tau = [1.0, 2.0, 0.5, 0.5, 0.1, 0.1, 0.0]
    a.step_many(tau, 10)
    for _ in range(10):
        b.step(tau)
    np.testing.assert_array_equal(a.state()[0], b.state()[0])
    np.testing.assert_array_equal(a.state()[1], b.state()[1])


def test_reset_checks_its_input(model):
    plant = IdealPlant(model)
    with pytest.raises(ValueError):
        plant.reset(np.zeros(6))
    with pytest.raises(ValueError):
        plant.reset(np.full(7, np.nan))


def _random_torque_ticks(model, plant, n_steps: int, seed: int = 0):
    """(q, qd) after every tick of n_steps env-like steps (10 ticks of one random torque in
    [-tau_max, tau_max] each) from Q0."""
    rng, states = np.random.default_rng(seed), []
    plant.reset(Q0)
    for _ in range(n_steps):
        tau = rng.uniform(-1.0, 1.0, 7) * model.tau_max
        for _ in range(10):
            plant.step(tau)
            states.append(plant.state())
    return states


def test_limit_stops_hold_every_tick_exactly(model):
    """Random full torques drive the joints into their limits within ~0.1 s: with limit_stops the
    joints never end a tick outside them (tolerance 0), without (the default) they pass them."""
    states = _random_torque_ticks(model, IdealPlant(model, limit_stops=True), 300)
    q = np.array([s[0] for s in states])
    assert np.all(q >= model.q_min) and np.all(q <= model.q_max)
    assert np.any((q == model.q_min) | (q == model.q_max))  # the stops were hit
    free = np.array([s[0] for s in _random_torque_ticks(model, IdealPlant(model), 30)])
    assert np.any((free < model.q_min) | (free > model.q_max))


def test_away_from_the_limits_the_stops_change_nothing(model):
    a, b = IdealPlant(model), IdealPlant(model, limit_stops=True)
    for p in (a, b):
        p.reset(Q0)
        p.step_many(np.linspace(-1.0, 1.0, 7), 50)
    for x, y in zip(a.state(), b.state()):
        np.testing.assert_array_equal(x, y)


def test_step_many_is_n_rk4_steps_bit_for_bit():
    from cobot7_env.model import dynamics as dyn
    from cobot7_env.model.params import Model
    from cobot7_env.plants.ideal import IdealPlant
    from cobot7_env.plants.stops import LimitStops

    model = Model.default()
    q0, tau = 0.5 * (model.q_min + model.q_max), 0.3 * model.tau_max
    for limit_stops in (False, True):
        plant = IdealPlant(model, limit_stops=limit_stops)
        plant.reset(q0)
        plant.step_many(tau, 300)  # long enough to reach a stop under this torque
        q, qd, stops = q0.copy(), np.zeros(7), LimitStops(model)
        for _ in range(300):
            q, qd = dyn.rk4_step(model, q, qd, tau, plant.dt)
            if limit_stops:
                stops.apply(q, qd)
        got = plant.state()
        np.testing.assert_array_equal(got[0], q)
        np.testing.assert_array_equal(got[1], qd)
        if limit_stops:
            assert plant._stops.contacts == stops.contacts > 0


def test_step_many_with_many_stops_is_rk4_and_apply_bit_for_bit(model):
    # random full torques: joints hit and leave their stops often, so most ticks start where a
    # stop computed M (csrc/c7plant.c hands it to the next tick's first RK4 stage)
    from cobot7_env.plants.stops import LimitStops

    plant, stops = IdealPlant(model, limit_stops=True), LimitStops(model)
    plant.reset(Q0)
    q, qd = np.array(Q0, dtype=np.float64), np.zeros(7)
    rng, touched = np.random.default_rng(9), 0
    for _ in range(60):
        tau = rng.uniform(-1.0, 1.0, 7) * model.tau_max
        plant.step_many(tau, 10)
        for _ in range(10):
            q, qd = dyn.rk4_step(model, q, qd, tau, plant.dt)
            stops.apply(q, qd)
            touched += stops.contacts > 0
        got = plant.state()
        assert got[0].tobytes() == q.tobytes() and got[1].tobytes() == qd.tobytes()
    assert touched > 100  # the stops did act on many ticks


def test_step_many_reports_an_overflow_as_rk4_step_does():
    from cobot7_env.errors import PhysicsOverflowError
    from cobot7_env.model.params import Model
    from cobot7_env.plants.ideal import IdealPlant

    model = Model.default()
    plant = IdealPlant(model)
    plant.reset(0.5 * (model.q_min + model.q_max))
    with pytest.raises(PhysicsOverflowError):
        plant.step_many(np.full(7, 1e300), 5)


def test_step_mode_is_the_modes_torque_then_step(model):
    """step_mode (an env step's ticks in one C call): torque mode's a * tau_max plus noise,
    saturated, then step(), against the stops with friction: the same bits and contacts as the ticks
    one by one, and the effort summed as the arm sums it."""
    from cobot7_env.envs.arm import ArmConfig
    from cobot7_env.envs.modes import TorqueMode
    from cobot7_env.model._core import _c7
    from cobot7_env.motion.control import ComputedTorqueController

    mode = TorqueMode(model, ComputedTorqueController(model, saturate=False), ArmConfig())
    a, noise = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0]), np.random.default_rng(0).normal(0, 5.0, (10, 7))
    fast, slow = IdealPlant(model, limit_stops=True), IdealPlant(model, limit_stops=True)
    start = np.where(a > 0, model.q_max - 0.01, model.q_min + 0.01)  # 10 mrad from the limits a pushes to
    for p in (fast, slow):
        p.reset(start, np.full(7, 2.0))
        p.set_damping(np.full(7, 0.5))
    effort, contacts = 0.0, []
    for _ in range(5):
        _c7.mode_begin(mode.cfg, mode.state, a)
        assert fast.step_mode(mode.cfg, mode.state, None, 0, noise) == 10
        for k in range(10):
            u = a * model.tau_max + noise[k]
            u = np.clip(u, -model.tau_max, model.tau_max) if np.any(np.abs(u) > model.tau_max) else u
            effort += float(np.mean((u / model.tau_max) ** 2))
            slow.step(u)
        assert fast.state()[0].tobytes() == slow.state()[0].tobytes()
        assert fast.state()[1].tobytes() == slow.state()[1].tobytes()
        assert fast._stops.contacts == slow._stops.contacts
        contacts.append(slow._stops.contacts)
        assert mode.state[_c7.MODE_EFFORT] == effort and mode.state[_c7.MODE_SAT] == 1.0
        effort = 0.0
    assert max(contacts) > 0  # the stops were hit


def test_step_mode_refuses_another_tick(model):
    from cobot7_env.envs.arm import ArmConfig
    from cobot7_env.envs.modes import TorqueMode
    from cobot7_env.errors import Cobot7ValueError
    from cobot7_env.motion.control import ComputedTorqueController

    mode = TorqueMode(model, ComputedTorqueController(model, saturate=False), ArmConfig())
    plant = IdealPlant(model, dt=2e-3)
    plant.reset(Q0)
    with pytest.raises(Cobot7ValueError, match=r"cfg: its tick 0.001 s is not this plant's dt = 0.002 s"):
        plant.step_mode(mode.cfg, mode.state, None, 0, None)
