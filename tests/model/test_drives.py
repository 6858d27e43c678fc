"""The model file's optional [drives] table (issue 29 item 2, docs/model.md#drives): absent, the
paper's model; present, the armature on M's diagonal, the gear friction in the bias and the joint
torque limit min(tau_max, ratio x motor limit), the C core against the numpy reference."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from cobot7_env.model import DATA_FILE, Model, ModelError, loading, tomllib
from cobot7_env.model import dynamics as dyn
from cobot7_env.model._core import _c7
from cobot7_env.model.modelfile import DRIVES_FILE
from cobot7_env.model.spec import SPEC, Spec
from cobot7_env.motion.control import ComputedTorqueController

from ..conftest import random_q
from .test_derivatives import lib  # noqa: F401  (the fixture: c7deriv.c and c7dyn.c compiled)
from .test_params import to_toml


@pytest.fixture(scope="module")
def drives() -> Model:
    return Model.load(DRIVES_FILE)


def _raw(path=DRIVES_FILE) -> dict:
    """The file with its base merged in (a whole model file: it can be written elsewhere)."""
    return loading.read(path)


def _states(model: Model, n: int, seed: int):
    rng = np.random.default_rng(seed)
    for q in random_q(model, n, seed=seed):
        yield q, rng.uniform(-2.0, 2.0, 7), rng.uniform(-5.0, 5.0, 7)


# --- the file -------------------------------------------------------------------------------------
def test_the_example_is_the_default_model_plus_a_drives_table(model, drives):
    """The example holds only its name, its base and its [drives] (numbers live once): every other
    number of the two models is the same, bit for bit, and the file's [drives] is its own."""
    with open(DRIVES_FILE, "rb") as fh:
        own = tomllib.load(fh)
    assert set(own) == {"name", "base", "drives"} and own["base"] == DATA_FILE.name
    assert "drives" not in _raw(DATA_FILE)
    drive_fields = {"gear_ratio", "rotor_inertia", "motor_tau_max", "gear_viscous", "gear_coulomb", "coulomb_velocity"}
    for field in dataclasses.fields(Model):
        if field.name in drive_fields | {"tau_max"}:  # tau_max: the motor limits it (below)
            continue
        a, b = getattr(drives, field.name), getattr(model, field.name)
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes() if isinstance(a, np.ndarray) else a == b, field.name
    np.testing.assert_array_equal(drives.c_params()[: _c7.P_DAMPING], model.c_params()[: _c7.P_DAMPING])
    spec = Spec.load(DRIVES_FILE)  # the gains and the cases come from the base too
    assert (spec.kp, spec.kd, spec.dt, spec.clik_K) == (SPEC.kp, SPEC.kd, SPEC.dt, SPEC.clik_K)
    for name, case in SPEC.cases.items():
        assert spec.cases[name].A.tobytes() == case.A.tobytes() and spec.cases[name].duration_s == case.duration_s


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
    # a larger motor leaves the joint's own limit (the file's, not the motor-limited one); replace()
    # takes the minimum again
    strong = drives.replace(motor_tau_max=np.full(7, 10.0))
    np.testing.assert_array_equal(strong.tau_max, np.minimum(raw["limits"]["tau_max"], 10.0 * drives.gear_ratio))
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


# --- derived numbers (issue 29's review: every one finite, also with check_ranges=False) -----------
def _write(tmp_path, raw: dict):
    path = tmp_path / "derived.toml"
    path.write_text(to_toml(raw))
    return path


@pytest.mark.parametrize(
    "changes, match",
    [
        # 1e200^2 overflows whatever the rotor: 1e400 x 1e-4 = inf, 1e400 x 0 = nan
        ({"gear_ratio": {1: 1e200}}, (r"drives\.gear_ratio\[2\], drives\.rotor_inertia\[2\]: the armature "
                                      r"gear_ratio\^2 x rotor_inertia = inf kg m\^2: expected a finite number")),
        ({"gear_ratio": {1: 1e200}, "rotor_inertia": {1: 0.0}}, r"drives\.rotor_inertia\[2\]: the armature .* = nan"),
        # ratio^2 and the armature finite (1e300 x 1e-5), the motor's joint limit 1e150 x 1e200 not
        ({"gear_ratio": {6: 1e150}, "motor_tau_max": {6: 1e200}},
         r"drives\.gear_ratio\[7\], drives\.motor_tau_max\[7\]: the joint limit gear_ratio x motor_tau_max = inf N m"),
        ({"viscous": {3: 1e308}, "b": {3: 1e308}}, r"damping\.b\[4\], drives\.viscous\[4\]: the damping sum .* = inf"),
        ({"coulomb": {0: 1e300}, "coulomb_velocity": 1e-10},
         r"drives\.coulomb\[1\], drives\.coulomb_velocity: the Coulomb slope coulomb / coulomb_velocity = inf"),
    ],
    ids=["ratio", "ratio-no-rotor", "motor-limit", "damping", "coulomb-slope"],
)
def test_a_derived_number_that_overflows_is_refused_without_the_ranges(tmp_path, changes, match):
    """Each entry is finite and within its required range, and check_ranges=False lifts the
    plausible ones: the derived number is what overflows, and the error names its entries."""
    raw = _raw()
    for key, value in changes.items():
        table = raw["damping"] if key == "b" else raw["drives"]
        if isinstance(value, dict):
            for i, x in value.items():
                table[key][i] = x
        else:
            table[key] = value
    path = _write(tmp_path, raw)
    with pytest.raises(ModelError, match=match) as info:
        Model.load(path, check_ranges=False)
    assert str(info.value).startswith(f"{path}: ")


def test_a_normal_coulomb_velocity_whose_slope_overflows_is_refused_within_the_ranges(tmp_path, drives):
    """v_eps = 1e-306 is a normal double inside every range, but coulomb 1000 / 1e-306 overflows: the
    ME Jacobian's entry tau_c / v_eps would be inf."""
    raw = _raw()
    raw["drives"]["coulomb"][0] = 1000.0  # the plausible range's top
    raw["drives"]["coulomb_velocity"] = 1e-306
    with pytest.raises(ModelError, match=r"drives\.coulomb\[1\], drives\.coulomb_velocity: the Coulomb slope"):
        Model.load(_write(tmp_path, raw))
    # without Coulomb friction the slope is 0: v_eps = 1e-306 is fine
    assert drives.replace(gear_coulomb=np.zeros(7), coulomb_velocity=1e-306).coulomb_velocity == 1e-306
    with pytest.raises(ModelError, match=r"gear_coulomb\[0\], coulomb_velocity \(joint 1\): the Coulomb slope"):
        drives.replace(coulomb_velocity=1e-306, gear_coulomb=np.full(7, 1000.0))


@pytest.mark.parametrize("check_ranges", [True, False])
def test_a_subnormal_coulomb_velocity_is_refused(tmp_path, check_ranges):
    raw = _raw()
    raw["drives"]["coulomb"] = [0.0] * 7  # no slope to overflow: the rule is v_eps's own
    raw["drives"]["coulomb_velocity"] = 5e-324
    with pytest.raises(ModelError, match=r"drives\.coulomb_velocity = 4\.94065645841e-324 rad/s: expected a value "
                       r"> 0 rad/s \(a subnormal number"):
        Model.load(_write(tmp_path, raw), check_ranges=check_ranges)


# --- the joint's own torque limit and the effective one ---------------------------------------------
def test_replace_raises_the_limit_back_to_the_files(drives):
    """The motor-limited model keeps the file's limits.tau_max (joint_tau_max): an unlimited motor,
    or a higher gear ratio, gives it back bit for bit, and the way down again is the same model's."""
    file_limit = np.asarray(_raw()["limits"]["tau_max"], dtype=np.float64)
    assert (drives.tau_max < file_limit).any()
    assert drives.joint_tau_max.tobytes() == file_limit.tobytes()
    free = drives.replace(motor_tau_max=np.full(7, np.inf))
    assert free.tau_max.tobytes() == file_limit.tobytes()
    back = free.replace(motor_tau_max=drives.motor_tau_max)
    assert back.tau_max.tobytes() == drives.tau_max.tobytes()
    geared = drives.replace(gear_ratio=drives.gear_ratio * 10)  # 10 x the motor's joint torque
    assert geared.tau_max.tobytes() == file_limit.tobytes()
    assert geared.replace(gear_ratio=drives.gear_ratio).tau_max.tobytes() == drives.tau_max.tobytes()


def test_replace_tau_max_is_the_joints_own_limit_under_the_motor(drives):
    x = np.full(7, 50.0)
    limited = drives.replace(tau_max=x)
    np.testing.assert_array_equal(limited.tau_max, np.minimum(x, drives.gear_ratio * drives.motor_tau_max))
    np.testing.assert_array_equal(limited.joint_tau_max, x)
    assert limited.tau_max[6] == 10.0 and limited.tau_max[0] == 50.0  # joint 7's motor (0.1 x 100), joint 1's own
    with pytest.raises(Exception, match="joint_tau_max"):
        drives.replace(joint_tau_max=x)  # derived: not an argument


def test_the_motor_limit_survives_pickling_and_tells_models_apart(drives):
    from cobot7_env.export.crosscheck_models import _model_key

    copy = pickle.loads(pickle.dumps(drives))
    assert copy.tau_max.tobytes() == drives.tau_max.tobytes()
    assert copy.replace(motor_tau_max=np.full(7, np.inf)).tau_max.tobytes() == drives.joint_tau_max.tobytes()
    stronger = drives.replace(motor_tau_max=drives.motor_tau_max * 2)
    assert _model_key(stronger) != _model_key(drives) and _model_key(copy) == _model_key(drives)
    # the same effective limits from another motor are still another model
    same = drives.replace(motor_tau_max=np.full(7, 1e6))
    twin = same.replace(motor_tau_max=np.full(7, 1e7))
    assert same.tau_max.tobytes() == twin.tau_max.tobytes() and _model_key(same) != _model_key(twin)


def test_a_model_without_drives_is_as_before(model):
    """No [drives]: tau_max is the file's, the very array joint_tau_max holds, and replace() of
    anything keeps every array bit for bit."""
    raw = _raw(DATA_FILE)
    assert model.tau_max.tobytes() == np.asarray(raw["limits"]["tau_max"], dtype=np.float64).tobytes()
    assert model.joint_tau_max is model.tau_max
    copy = model.replace(payload_mass=model.payload_mass)
    for field in dataclasses.fields(Model):
        a = getattr(model, field.name)
        if isinstance(a, np.ndarray):
            assert a.tobytes() == getattr(copy, field.name).tobytes(), field.name
    assert copy.c_params().tobytes() == model.c_params().tobytes()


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


def test_a_model_pickled_before_joint_tau_max_was_kept_restores_it_as_its_tau_max(monkeypatch):
    """An env's pickle holds its Model: one written before joint_tau_max existed lacks the field,
    and replace() read it (AttributeError). Such a pickle is made here by leaving the field out."""
    model = Model.load(DRIVES_FILE)
    fields = {k: v for k, v in model.__dict__.items() if k != "joint_tau_max"}
    monkeypatch.setattr(Model, "__getstate__", lambda self: dict(fields), raising=False)
    data = pickle.dumps(model)
    monkeypatch.undo()
    old = pickle.loads(data)
    assert np.array_equal(old.joint_tau_max, model.tau_max)  # the joints' own limits are not in it
    changed = old.replace(payload_mass=1.0)
    assert np.array_equal(changed.tau_max, model.tau_max) and changed.payload_mass == 1.0
    assert np.array_equal(pickle.loads(pickle.dumps(model)).joint_tau_max, model.joint_tau_max)  # a new pickle
