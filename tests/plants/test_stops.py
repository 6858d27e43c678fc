"""LimitStops (plants/stops.py): rigid, inelastic joint stops: back on the limit, the outward motion
stopped by impulses on the stopped joints only, kinetic energy never gained."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError
from cobot7_env.model import dynamics as dyn
from cobot7_env.plants.stops import LimitStops, check_limit_stops


def _mid(model):
    return 0.5 * (model.q_min + model.q_max)


def test_inside_the_limits_nothing_changes(model):
    stops, q, qd = LimitStops(model), _mid(model), np.linspace(-3.0, 3.0, 7)
    q2, qd2 = q.copy(), qd.copy()
    assert stops.apply(q2, qd2) is False and stops.contacts == 0
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(qd2, qd)


def test_one_stop_puts_the_joint_on_its_limit_and_stops_it(model):
    stops = LimitStops(model)
    q, qd = _mid(model), np.linspace(-3.0, 3.0, 7)
    q[6] = model.q_max[6] + 0.05  # joint 7 went past its upper limit, moving outward (qd > 0)
    q2, qd2 = q.copy(), qd.copy()
    assert stops.apply(q2, qd2) is True and stops.contacts == 1
    assert q2[6] == model.q_max[6] and np.array_equal(q2[:6], q[:6])
    assert abs(qd2[6]) < 1e-12
    m = dyn.mass_matrix(model, q2)
    impulse = m @ (qd2 - qd)  # the stop pushes on its own joint only, inward
    np.testing.assert_allclose(impulse[:6], 0.0, atol=1e-12)
    assert impulse[6] < 0
    assert qd2 @ m @ qd2 < qd @ m @ qd


def test_a_joint_leaving_its_stop_is_not_held(model):
    stops = LimitStops(model)
    q, qd = _mid(model), np.full(7, 1.0)
    q[4], qd[4] = model.q_min[4], 2.0  # on the lower limit, moving inward
    q2, qd2 = q.copy(), qd.copy()
    assert stops.apply(q2, qd2) is False and stops.contacts == 1
    np.testing.assert_array_equal(qd2, qd)


def test_several_stops_solve_the_complementarity_problem(model):
    """Random states with 1-7 joints past a limit: each joint on a stop ends with no outward
    velocity, its stop's impulse is inward and zero unless it is needed, the other joints get no
    impulse, and the kinetic energy does not grow."""
    stops, rng = LimitStops(model), np.random.default_rng(3)
    for _ in range(300):
        q = rng.uniform(model.q_min, model.q_max)
        for j in rng.choice(7, rng.integers(1, 8), replace=False):
            q[j] = model.q_max[j] + 0.01 if rng.random() < 0.5 else model.q_min[j] - 0.01
        qd = rng.normal(0.0, 5.0, 7)
        q2, qd2 = q.copy(), qd.copy()
        stops.apply(q2, qd2)
        assert np.all(q2 >= model.q_min) and np.all(q2 <= model.q_max)
        side = (q2 >= model.q_max).astype(float) - (q2 <= model.q_min)
        m = dyn.mass_matrix(model, q2)
        impulse = m @ (qd2 - qd)
        assert np.all(side * qd2 <= 1e-9)                      # not moving outward
        assert np.all(side * impulse <= 1e-9)                  # stops push inward
        np.testing.assert_allclose(impulse[side == 0], 0.0, atol=1e-9)
        np.testing.assert_allclose(impulse * qd2, 0.0, atol=1e-8)  # an impulse only where it stops
        assert qd2 @ m @ qd2 <= qd @ m @ qd + 1e-9


def test_a_nan_state_is_left_alone(model):
    q, qd = np.full(7, np.nan), np.zeros(7)
    assert LimitStops(model).apply(q, qd) is False and np.isnan(q).all()


@pytest.mark.parametrize("value", [1, "yes", None])
def test_limit_stops_is_a_bool(value):
    with pytest.raises(Cobot7TypeError, match=f"limit_stops: expected True or False, got {value!r}"):
        check_limit_stops(value)
    assert check_limit_stops(np.bool_(True)) is True


def test_the_compiled_stops_equal_the_numpy_ones(model):
    # csrc/c7plant.c (Cholesky solves) against apply_ref (numpy's inverse): the same joints put
    # back on the same limits, the same contacts, the velocities equal to rounding.
    stops, rng = LimitStops(model), np.random.default_rng(7)
    for _ in range(2000):
        q = rng.uniform(model.q_min - 0.2, model.q_max + 0.2)
        for j in rng.choice(7, rng.integers(0, 8), replace=False):
            q[j] = (model.q_max[j] if rng.random() < 0.5 else model.q_min[j]) + rng.choice([0.0, 0.01, -0.01])
        qd = rng.normal(0.0, 5.0, 7)
        q1, qd1, q2, qd2 = q.copy(), qd.copy(), q.copy(), qd.copy()
        changed, contacts = stops.apply(q1, qd1), stops.contacts
        assert changed == stops.apply_ref(q2, qd2) and contacts == stops.contacts
        np.testing.assert_array_equal(q1, q2)
        np.testing.assert_allclose(qd1, qd2, rtol=1e-11, atol=1e-11)
