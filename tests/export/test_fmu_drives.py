"""The dynamics FMU's drive-train parameters (export/fmu_drive_rows.py, docs/model.md#drives): the
model file's [drives] as parameters of FMI 2.0 and 3.0, clean validators, a free fall that is
the ideal plant's, and the setter refusing a bad drive value as it refuses any bad parameter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402

from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.model.modelfile import DRIVES_FILE  # noqa: E402
from cobot7_env.plants.base import make_plant  # noqa: E402
from cobot7_env.plants.ideal import IdealPlant  # noqa: E402

from .test_fmu import Instance  # noqa: E402

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])
QD0 = np.array([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.4])
Q = [f"q[{i}]" for i in range(1, 8)]
GROUPS = {"gear_ratio": "gear_ratio", "rotor_inertia": "rotor_inertia", "gear_viscous": "gear_viscous",
          "gear_coulomb": "gear_coulomb"}


@pytest.fixture(scope="module")
def drives() -> Model:
    return Model.load(DRIVES_FILE)


@pytest.fixture(scope="module")
def builds(tmp_path_factory, c_compiler, drives) -> dict[int, tuple[Path, Path]]:
    out = {}
    for version in (2, 3):
        tmp = tmp_path_factory.mktemp(f"drives{version}")
        path = fmu_tools.build_fmu(tmp / "Cobot7Dynamics.fmu", model=drives, fmi_version=version)
        out[version] = (path, Path(extract(str(path), unzipdir=str(tmp / "unzipped"))))
    return out


def _fall(plant, steps: int) -> np.ndarray:
    plant.reset(Q0, QD0)
    out = []
    for _ in range(steps):
        plant.step(np.zeros(7))
        out.append(np.concatenate(plant.state()))
    plant.close()
    return np.array(out)


@pytest.mark.parametrize("version", [2, 3])
def test_validators_find_no_problem(builds, version):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(builds[version][0])) == []


def test_the_parameters_are_the_model_files_and_come_last(builds, drives):
    md = read_model_description(str(builds[2][0]))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    for group in GROUPS:
        np.testing.assert_array_equal([start[f"{group}[{i}]"] for i in range(1, 8)], getattr(drives, group))
    assert start["coulomb_velocity"] == drives.coulomb_velocity
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    # every value reference of the FMU before the drives is as it was (step_size 70, the stops')
    assert vrs["step_size"] == 70 and vrs["stop_indicator[14]"] == 99 and vrs["gear_ratio[1]"] == 100
    assert max(vrs.values()) == vrs["coulomb_velocity"]
    md3 = read_model_description(str(builds[3][0]))
    dims = {v.name: [int(d.start) for d in v.dimensions] for v in md3.modelVariables}
    assert all(dims[g] == [7] for g in GROUPS) and dims["coulomb_velocity"] == []


def test_the_default_fmu_starts_without_drives():
    rows = {v.name: v for v in fmu_tools.variables()}
    assert [rows[f"gear_ratio[{i}]"].start for i in range(1, 8)] == [1.0] * 7
    assert all(rows[f"{g}[{i}]"].start == 0.0 for g in ("rotor_inertia", "gear_viscous", "gear_coulomb")
               for i in range(1, 8))


def test_a_free_fall_on_the_cs_fmu_is_the_ideal_plants(builds, drives):
    """Zero torque under gravity, 0.5 s from (Q0, QD0): the FMU's Co-Simulation step (RK4 between
    the exact viscous flows) and the ideal plant's tick are one scheme of one model: the same bits."""
    ideal = _fall(IdealPlant(drives), 500)
    fmu = _fall(make_plant("fmu", drives, fmu_path=builds[2][0]), 500)
    np.testing.assert_array_equal(fmu, ideal)
    assert np.abs(ideal[-1, :7] - Q0).max() > 0.3  # it did fall
    without = _fall(IdealPlant(drives.without_drives()), 500)
    assert np.abs(without - ideal).max() > 0.1  # and the drives change the fall


def test_the_fmi3_cs_fall_is_the_fmi2_one(builds, drives):
    path, unzipped = builds[3]
    md = read_model_description(str(path))
    f3 = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=md.coSimulation.modelIdentifier,
                   instanceName="drives3")
    f3.instantiate()
    try:
        vr = {v.name: v.valueReference for v in md.modelVariables}
        f3.setFloat64([vr["q0"]], list(Q0))
        f3.setFloat64([vr["qd0"]], list(QD0))
        f3.enterInitializationMode(startTime=0.0)
        f3.exitInitializationMode()
        for k in range(200):
            f3.doStep(k * 1e-3, 1e-3)
        q3 = np.array(f3.getFloat64([vr["q"]], 7))
    finally:
        f3.terminate()
        f3.freeInstance()
    np.testing.assert_array_equal(q3, _fall(make_plant("fmu", drives, fmu_path=builds[2][0]), 200)[-1, :7])


def test_a_free_fall_under_cvode_is_the_ideal_plants(builds, drives):
    """Model Exchange under CVode (tolerance 1e-10) against the ideal plant at a 0.1 ms tick
    (measured 2.4e-9 rad after 0.3 s)."""
    start = {**{f"q0[{i + 1}]": Q0[i] for i in range(7)}, **{f"qd0[{i + 1}]": QD0[i] for i in range(7)}}
    res = simulate_fmu(str(builds[2][0]), fmi_type="ModelExchange", solver="CVode", stop_time=0.3,
                       relative_tolerance=1e-10, output_interval=1e-2, output=Q, start_values=start)
    fine = IdealPlant(drives, dt=1e-4)
    q = _fall(fine, 3000)[-1, :7]
    np.testing.assert_allclose([res[n][-1] for n in Q], q, rtol=0, atol=1e-7)


def test_set_damping_on_the_fmu_plant_does_not_count_the_gears_twice(builds, drives):
    """set_damping's b is the joints' whole viscous friction (the envs pass joint_damping + the
    mismatch's): the plant leaves the gears' share of the FMU to it."""
    plant = make_plant("fmu", drives, fmu_path=builds[2][0])
    plant.set_damping(drives.joint_damping)
    np.testing.assert_array_equal(_fall(plant, 100), _fall(IdealPlant(drives), 100))


@pytest.mark.parametrize("name, value, rule", [
    ("gear_ratio[4]", 0.0, "gear_ratio[4] = 0 must be > 0."),
    ("gear_ratio[1]", -100.0, "gear_ratio[1] = -100 must be > 0."),
    ("rotor_inertia[3]", float("nan"), "rotor_inertia[3] = nan is not finite"),
    ("rotor_inertia[7]", float("inf"), "rotor_inertia[7] = inf is not finite"),
    ("rotor_inertia[2]", -1e-5, "rotor_inertia[2] = -1e-05 kg.m2 must be >= 0."),
    ("gear_coulomb[5]", -1.0, "gear_coulomb[5] = -1 N.m must be >= 0."),
    ("gear_viscous[6]", -0.5, "gear_viscous[6] = -0.5 N.m.s/rad must be >= 0."),
    ("coulomb_velocity", 0.0, "coulomb_velocity = 0 rad/s must be > 0."),
], ids=lambda x: str(x))
def test_the_fmi2_setter_refuses_a_bad_drive_value(builds, name, value, rule):
    path, unzipped = builds[2]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = Instance(unzipped, md)
    try:
        with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
            inst.fmu.setReal([vr[name]], [value])
        assert [m for m in inst.messages if rule in m] == [m for m in inst.messages if "fmi2SetReal" in m]
        assert any(rule in m for m in inst.messages), inst.messages
        # after a reset the instance is usable, the parameter as it was
        inst.fmu.reset()
        inst.init(vr)
        assert inst.fmu.getReal([vr[name]])[0] == float(md.modelVariables[vr[name]].start)
    finally:
        inst.close()


@pytest.mark.parametrize("name, index, value, rule", [
    ("gear_ratio", 3, 0.0, "gear_ratio[4] = 0 must be > 0."),
    ("rotor_inertia", 2, float("nan"), "rotor_inertia[3] = nan is not finite"),
], ids=lambda x: str(x))
def test_the_fmi3_setter_refuses_a_bad_drive_value(builds, drives, name, index, value, rule):
    path, unzipped = builds[3]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages: list[str] = []
    f3 = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=md.coSimulation.modelIdentifier,
                   instanceName="bad3")
    f3.instantiate(logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
    try:
        values = list(getattr(drives, name))
        values[index] = value
        with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
            f3.setFloat64([vr[name]], values)
        assert any(rule in m for m in messages), messages
    finally:
        f3.freeInstance()


# --- the drives' edge cases (issue 29's review): every derived number finite --------------------
def _setter_refuses(builds, version: int, kind: str, name: str, index: int, value: float) -> list[str]:
    """Set parameter ``name``'s element ``index`` to ``value`` on a fresh instance of ``kind``
    (cs or me): the setter must fail with an error status; returns the log."""
    from fmpy.fmi3 import FMU3Model

    path, unzipped = builds[version]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if version == 2:
        inst = Instance(unzipped, md, kind=kind)
        try:
            full = name if name == "coulomb_velocity" else f"{name}[{index + 1}]"
            with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
                inst.fmu.setReal([vr[full]], [value])
        finally:
            inst.close()
        return inst.messages
    messages: list[str] = []
    cls, interface = (FMU3Slave, md.coSimulation) if kind == "cs" else (FMU3Model, md.modelExchange)
    f3 = cls(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=interface.modelIdentifier,
             instanceName="edge3")
    f3.instantiate(logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
    try:
        values = _starts(md, name)
        values[index] = value
        with pytest.raises(FMICallException, match=r"status 3 \(error\)"):
            f3.setFloat64([vr[name]], values)
    finally:
        f3.freeInstance()
    return messages


def _starts(md, name: str) -> list[float]:
    v = next(v for v in md.modelVariables if v.name == name)
    return [float(x) for x in str(v.start).split()]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("kind", ["cs", "me"])
@pytest.mark.parametrize("name, index, value, rule", [
    # 1e200^2 = inf: the armature would be inf (or nan with no rotor) whatever rotor_inertia is
    ("gear_ratio", 1, 1e200, "gear_ratio[2] = 1e+200 must be <= 1.3407807929942596e+154 (its square"),
    ("gear_ratio", 2, 1e-310, "gear_ratio[3] = 1e-310 must be a normal positive number, >= 2.2250738585072014e-308"),
    ("coulomb_velocity", 0, 1e-310, ("coulomb_velocity = 1e-310 rad/s must be a normal positive number, "
                                     ">= 2.2250738585072014e-308 rad/s (a subnormal one: gear_coulomb / ")),
], ids=["ratio-square", "ratio-subnormal", "veps-subnormal"])
def test_the_setter_refuses_an_overflowing_drive_value(builds, version, kind, name, index, value, rule):
    messages = _setter_refuses(builds, version, kind, name, index, value)
    assert any(rule in m for m in messages), messages


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
@pytest.mark.parametrize("values, rule", [
    # each value within its own rule, their product or sum not
    ({"gear_ratio": (0, 1e150), "rotor_inertia": (0, 1e10)},
     ("invalid parameters: the armature gear_ratio[1]^2 x rotor_inertia[1] = 1e+150^2 x 1e+10 kg.m2 = inf "
      "is not finite")),
    ({"damping": (3, 1e308), "gear_viscous": (3, 1e308)},
     ("invalid parameters: the damping sum damping[4] + gear_viscous[4] = 1e+308 + 1e+308 N.m.s/rad = inf "
      "is not finite")),
    ({"gear_coulomb": (4, 1e300), "coulomb_velocity": (None, 1e-10)},
     ("invalid parameters: the Coulomb slope gear_coulomb[5] / coulomb_velocity = 1e+300 N.m / 1e-10 rad/s = inf "
      "is not finite (gear_coulomb / coulomb_velocity enters the partial derivatives: it must be finite")),
], ids=["armature", "damping", "coulomb-slope"])
def test_initialisation_refuses_a_derived_drive_number_that_overflows(builds, drives, tmp_path, version, fmi_type,
                                                                      values, rule):
    from .test_fmu_stops import _exit_initialisation_refused

    start: dict = {}
    for name, (index, value) in values.items():
        if index is None:
            start[name] = value
        elif version == 2:
            start[f"{name}[{index + 1}]"] = value
        else:
            array = list(map(float, getattr(drives, "damping" if name == "damping" else name)))
            array[index] = value
            start[name] = array
    messages = _exit_initialisation_refused(str(builds[version][0]), version, fmi_type, start, tmp_path)
    assert [m for m in messages if rule in m], messages


def test_the_drive_rules_across_parameters_hold_at_the_end_not_per_call(builds):
    """The parameters are set one at a time: a combination that overflows on the way (v_eps lowered
    before the Coulomb friction) is fine if the end values are."""
    path, unzipped = builds[2]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = Instance(unzipped, md, kind="me")
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        for name, value in (("gear_coulomb[2]", 1e300), ("coulomb_velocity", 1e-10), ("gear_coulomb[2]", 0.0)):
            inst.fmu.setReal([vr[name]], [value])  # the second call makes the slope inf, the third finite
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        assert inst.fmu.getReal([vr["coulomb_velocity"]]) == [1e-10]
        assert not [m for m in inst.messages if "not finite" in m], inst.messages
    finally:
        inst.close()
