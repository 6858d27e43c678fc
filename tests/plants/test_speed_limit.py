"""The model's hard joint-speed limit ``qd_limit`` on every plant (plants.base.hold_speed_limit,
C's c7_hold_speed_limit), PyBullet without its hidden speed cap, and the four engines against each other
under one random torque sequence (issue 24, item 2)."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import ModelError
from cobot7_env.model import Model
from cobot7_env.model import dynamics as dyn
from cobot7_env.plants.base import make_plant

from .test_base import ENGINES, Q_MID  # Q_MID: far from every joint limit

LIMIT = np.array([2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 5.0])  # rad/s


def _needs(name):
    if name == "mujoco":
        pytest.importorskip("mujoco")
    if name == "fmu":
        pytest.importorskip("fmpy")


@pytest.mark.parametrize("name", ENGINES)
def test_every_plant_ends_each_tick_within_the_speed_limit(name):
    """Full torque on every joint for 0.3 s (away from the joint limits): every tick ends with
    |qd| <= qd_limit and has moved each joint by at most qd_limit dt, and each joint reaches its
    limit (the limit binds, it is not just slack)."""
    _needs(name)
    model = Model.default().replace(qd_limit=LIMIT)
    with make_plant(name, model) as plant:
        plant.reset(Q_MID)
        tau = model.tau_max * np.array([1, -1, 1, -1, 1, -1, 1])
        top, q_was = np.zeros(7), Q_MID
        for _ in range(300):
            plant.step(tau)
            q, qd = plant.state()
            assert np.all(np.abs(qd) <= LIMIT), qd
            assert np.all(np.abs(q - q_was) <= LIMIT * plant.dt * (1 + 1e-12)), (q - q_was) / plant.dt
            top, q_was = np.maximum(top, np.abs(qd)), q
        np.testing.assert_array_equal(top, LIMIT)


@pytest.mark.parametrize("name", ("pybullet", "mujoco", "ideal"))
def test_step_many_holds_the_limit_as_single_steps_do(name):
    _needs(name)
    model = Model.default().replace(qd_limit=LIMIT)
    tau = np.full(7, 5.0)
    states = []
    for many in (True, False):
        with make_plant(name, model) as plant:
            plant.reset(Q_MID)
            if many:
                plant.step_many(tau, 200)
            else:
                for _ in range(200):
                    plant.step(tau)
            states.append(np.concatenate(plant.state()))
    np.testing.assert_array_equal(*states)
    assert np.abs(states[0][7:]).max() == LIMIT.max()


def test_pybullet_has_no_hidden_speed_cap():
    """Joint 7 under its full torque alone passes PyBullet's old default cap of 100 rad/s within
    10 ms (tau / I ~ 2e4 rad/s^2), as on the ideal plant (within PyBullet's first-order error)."""
    model = Model.default().replace(gravity=np.zeros(3))
    tau = np.zeros(7)
    tau[6] = model.tau_max[6]
    speeds = {}
    for name in ("pybullet", "ideal"):
        with make_plant(name, model) as plant:
            plant.reset(Q_MID)
            plant.step_many(tau, 10)
            speeds[name] = plant.state()[1][6]
    assert speeds["pybullet"] > 150.0
    assert speeds["pybullet"] == pytest.approx(speeds["ideal"], rel=0.02)


@pytest.mark.parametrize("value, words", [
    ([0.0] * 7, "qd_limit[0] (joint 1) = 0 rad/s: expected a value > 0 rad/s"),
    ([-1.0] + [np.inf] * 6, "qd_limit[0] (joint 1) = -1 rad/s: expected a value > 0 rad/s"),
    ([np.nan] * 7, "qd_limit[0] = nan: expected a finite number or inf (none)"),
    ([-np.inf] * 7, "qd_limit[0] = -inf: expected a finite number or inf (none)"),
])
def test_a_bad_speed_limit_is_refused_naming_it(value, words):
    with pytest.raises(ModelError) as exc:
        Model.default().replace(qd_limit=value)
    assert words in str(exc.value)


def test_the_model_file_has_no_speed_limit_and_a_file_without_the_key_neither(tmp_path):
    """The shipped file writes inf (none); an older file without the key reads the same."""
    from cobot7_env.model.params import DATA_FILE

    assert np.all(Model.default().qd_limit == np.inf)
    text = DATA_FILE.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("qd_limit = "))
    (tmp_path / "old.toml").write_text(text.replace(line + "\n", ""))
    assert np.all(Model.load(tmp_path / "old.toml").qd_limit == np.inf)
    (tmp_path / "limited.toml").write_text(text.replace(line, "qd_limit = [3, 3, 3, 3, 3, 3, 9]"))
    np.testing.assert_array_equal(Model.load(tmp_path / "limited.toml").qd_limit, [3] * 6 + [9])


#: The largest joint-angle difference from the ideal plant (the model's RK4, fourth order) over
#: 0.2 s of _random_torques, rad, set just above what was measured: PyBullet's semi-implicit Euler
#: and MuJoCo's implicitfast (first order; 0.0289 rad each, equal to 1e-14) and MuJoCo's RK4 (the
#: same scheme: 1.2e-14); the FMU is the ideal plant's bits.
TRAJECTORY_BOUND = {"pybullet": 0.03, "mujoco": 0.03, "mujoco-RK4": 1e-13, "fmu": 0.0}


def _random_torques(model, ticks=200, hold=10, seed=3):
    """Gravity compensation at Q_MID plus uniform +-20 % of tau_max, a new draw every ``hold`` ticks."""
    rng = np.random.default_rng(seed)
    draws = rng.uniform(-0.2, 0.2, (ticks // hold, 7)) * model.tau_max
    return dyn.compute_gravity(model, Q_MID) + np.repeat(draws, hold, axis=0)


def test_the_engines_agree_under_random_torques_to_their_integrators_error():
    """One random torque sequence (nominal model, far from the joint limits, 0.2 s) on every
    engine: each stays within TRAJECTORY_BOUND of the ideal plant, and PyBullet's difference is
    its own integrator's (Richardson: twice its change from dt to dt/2, within 20 %)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("fmpy")
    model = Model.default()
    torques = _random_torques(model)

    def run(name, dt=1e-3, **opts):
        with make_plant(name, model, dt=dt, **opts) as plant:
            plant.reset(Q_MID)
            out = []
            for tau in torques:
                for _ in range(int(round(1e-3 / dt))):
                    plant.step(tau)
                out.append(plant.state()[0])
            return np.array(out)

    ideal = run("ideal")
    assert np.abs(ideal - Q_MID).max() > 0.2  # the arm moved
    qmin, qmax = model.q_min, model.q_max
    assert np.all((ideal > qmin + 0.3) & (ideal < qmax - 0.3))  # and touched no limit
    diffs = {
        "pybullet": np.abs(run("pybullet") - ideal).max(),
        "mujoco": np.abs(run("mujoco") - ideal).max(),
        "mujoco-RK4": np.abs(run("mujoco", integrator="RK4") - ideal).max(),
        "fmu": np.abs(run("fmu") - ideal).max(),
    }
    assert all(diffs[k] <= TRAJECTORY_BOUND[k] for k in diffs), diffs
    for name in ("pybullet", "mujoco"):  # the difference is the first-order integrator's
        richardson = 2 * np.abs(run(name) - run(name, dt=5e-4)).max()
        assert diffs[name] == pytest.approx(richardson, rel=0.1), (name, diffs[name], richardson)
