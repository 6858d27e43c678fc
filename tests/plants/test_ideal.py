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
