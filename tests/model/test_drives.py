"""The model file's optional [drives] table (issue 29 item 2, docs/model.md#drives): absent, the
paper's model; present, the armature on M's diagonal, the gear friction in the bias and the joint
torque limit min(tau_max, ratio x motor limit), the C core against the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import DATA_FILE, Model, ModelError, tomllib
from cobot7_env.model import dynamics as dyn
from cobot7_env.model._core import _c7
from cobot7_env.model.modelfile import DRIVES_FILE
from cobot7_env.motion.control import ComputedTorqueController

from ..conftest import random_q
from .test_derivatives import lib  # noqa: F401  (the fixture: c7deriv.c and c7dyn.c compiled)
from .test_params import to_toml


@pytest.fixture(scope="module")
def drives() -> Model:
    return Model.load(DRIVES_FILE)


def _raw(path=DRIVES_FILE) -> dict:
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def _states(model: Model, n: int, seed: int):
    rng = np.random.default_rng(seed)
    for q in random_q(model, n, seed=seed):
        yield q, rng.uniform(-2.0, 2.0, 7), rng.uniform(-5.0, 5.0, 7)


# --- the file -------------------------------------------------------------------------------------
def test_the_example_is_the_default_model_plus_a_drives_table():
    example, default = _raw(), _raw(DATA_FILE)
    assert example.pop("drives") and "drives" not in default
    assert example == default


def test_without_the_table_the_model_has_no_drives(model):
    assert not model.has_drives
    np.testing.assert_array_equal(model.armature, np.zeros(7))
    np.testing.assert_array_equal(model.joint_damping, model.damping)
    np.testing.assert_array_equal(model.tau_max, _raw(DATA_FILE)["limits"]["tau_max"])
    np.testing.assert_array_equal(model.c_params()[_c7.P_ARMATURE : _c7.P_VEPS], np.zeros(14))


def test_the_example_loads_its_numbers(drives):
    d = _raw()["drives"]
    assert drives.has_drives
    np.testing.assert_array_equal(drives.gear_ratio, d["gear_ratio"])
    np.testing.assert_array_equal(drives.armature, np.square(d["gear_ratio"]) * np.asarray(d["rotor_inertia"]))
    np.testing.assert_array_equal(drives.joint_damping, np.asarray(d["viscous"]))  # [damping] is zero
    p = drives.c_params()
    np.testing.assert_array_equal(p[_c7.P_DAMPING : _c7.P_DAMPING + 7], drives.joint_damping)
    np.testing.assert_array_equal(p[_c7.P_ARMATURE : _c7.P_ARMATURE + 7], drives.armature)
    np.testing.assert_array_equal(p[_c7.P_COULOMB : _c7.P_COULOMB + 7], d["coulomb"])
    assert p[_c7.P_VEPS] == d["coulomb_velocity"] and p.shape == (_c7.NPARAMS,)


def test_the_joint_torque_limit_is_the_smaller_of_the_two(drives):
    raw = _raw()
    expected = np.minimum(raw["limits"]["tau_max"], np.multiply(raw["drives"]["gear_ratio"], raw["drives"]["motor_tau_max"]))
    np.testing.assert_array_equal(drives.tau_max, expected)
    assert (drives.tau_max[:6] < np.asarray(raw["limits"]["tau_max"])[:6]).all()  # the motor limits 1-6
    assert drives.tau_max[6] == raw["limits"]["tau_max"][6]
    # a larger motor leaves the joint limit; replace() keeps the minimum
    strong = drives.replace(motor_tau_max=np.full(7, 10.0))
    np.testing.assert_array_equal(strong.tau_max, np.minimum(drives.tau_max, 10.0 * drives.gear_ratio))
    np.testing.assert_array_equal(drives.replace(motor_tau_max=np.full(7, 1e-3)).tau_max, 1e-3 * drives.gear_ratio)


def test_the_controller_saturates_at_the_drives_limit(drives):
    ctrl = ComputedTorqueController(drives)
    q = drives.q_mid + 0.3
    ctrl.set_goal(q + 5.0)  # 5 rad off: kp e alone is 2000 N m per kg m^2 (every armature >= 0.1)
    u = ctrl.run_controller(q, np.zeros(7))
    assert ctrl.saturated
    np.testing.assert_array_equal(np.abs(u)[:6], drives.tau_max[:6])
    assert np.abs(u).max() <= drives.tau_max.max() < 120.0


def test_a_drives_table_must_give_its_ratios_and_rotors(tmp_path):
    raw = _raw()
    del raw["drives"]["rotor_inertia"]
    path = tmp_path / "m.toml"
    path.write_text(to_toml(raw))
    with pytest.raises(ModelError, match=r"missing key 'drives\.rotor_inertia'"):
        Model.load(path)
    raw = _raw()
    raw["drives"] = {"gear_ratio": [100.0] * 7, "rotor_inertia": [1e-5] * 7}  # the rest is optional
    path.write_text(to_toml(raw))
    m = Model.load(path)
    assert m.coulomb_velocity == 0.01 and not m.gear_coulomb.any() and np.isinf(m.motor_tau_max).all()


@pytest.mark.parametrize(
    "key, index, value, match",
    [
        ("gear_ratio", 3, 0.0, r"drives\.gear_ratio\[4\] = 0: expected a value > 0$"),
        ("gear_ratio", 0, -100.0, r"drives\.gear_ratio\[1\] = -100: expected a value > 0$"),
        ("rotor_inertia", 2, float("nan"), r"drives\.rotor_inertia\[3\] = nan: expected a finite number"),
        ("rotor_inertia", 6, float("inf"), r"drives\.rotor_inertia\[7\] = inf: expected a finite number"),
        ("rotor_inertia", 1, -1e-5, r"drives\.rotor_inertia\[2\] = -1e-05 kg m\^2: expected a value >= 0"),
        ("motor_tau_max", 5, 0.0, r"drives\.motor_tau_max\[6\] = 0 N m: expected a value > 0"),
        ("coulomb", 0, -1.0, r"drives\.coulomb\[1\] = -1 N m: expected a value >= 0"),
        ("viscous", 4, float("nan"), r"drives\.viscous\[5\] = nan: expected a finite number"),
        ("coulomb_velocity", None, 0.0, r"drives\.coulomb_velocity = 0 rad/s: expected a value > 0"),
        ("coulomb_velocity", None, True, r"drives\.coulomb_velocity = True: expected a number, not a boolean"),
    ],
)
def test_a_bad_drive_value_is_a_model_file_error_naming_it(tmp_path, key, index, value, match):
    raw = _raw()
    if index is None:
        raw["drives"][key] = value
    else:
        raw["drives"][key][index] = value
    path = tmp_path / "bad.toml"
    path.write_text(to_toml(raw))
    with pytest.raises(ModelError, match=match) as info:
        Model.load(path)
    assert str(path) in str(info.value)


def test_an_unknown_drives_key_names_the_nearest(tmp_path):
    raw = _raw()
    raw["drives"]["gear_ratios"] = raw["drives"].pop("gear_ratio")
    path = tmp_path / "bad.toml"
    path.write_text(to_toml(raw))
    with pytest.raises(ModelError, match=r"unknown key 'drives\.gear_ratios' \(did you mean 'gear_ratio'\?\)"):
        Model.load(path)


def test_replace_checks_the_drives_too(drives):
    with pytest.raises(ModelError, match=r"gear_ratio\[2\] \(joint 3\) = 0: expected a value > 0$"):
        drives.replace(gear_ratio=[1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0])


# --- the dynamics ---------------------------------------------------------------------------------
def test_the_mass_matrix_gains_the_armature_on_its_diagonal(model, drives):
    for q, _, _ in _states(drives, 20, seed=4):
        M = dyn.mass_matrix(drives, q)
        np.testing.assert_allclose(M - dyn.mass_matrix(model, q), np.diag(drives.armature), rtol=0, atol=1e-12)
        np.testing.assert_allclose(M, dyn.mass_matrix_ref(drives, q), rtol=0, atol=1e-10)


def test_c_and_g_do_not_change(model, drives):
    for q, qd, _ in _states(drives, 10, seed=5):
        np.testing.assert_array_equal(dyn.compute_coriolis_matrix(drives, q, qd), dyn.compute_coriolis_matrix(model, q, qd))
        np.testing.assert_array_equal(dyn.compute_gravity(drives, q), dyn.compute_gravity(model, q))


def test_rnea_adds_the_rotor_and_the_gear_friction(model, drives):
    """The C core's RNEA against the numpy reference, and its difference from the paper's model
    against the law of docs/model.md#drives."""
    for q, qd, qdd in _states(drives, 20, seed=6):
        tau = dyn.rnea(drives, q, qd, qdd)
        np.testing.assert_allclose(tau, dyn.rnea_ref(drives, q, qd, qdd), rtol=0, atol=1e-9)
        law = drives.armature * qdd + drives.gear_viscous * qd + drives.gear_coulomb * np.tanh(qd / drives.coulomb_velocity)
        np.testing.assert_allclose(tau - dyn.rnea(model, q, qd, qdd), law, rtol=0, atol=1e-10)


def test_the_coulomb_law_is_smooth_and_saturates(drives):
    q, v = drives.q_mid + 0.3, drives.coulomb_velocity
    static = dyn.rnea(drives, q, np.zeros(7), np.zeros(7))
    for speed, fraction in [(v, np.tanh(1.0)), (10 * v, np.tanh(10.0)), (-0.5 * v, -np.tanh(0.5))]:
        qd = np.zeros(7)
        qd[6] = speed
        extra = dyn.rnea(drives, q, qd, np.zeros(7)) - static
        c = dyn.compute_coriolis_matrix(drives, q, qd) @ qd
        expected = drives.gear_coulomb[6] * fraction + drives.gear_viscous[6] * speed
        assert extra[6] - c[6] == pytest.approx(expected, rel=1e-9)


def test_forward_dynamics_inverts_rnea_with_drives(drives):
    for q, qd, qdd in _states(drives, 20, seed=7):
        tau = dyn.rnea(drives, q, qd, qdd)
        np.testing.assert_allclose(dyn.forward_dynamics(drives, q, qd, tau), qdd, rtol=0, atol=1e-8)


def test_the_kinetic_energy_counts_the_rotors(model, drives):
    q, qd = drives.q_mid + 0.2, np.linspace(-1.0, 1.0, 7)
    extra = dyn.kinetic_energy(drives, q, qd) - dyn.kinetic_energy(model, q, qd)
    assert extra == pytest.approx(0.5 * float(drives.armature @ qd**2), rel=1e-12)


def test_rk4_step_with_drives_is_the_reference_dynamics_rk4(drives):
    """One 1 ms RK4 step of the C core against the same RK4 step of the numpy reference dynamics,
    in the Coulomb law's steep region (joints 4 and 5 below v_eps)."""
    q, qd = drives.q_mid + 0.25, np.array([0.3, -0.2, 0.1, 0.005, -0.004, 0.2, -0.3])
    tau = dyn.compute_gravity(drives, q) + 0.5
    qn, qdn = dyn.rk4_step(drives, q, qd, tau, 1e-3)

    def f(x):
        a, b = x[:7], x[7:]
        return np.concatenate([b, np.linalg.solve(dyn.mass_matrix_ref(drives, a), tau - dyn.rnea_ref(drives, a, b, np.zeros(7)))])

    x, h = np.concatenate([q, qd]), 1e-3
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(np.concatenate([qn, qdn]), x, rtol=0, atol=1e-12)
    assert np.abs(qdn - dyn.rk4_step(drives.without_drives(), q, qd, tau, 1e-3)[1]).max() > 1e-4  # the drives act


def test_without_drives_is_the_paper_model(drives, model):
    nominal = drives.without_drives()
    assert not nominal.has_drives
    np.testing.assert_array_equal(nominal.c_params()[: _c7.P_ARMATURE], model.c_params()[: _c7.P_ARMATURE])
    np.testing.assert_array_equal(nominal.tau_max, drives.tau_max)  # the limit is the plant's


def test_the_c_derivatives_differentiate_the_drives(lib, drives):
    """c7deriv.c (the FMU's partial derivatives) against central differences of the C core's
    forward dynamics, with the armature and the Coulomb law (joint speeds near v_eps, where its
    slope tau_c / v_eps is steepest)."""
    p = np.ascontiguousarray(drives.c_params())
    rng = np.random.default_rng(21)
    for q in random_q(drives, 5, seed=22):
        qd = rng.uniform(-3.0, 3.0, 7) * drives.coulomb_velocity
        tau = rng.uniform(-20.0, 20.0, 7)
        qdd, dq, dqd, _ = lib.fdd(p, q, qd, tau)
        np.testing.assert_allclose(qdd, dyn.forward_dynamics(drives, q, qd, tau), rtol=0, atol=1e-12)
        for j in range(7):
            for x, d, h in ((q, dq, 1e-6), (qd, dqd, 1e-7)):
                hi, lo = x.copy(), x.copy()
                hi[j] += h
                lo[j] -= h
                args = (hi, qd) if x is q else (q, hi)
                args_lo = (lo, qd) if x is q else (q, lo)
                fd = (dyn.forward_dynamics(drives, *args, tau) - dyn.forward_dynamics(drives, *args_lo, tau)) / (2 * h)
                np.testing.assert_allclose(d[:, j], fd, rtol=1e-5, atol=1e-5)
        assert np.abs(dqd).max() > 10.0  # the Coulomb slope is in it
