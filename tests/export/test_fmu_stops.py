"""The dynamics FMU's joint-limit stops (issue 29 item 1; fmu/Cobot7Dynamics/stops.c): with the
parameter ``limit_stops = 1`` a joint driven into its stop by a constant torque is stopped there,
held while pushed outward and released when the torque reverses, as a state event in Model
Exchange (FMPy's CVode, FMI 2.0 and 3.0) and inside doStep in Co-Simulation; both agree with each
other and, where its time-stepping stop is exact, with the ideal plant's ``enforce`` stops.

The scenario: the Case 2 start at rest, gravity off, joint 1's upper limit 0.05 rad above its
start, tau_1 = +5 N m until T_REVERSE, then -5 N m (an input step: an event of the importer).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402

from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.motion.cases import SPEC_START_Q_DEG  # noqa: E402

from .test_fmu import Instance  # noqa: E402

Q0 = np.radians(SPEC_START_Q_DEG["line"])
Q_MAX1 = float(Q0[0]) + 0.05
TAU, T_REVERSE, T_END = 5.0, 0.3, 0.4
Q = [f"q[{i}]" for i in range(1, 8)]
START = {"limit_stops": 1.0, "q_max[1]": Q_MAX1, "gravity[3]": 0.0}
OUTPUTS = Q + ["qd[1]", "der(qd[1])"]


@pytest.fixture(scope="module")
def builds(tmp_path_factory, c_compiler) -> dict[int, str]:
    tmp = tmp_path_factory.mktemp("stops")
    return {v: str(fmu_tools.build_fmu(tmp / f"fmi{v}" / "Cobot7Dynamics.fmu", fmi_version=v)) for v in (2, 3)}


def _torque(version: int) -> np.ndarray:
    """tau_1 = TAU, reversed at T_REVERSE (the repeated time: a step, an input event)."""
    times, values = [0.0, T_REVERSE, T_REVERSE, T_END], [TAU, TAU, -TAU, -TAU]
    if version == 2:
        return np.array(list(zip(times, values)), dtype=[("time", np.float64), ("tau[1]", np.float64)])
    signal = np.zeros(4, dtype=[("time", np.float64), ("tau", np.float64, (7,))])
    signal["time"], signal["tau"][:, 0] = times, values
    return signal


def _simulate(path: str, version: int, fmi_type: str) -> dict[str, np.ndarray]:
    """FMPy's run of the scenario, as scalars by FMI 2.0 name ("q[1]", ...)."""
    extra = dict(solver="CVode", relative_tolerance=1e-10) if fmi_type == "ModelExchange" else {}
    if version == 2:
        start, outputs = START, OUTPUTS
    else:  # FMI 3.0: arrays
        q_max = np.array(Model.default().q_max, dtype=np.float64)
        q_max[0] = Q_MAX1
        start, outputs = {"limit_stops": 1.0, "q_max": list(q_max), "gravity": [0.0] * 3}, ["q", "qd", "der(qd)"]
    r = simulate_fmu(path, fmi_type=fmi_type, start_values=start, input=_torque(version), output=outputs,
                     stop_time=T_END, output_interval=1e-3, **extra)
    if version == 2:
        return {name: r[name] for name in r.dtype.names}
    out = {"time": r["time"], "qd[1]": r["qd"][:, 0], "der(qd[1])": r["der(qd)"][:, 0]}
    return out | {f"q[{i + 1}]": r["q"][:, i] for i in range(7)}


@pytest.fixture(scope="module")
def runs(builds) -> dict[str, dict[str, np.ndarray]]:
    return {
        "me2": _simulate(builds[2], 2, "ModelExchange"),
        "me3": _simulate(builds[3], 3, "ModelExchange"),
        "cs2": _simulate(builds[2], 2, "CoSimulation"),
    }


def test_both_versions_declare_the_indicators_and_pass_the_validators(builds):
    from fmpy.validation import validate_fmu

    for version, path in builds.items():
        md = read_model_description(path)
        assert md.numberOfEventIndicators == 14, version
        assert validate_fmu(path) == [], version
    names = {v.name: v for v in read_model_description(builds[2]).modelVariables}
    assert names["limit_stops"].start == "0.0" and names["q_max[3]"].start == repr(float(Model.default().q_max[2]))


@pytest.mark.parametrize("run", ["me2", "me3"])
def test_model_exchange_holds_the_joint_on_its_stop_and_releases_it_at_the_reversal(runs, run):
    """CVode's root finding places the contact; the event puts the joint on the limit at rest and
    holds it (its acceleration zero) within 1e-9 rad; the input step at T_REVERSE releases it in
    that event's iteration: the last held sample and the first free one are both at T_REVERSE."""
    r = runs[run]
    t, q1, qdd1 = r["time"], r["q[1]"], r["der(qd[1])"]
    assert q1.max() <= Q_MAX1 + 1e-9
    held = (np.abs(q1 - Q_MAX1) <= 1e-9) & (qdd1 == 0.0)
    contact = t[held][0]
    assert 0.05 < contact < T_REVERSE  # it got there under the torque
    during = (t > contact) & (t < T_REVERSE)
    assert np.all(r["qd[1]"][during] == 0.0)
    first = int(np.flatnonzero(held)[0])
    release = first + int(np.flatnonzero(~held[first:])[0])  # the first free record after it
    assert np.all(held[first:release]) and abs(t[release - 1] - T_REVERSE) <= 1e-6
    assert abs(t[release] - T_REVERSE) <= 1e-6 and not held[release:].any()
    assert qdd1[release] < 0.0 and q1[-1] < Q_MAX1 - 0.01  # moving back inward


def test_co_simulation_agrees_with_model_exchange(runs):
    """The event located inside the RK4 step (bisection on the step length, 1e-12 s): every joint
    within 1e-6 rad of CVode's solution at every communication point; FMI 3.0's event mode gives
    FMI 2.0's Model Exchange result."""
    cs, me = runs["cs2"], runs["me2"]
    rows = [np.flatnonzero(np.abs(me["time"] - t) < 1e-9)[-1] for t in cs["time"]]  # after any event
    for name in Q:
        assert np.abs(cs[name] - me[name][rows]).max() <= 1e-6, name
    for name in Q:
        np.testing.assert_allclose(runs["me3"][name][-1], me[name][-1], atol=1e-8)


@pytest.fixture(scope="module")
def ideal() -> np.ndarray:
    """The ideal plant's q under the scenario's torque, one row per 1 ms tick (time 0 first)."""
    from cobot7_env.plants.ideal import IdealPlant

    model = Model.default()
    q_max = np.array(model.q_max, dtype=np.float64)
    q_max[0] = Q_MAX1
    plant = IdealPlant(model.replace(q_max=q_max, gravity=np.zeros(3)), limit_stops=True)
    plant.reset(Q0)
    qs = [Q0.copy()]
    for k in range(round(T_END / 1e-3)):
        plant.step(np.array([TAU if k < round(T_REVERSE / 1e-3) else -TAU] + [0.0] * 6))
        qs.append(plant.state()[0])
    return np.array(qs)


def test_co_simulation_agrees_with_the_ideal_plants_stops_where_they_are_exact(runs, ideal):
    """The ideal plant's stop acts at the end of each tick (plants/stops.py): before the contact
    the two are the same RK4, bit for bit; both hold joint 1 exactly on its limit, from the same
    tick, and both release it at the reversal. They differ after the contact elsewhere, by the
    time-stepping's O(dt): the ideal tick first moves every joint with the free acceleration and
    then undoes joint 1's velocity by the impulse, so the other joints drift by the coupling
    M^-1 e_1 within each held tick, and the contact itself lands on the tick's end, not inside it
    (1e-3 rad here after the release)."""
    cs = np.stack([runs["cs2"][n] for n in Q], axis=1)
    held_ideal, held_cs = ideal[:, 0] == Q_MAX1, cs[:, 0] == Q_MAX1
    first = int(np.flatnonzero(held_cs)[0])
    np.testing.assert_array_equal(cs[:first], ideal[:first])
    np.testing.assert_array_equal(held_ideal, held_cs)
    assert np.flatnonzero(held_cs)[-1] == round(T_REVERSE / 1e-3)
    assert 0.0 < np.abs(cs - ideal).max() < 5e-3


@pytest.mark.parametrize("run", ["me2", "me3"])
def test_model_exchange_agrees_with_the_ideal_plants_stops_where_they_are_exact(runs, ideal, run):
    """Model Exchange (CVode, relative tolerance 1e-10) on the 1 ms grid against the ideal plant:
    before the contact within 1e-8 rad (CVode against the ideal plant's RK4 at 1 ms: 1.0e-9 rad
    measured); joint 1 held on its limit from the same tick and released at the reversal in both;
    after the contact within the same O(dt) as Co-Simulation (3.3e-3 rad measured)."""
    r = runs[run]
    rows = [np.flatnonzero(np.abs(r["time"] - k * 1e-3) < 1e-9)[-1] for k in range(len(ideal))]  # after any event
    me = np.stack([r[n][rows] for n in Q], axis=1)
    held_me, held_ideal = np.abs(me[:, 0] - Q_MAX1) <= 1e-9, ideal[:, 0] == Q_MAX1
    first = int(np.flatnonzero(held_ideal)[0])
    assert np.abs(me[:first] - ideal[:first]).max() <= 1e-8
    np.testing.assert_array_equal(held_me, held_ideal)
    assert np.abs(me - ideal).max() < 5e-3


def _instance(path: str, tmp) -> tuple[Instance, dict[str, int]]:
    from fmpy import extract

    md = read_model_description(path)
    return Instance(Path(extract(path, unzipdir=str(tmp))), md), {v.name: v.valueReference for v in md.modelVariables}


def test_a_start_outside_the_limits_is_refused_naming_the_value(builds, tmp_path):
    inst, vr = _instance(builds[2], tmp_path)
    fmu = inst.fmu
    fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        fmu.setReal([vr["limit_stops"]], [0.5])
    assert any("limit_stops = 0.5 must be 0 (free joints) or 1" in m for m in inst.messages), inst.messages
    inst.close()
    inst, vr = _instance(builds[2], tmp_path / "again")
    fmu = inst.fmu
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["limit_stops"], vr["q_max[2]"]], [1.0, float(Q0[1]) - 0.1])
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    assert any("q0[2] = " in m and "is not within [q_min[2], q_max[2]]" in m for m in inst.messages), inst.messages
    inst.close()


def test_an_fmu_state_keeps_the_hold(builds, tmp_path):
    """The hold is part of the FMU state: a state saved on the stop and set again (also through
    its serialisation) goes on as the run that kept it, to the bit."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(builds[2])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(builds[2], unzipdir=str(tmp_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="state")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr[k] for k in START], list(START.values()))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["tau[1]"]], [TAU])
    t = 0.0
    for _ in range(200):
        fmu.doStep(t, 1e-3)
        t += 1e-3
    assert fmu.getReal([vr["q[1]"]])[0] == Q_MAX1
    saved = fmu.deSerializeFMUstate(fmu.serializeFMUstate(fmu.getFMUstate()))

    def run(t):
        for k in range(150):
            fmu.setReal([vr["tau[1]"]], [TAU if k < 50 else -TAU])
            fmu.doStep(t, 1e-3)
            t += 1e-3
        return fmu.getReal([vr[n] for n in Q])

    first = run(t)
    fmu.setFMUstate(saved)
    np.testing.assert_array_equal(run(t), first)
    assert first[0] < Q_MAX1
    fmu.terminate()
    fmu.freeInstance()


def test_without_limit_stops_the_indicators_are_constant(builds, tmp_path):
    """limit_stops = 0 (the default): every indicator is 1 at any state, so no importer finds an
    event, and the joints pass their limits as before."""
    r = simulate_fmu(builds[2], fmi_type="ModelExchange", start_values={"q_max[1]": Q_MAX1, "gravity[3]": 0.0},
                     input=_torque(2), output=["q[1]"] + [f"stop_indicator[{i}]" for i in range(1, 15)],
                     stop_time=0.2, output_interval=1e-2)
    z = np.stack([r[f"stop_indicator[{i}]"] for i in range(1, 15)])
    assert np.all(z == 1.0) and r["q[1]"].max() > Q_MAX1


def test_both_versions_pass_fmutool(builds):
    """The second validator (fmu-manipulation-toolbox's fmutool -check, as tests/export/test_fmu.py
    and test_fmu3.py run it) on the FMUs with the 14 event indicators."""
    import shutil
    import subprocess
    import sys

    exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or "fmutool"
    for version, path in builds.items():
        proc = subprocess.run([exe, "-input", path, "-check"], capture_output=True, text=True, timeout=120,
                              check=False)
        log = proc.stdout + proc.stderr
        assert f"compliant with FMI-{version}.0" in log and "No semantic error" in log, log


def _exit_initialisation_refused(path: str, version: int, fmi_type: str, start: dict, tmp) -> list[str]:
    """Instantiate ``path`` as ``fmi_type``, set ``start`` and return the log messages of an
    ExitInitializationMode that must fail with an error status; the instance is freed."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if version == 2:
        inst = Instance(Path(extract(path, unzipdir=str(tmp))), md, kind="cs" if fmi_type == "CoSimulation" else "me")
        inst.fmu.setupExperiment(startTime=0.0)
        for name, value in start.items():
            inst.fmu.setReal([vr[name]], [value])
        inst.fmu.enterInitializationMode()
        with pytest.raises(FMICallException, match="status 3"):
            inst.fmu.exitInitializationMode()
        inst.close()
        return inst.messages
    messages: list[str] = []
    cls, interface = (FMU3Slave, md.coSimulation) if fmi_type == "CoSimulation" else (FMU3Model, md.modelExchange)
    fmu = cls(guid=md.guid, unzipDirectory=extract(path, unzipdir=str(tmp)),
              modelIdentifier=interface.modelIdentifier, instanceName="refused")
    fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    for name, value in start.items():
        fmu.setFloat64([vr[name]], value if isinstance(value, list) else [value])
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="status 3"):
        fmu.exitInitializationMode()
    fmu.freeInstance()
    return messages


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
@pytest.mark.parametrize("bound, offset", [("q_min", 0.5), ("q_max", -0.5)])
def test_limits_excluding_the_start_are_an_error_naming_the_value(builds, tmp_path, version, fmi_type, bound,
                                                                  offset):
    """limit_stops = 1 with joint 2's lower limit above its start, or its upper one below it: every
    version and interface fails at initialisation with an error status (fmi2Error, fmi3Error) and
    one message naming the start value and both limits, as numbers that read back exactly."""
    import re

    limits = np.array(getattr(Model.default(), bound), dtype=np.float64)
    limits[1] = Q0[1] + offset
    start = ({"limit_stops": 1.0, f"{bound}[2]": float(limits[1])} if version == 2
             else {"limit_stops": 1.0, bound: [float(x) for x in limits]})
    messages = _exit_initialisation_refused(builds[version], version, fmi_type, start, tmp_path)
    pattern = r"q0\[2\] = (\S+) rad is not within \[q_min\[2\], q_max\[2\]\] = \[(\S+), (\S+)\] rad"
    found = [re.search(pattern, m) for m in messages]
    assert [f is not None for f in found] == [True], messages
    q0, lo, hi = (float(x) for x in found[0].groups())
    assert q0 == Q0[1] and (lo if bound == "q_min" else hi) == limits[1], messages
