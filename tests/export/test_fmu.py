"""The FMU Cobot7Dynamics as the exporter builds it (issue 6): the archive, modelDescription.xml
and config.h against the table of variables, validity (FMPy, fmutool), equality with the Python
dynamics, bad input, FMU state, independence of instances, the no-Python C loader, building.

The FMU is built once per module into a temporary directory; without a C compiler every test
here is skipped with the builder's message. The fixtures and helpers here (fmu_path, Instance,
python_rk4, ...) are imported by tests/plants/test_fmu.py and tests/experiments/test_cosim.py.
"""
from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE,  # noqa: E402
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)

from cobot7_env.model import dynamics as dyn  # noqa: E402
from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.model.modelfile import DRIVES_FILE  # noqa: E402
from cobot7_env.motion.cases import SPEC_START_Q_DEG  # noqa: E402

from ..hosts import HOSTS_DIR, compile_host  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
Q0 = np.radians(SPEC_START_Q_DEG["line"])
DT = 1e-3
Q = [f"q[{i}]" for i in range(1, 8)]
QD = [f"qd[{i}]" for i in range(1, 8)]
TAU = [f"tau[{i}]" for i in range(1, 8)]


# --- fixtures ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory, c_compiler) -> Path:
    return fmu_tools.build_fmu(tmp_path_factory.mktemp("fmu") / "Cobot7Dynamics.fmu")


@pytest.fixture(scope="module")
def unzipped(fmu_path, tmp_path_factory) -> Path:
    return Path(extract(str(fmu_path), unzipdir=str(tmp_path_factory.mktemp("unzipped"))))


@pytest.fixture(scope="module")
def md(fmu_path):
    return read_model_description(str(fmu_path))


@pytest.fixture(scope="module")
def vr(md) -> dict[str, int]:
    return {v.name: v.valueReference for v in md.modelVariables}


class Instance:
    """An FMU instance through fmpy with a logger that keeps the messages."""

    def __init__(self, unzipped: Path, md, kind: str = "cs", name: str = "test"):
        cls = FMU2Slave if kind == "cs" else FMU2Model
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        self.fmu = cls(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=ident,
                       instanceName=name)
        self.messages: list[str] = []

        def log(component, instance_name, status, category, message):
            self.messages.append(message.decode())

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.fmu.instantiate(callbacks=self._callbacks)

    def init(self, vr, start: dict[str, float] | None = None):
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in (start or {}).items():
            self.fmu.setReal([vr[name]], [value])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.freeInstance()


@pytest.fixture
def cs(unzipped, md):
    inst = Instance(unzipped, md)
    yield inst
    inst.close()


def python_rk4(model: Model, q, qd, tau, steps: int, dt: float = DT):
    for _ in range(steps):
        q, qd = dyn.rk4_step(model, q, qd, tau, dt)
    return q, qd


def final(result, names) -> np.ndarray:
    return np.array([result[n][-1] for n in names])


# --- the archive ------------------------------------------------------------------------------

def test_validate_fmu_no_problems(fmu_path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_path)) == []


def test_fmutool_check_no_errors(fmu_path):
    exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or shutil.which("fmutool")
    if exe is None:
        pytest.skip("fmutool (fmu-manipulation-toolbox) is not installed")
    proc = subprocess.run([exe, "-input", str(fmu_path), "-check"], capture_output=True, text=True,
                          timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "compliant with FMI-2.0" in out, out
    assert "No semantic error" in out, out
    assert not re.search(r"^\s*(ERROR|CRITICAL)", out, re.MULTILINE), out


def test_model_description_interfaces_and_capabilities(md):
    for interface in (md.coSimulation, md.modelExchange):
        assert interface.modelIdentifier == "Cobot7Dynamics"
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.fmiVersion == "2.0"
    assert len(md.derivatives) == 14
    for v in md.modelVariables:
        assert v.description, v.name
        assert v.unit or v.name == "time" or v.declaredType, v.name


def test_archive_contents(fmu_path):
    with zipfile.ZipFile(fmu_path) as zf:
        names = set(zf.namelist())
    expected = {"modelDescription.xml", "binaries/linux64/Cobot7Dynamics.so",
                "sources/buildDescription.xml", "sources/config.h"}
    expected |= {f"sources/{f}" for f in fmu_tools.C_SOURCES + fmu_tools.C_HEADERS}
    assert expected <= names


def test_binary_links_only_libc_and_libm(unzipped):
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf (binutils) not found")
    so = unzipped / "binaries" / "linux64" / "Cobot7Dynamics.so"
    dyn_section = subprocess.run([readelf, "-dW", str(so)], capture_output=True, text=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dyn_section))
    assert needed and needed <= {"libc.so.6", "libm.so.6"}, needed
    symbols = subprocess.run([readelf, "--dyn-syms", "-W", str(so)], capture_output=True,
                             text=True).stdout
    exported = {line.split()[-1] for line in symbols.splitlines()
                if " GLOBAL " in line and " DEFAULT " in line and " UND " not in line}
    assert exported and all(s.startswith("fmi2") for s in exported), exported


def test_generated_files_are_generator_output(fmu_path):
    generated = fmu_tools.generate()
    with zipfile.ZipFile(fmu_path) as zf:
        assert zf.read("modelDescription.xml").decode() == generated["modelDescription.xml"]
        assert zf.read("sources/config.h").decode() == generated["config.h"]
        for path in (fmu_tools.SRC_DIR / "fmi2Functions.c", fmu_tools.MODEL_DIR / "model.c",
                     fmu_tools.CORE_DIR / "c7dyn.c", fmu_tools.CORE_DIR / "c7geom.h"):
            assert zf.read(f"sources/{path.name}") == path.read_bytes(), path.name


def _parse_c_initializer(config: str, macro: str) -> list[str]:
    m = re.search(rf"#define {macro} \{{(.*?)\}}", config, re.DOTALL)
    assert m, macro
    return [x.strip() for x in m.group(1).replace("\\\n", " ").split(",") if x.strip()]


def test_config_h_agrees_with_model_description(md):
    """The VR table, the start values and the GUID of config.h equal the XML's; the link
    parameters equal Model.c_params() (payload not merged) to the bit."""
    config = fmu_tools.generate()["config.h"]
    enum = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\s+vr_(\w+) = (\d+),", config,
                                                             re.MULTILINE)}
    table = {v.c_name: v for v in fmu_tools.variables()}
    xml = {v.name: v for v in md.modelVariables}
    assert set(enum) == set(table)
    assert len(xml) == len(enum)
    for c_name, vr in enum.items():
        assert xml[table[c_name].name].valueReference == vr, c_name
    starts = [float(x) for x in _parse_c_initializer(config, "START_VALUES_BY_VR")]
    names = [x.strip('"') for x in _parse_c_initializer(config, "VARIABLE_NAMES_BY_VR")]
    for vr_, (start, name) in enumerate(zip(starts, names)):
        v = xml[name]
        assert v.valueReference == vr_
        if v.start is not None:
            assert float(v.start) == start, name
    link = np.array([float(x) for x in _parse_c_initializer(config, "START_LINK_PARAMS")])
    model = Model.default()
    np.testing.assert_array_equal(link, model.replace(payload_mass=0.0).c_params())
    assert f'"{md.guid}"' in config
    assert float(xml["payload_mass"].start) == model.payload_mass
    np.testing.assert_array_equal([float(xml[f"q0[{i}]"].start) for i in range(1, 8)], Q0)
    np.testing.assert_array_equal([float(xml[f"damping[{i}]"].start) for i in range(1, 8)],
                                  model.damping)


def test_readme_variables_table_is_generated():
    readme = (ROOT / "fmu" / "README.md").read_text(encoding="utf-8")
    assert fmu_tools.variables_markdown() in readme, (
        "fmu/README.md's variables table differs from fmu_tools.variables_markdown(); paste its "
        "output between the markers")


@pytest.mark.parametrize("path", sorted(
    [p for d in ("src", "Cobot7Dynamics", "tests_c") for p in (ROOT / "fmu" / d).glob("*.[ch]")]
    + list(fmu_tools.CORE_DIR.glob("*.[ch]"))),  # c7dyn.*, c7geom.h ship in sources/ too
    ids=lambda p: p.name)
def test_c_sources_ascii_without_tabs(path):
    data = path.read_bytes()
    assert data.isascii(), path
    assert b"\t" not in data, path


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_fmpy_compile_rebuilds_from_sources(unzipped, md, tmp_path, monkeypatch):
    """`fmpy compile` (CMake) rebuilds the binary from sources/ alone; the result simulates."""
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    if shutil.which("cmake") is None:
        pytest.skip("cmake not found (fmpy compile needs it)")
    from fmpy.build import build_platform_binary

    work = tmp_path / "rebuilt"
    shutil.copytree(unzipped, work)
    shutil.rmtree(work / "binaries")
    build_platform_binary(str(work))
    assert (work / "binaries" / "linux64" / "Cobot7Dynamics.so").is_file()
    inst = Instance(work, md)
    try:
        inst.init({v.name: v.valueReference for v in md.modelVariables})
        inst.fmu.doStep(0.0, DT)
    finally:
        inst.close()


# --- the C loader (no Python in the process) ----------------------------------------------------

@pytest.fixture(scope="module")
def run_fmu_exe(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("run_fmu") / "run_fmu"
    return compile_host([fmu_tools.find_c_compiler(), "-std=c99", "-O2", "-I", str(fmu_tools.fmi_headers_dir()),
                         str(HOSTS_DIR / "run_fmu.c"), "-o", str(exe), "-ldl"], exe)


def test_run_fmu_c_program_dlopen_1000_steps(run_fmu_exe, unzipped, vr):
    # run_fmu.c hard-codes these value references.
    assert [vr[n] for n in ("q[1]", "qd[1]", "tau[1]")] == [1, 8, 29]
    proc = subprocess.run([str(run_fmu_exe), str(unzipped), "1000", "3", "--leak-check"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    assert out["status"] == "ok"
    assert float(out["time"]) == 1.0
    q_c = np.array([float(out[f"q{i}"]) for i in range(1, 8)])
    qd_c = np.array([float(out[f"qd{i}"]) for i in range(1, 8)])
    q_py, qd_py = python_rk4(Model.default(), Q0, np.zeros(7), np.zeros(7), 1000)
    np.testing.assert_allclose(q_c, q_py, rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd_c, qd_py, rtol=0, atol=1e-9)
    assert float(out["us_per_step"]) > 0
    # 2000 instantiate/free cycles leave the heap as it was: free frees everything.
    assert out["heap_in_use_after"] == out["heap_in_use_before"]


# --- equality with the Python model -------------------------------------------------------------

def test_simulate_cs_zero_torque_equals_python_rk4(fmu_path):
    res = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=2.0, output_interval=DT,
                       output=Q + QD)
    q_py, qd_py = python_rk4(Model.default(), Q0, np.zeros(7), np.zeros(7), 2000)
    assert res["time"][-1] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(final(res, Q), q_py, rtol=0, atol=1e-9)
    np.testing.assert_allclose(final(res, QD), qd_py, rtol=0, atol=1e-9)


def test_simulate_me_cvode_equals_python_rk4(fmu_path):
    """Model Exchange with CVode. Lightly damped (b = 0.5 N m s/rad): the undamped 2 s free fall
    whips the joints to ~57 rad/s, where RK4 at 1 ms is itself 0.09 rad off the exact solution, so
    no two integrators could agree to 1e-6 there. b = 0.5 is well inside RK4's stability limit at
    1 ms (b / I_7 ~ 950 1/s < 2.8 / dt)."""
    b = 0.5
    start = {f"damping[{i}]": b for i in range(1, 8)}
    res = simulate_fmu(str(fmu_path), fmi_type="ModelExchange", solver="CVode", stop_time=2.0,
                       relative_tolerance=1e-12, output_interval=1e-2, output=Q,
                       start_values=start)
    model = Model.default().replace(damping=np.full(7, b))
    q_py, _ = python_rk4(model, Q0, np.zeros(7), np.zeros(7), 2000)
    np.testing.assert_allclose(final(res, Q), q_py, rtol=0, atol=1e-6)


def test_me_derivatives_equal_forward_dynamics(unzipped, md, vr):
    inst = Instance(unzipped, md, kind="me")
    try:
        inst.init(vr)
        inst.fmu.enterContinuousTimeMode()
        rng = np.random.default_rng(6)
        q, qd, tau = Q0 + rng.normal(0, 0.2, 7), rng.normal(0, 0.5, 7), rng.normal(0, 5, 7)
        inst.fmu.setReal([vr[n] for n in TAU], tau.tolist())
        x = (ctypes.c_double * 14)(*q, *qd)
        inst.fmu.setContinuousStates(x, 14)
        dx = (ctypes.c_double * 14)()
        inst.fmu.getDerivatives(dx, 14)
        np.testing.assert_array_equal(np.array(dx[:7]), qd)
        np.testing.assert_allclose(np.array(dx[7:]), dyn.forward_dynamics(Model.default(), q, qd, tau),
                                   rtol=1e-13, atol=1e-12)
    finally:
        inst.close()


def test_payload_parameter_equals_model_payload(fmu_path):
    payload, offset = 1.5, np.array([0.01, -0.02, 0.05])
    start = {"payload_mass": payload}
    start.update({f"payload_offset[{k + 1}]": offset[k] for k in range(3)})
    res = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=0.5, output_interval=DT,
                       output=Q, start_values=start)
    model = Model.default().replace(payload_mass=payload, payload_offset=offset)
    q_py, _ = python_rk4(model, Q0, np.zeros(7), np.zeros(7), 500)
    np.testing.assert_allclose(final(res, Q), q_py, rtol=0, atol=1e-9)


def test_end_effector_outputs_equal_fk(cs, vr):
    from cobot7_env.model import kinematics as kin

    cs.init(vr)
    for _ in range(50):
        cs.fmu.doStep(cs.fmu.getReal([vr["time"]])[0], DT)
    q = np.array(cs.fmu.getReal([vr[n] for n in Q]))
    ee = np.array(cs.fmu.getReal([vr[f"ee_{a}"] for a in ("x", "y", "z", "psi", "theta", "phi")]))
    expected = kin.pose_vector(kin.fk(Model.default(), q))
    np.testing.assert_allclose(ee[:3], expected[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.wrap_angle(ee[3:] - expected[3:]), 0.0, atol=1e-12)


def test_gravity_compensation_holds_still(fmu_path):
    g = dyn.compute_gravity(Model.default(), Q0)
    res = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=2.0, output_interval=DT,
                       output=Q + QD, start_values={n: g[i] for i, n in enumerate(TAU)})
    q = np.stack([res[n] for n in Q], axis=1)
    qd = np.stack([res[n] for n in QD], axis=1)
    assert np.abs(q - Q0).max() < 1e-9
    assert np.abs(qd).max() < 1e-9


def test_energy_conserved_without_gravity_and_damping(fmu_path):
    start = {f"qd0[{i}]": 0.5 for i in range(1, 8)}
    start.update({f"gravity[{k}]": 0.0 for k in range(1, 4)})
    res = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=2.0, output_interval=0.01,
                       output=Q + QD, start_values=start)
    model = Model.default().replace(gravity=np.zeros(3))
    energy = np.array([dyn.kinetic_energy(model, [row[n] for n in Q], [row[n] for n in QD])
                       for row in res])
    assert energy[0] > 0.1
    # RK4 at 1 ms: measured relative drift 3e-11 over 2 s
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-8


def test_communication_step_multiple_equals_single_steps(unzipped, md, vr):
    a, b = Instance(unzipped, md, name="a"), Instance(unzipped, md, name="b")
    try:
        a.init(vr)
        b.init(vr)
        a.fmu.doStep(0.0, 10 * DT)
        for k in range(10):
            b.fmu.doStep(k * DT, DT)
        names = [vr[n] for n in Q + QD + ["time"]]
        assert a.fmu.getReal(names) == b.fmu.getReal(names)
    finally:
        a.close()
        b.close()


def test_communication_step_not_multiple_shortens_last_substep(cs, vr):
    """2.5 ms = two 1 ms RK4 steps and one of 0.5 ms; the grid restarts at 2.5 ms."""
    cs.init(vr)
    cs.fmu.doStep(0.0, 2.5e-3)
    cs.fmu.doStep(2.5e-3, DT)
    model = Model.default()
    q, qd = python_rk4(model, Q0, np.zeros(7), np.zeros(7), 2)
    q, qd = dyn.rk4_step(model, q, qd, np.zeros(7), 0.5e-3)
    q, qd = dyn.rk4_step(model, q, qd, np.zeros(7), DT)
    np.testing.assert_allclose(cs.fmu.getReal([vr[n] for n in Q]), q, rtol=0, atol=1e-15)
    assert cs.fmu.getReal([vr["time"]])[0] == pytest.approx(3.5e-3, abs=1e-15)


# --- FMU state ------------------------------------------------------------------------------

def test_fmu_state_get_set_round_trip_is_bit_exact(cs, vr):
    cs.init(vr)
    rng = np.random.default_rng(7)
    tau_vr = [vr[n] for n in TAU]
    out_vr = [vr[n] for n in Q + QD + ["ee_x", "ee_phi", "time"]]
    for k in range(20):
        cs.fmu.setReal(tau_vr, rng.normal(0, 3, 7).tolist())
        cs.fmu.doStep(k * DT, DT)
    t = 20 * DT
    state = cs.fmu.getFMUstate()
    tau = rng.normal(0, 3, 7).tolist()
    cs.fmu.setReal(tau_vr, tau)
    cs.fmu.doStep(t, DT)
    reference = cs.fmu.getReal(out_vr)
    cs.fmu.setFMUstate(state)
    cs.fmu.setReal(tau_vr, tau)
    cs.fmu.doStep(t, DT)
    assert cs.fmu.getReal(out_vr) == reference
    serialized = cs.fmu.serializeFMUstate(state)
    restored = cs.fmu.deSerializeFMUstate(serialized)
    assert cs.fmu.serializeFMUstate(restored) == serialized
    cs.fmu.setFMUstate(restored)
    cs.fmu.setReal(tau_vr, tau)
    cs.fmu.doStep(t, DT)
    assert cs.fmu.getReal(out_vr) == reference
    cs.fmu.freeFMUstate(state)
    cs.fmu.freeFMUstate(restored)


def test_deserialize_rejects_foreign_bytes(cs, vr):
    cs.init(vr)
    state = cs.fmu.getFMUstate()
    data = bytearray(cs.fmu.serializeFMUstate(state))
    data[0] ^= 0xFF
    with pytest.raises(FMICallException):
        cs.fmu.deSerializeFMUstate(bytes(data))
    cs.fmu.freeFMUstate(state)


# --- bad input ------------------------------------------------------------------------------

@pytest.mark.parametrize("name, value, when, message", [
    ("tau[3]", float("nan"), "step", r"tau\[3\] = nan is not finite"),
    ("tau[7]", float("inf"), "step", r"tau\[7\] = inf is not finite"),
    ("tau[1]", float("-inf"), "instantiated", r"tau\[1\] = -inf is not finite"),
    ("q0[2]", float("nan"), "instantiated", r"q0\[2\] = nan is not finite"),
    ("payload_mass", -1.0, "instantiated", r"payload_mass = -1 kg must be >= 0"),
    ("damping[4]", -0.1, "instantiated", r"damping\[4\] = -0.1 N.m.s/rad must be >= 0"),
    ("step_size", 0.0, "instantiated", r"step_size = 0 s must be in \[1e-06, 0.1\] s"),
    ("step_size", -1e-3, "instantiated", r"step_size = -0.001 s must be in \[1e-06, 0.1\]"),
    ("step_size", 1e-300, "instantiated", r"step_size = 1e-300 s must be in \[1e-06, 0.1\]"),
    ("step_size", 1e-9, "instantiated", r"step_size = 1e-09 s must be in \[1e-06, 0.1\]"),
    ("step_size", 1.0, "instantiated", r"step_size = 1 s must be in \[1e-06, 0.1\]"),
    ("time", 1.0, "step", r"time \(value reference 0\) is the independent variable and "
     "cannot be set"),
    ("gravity[3]", float("nan"), "instantiated", r"gravity\[3\] = nan is not finite"),
    ("q0[1]", 0.5, "step", r"q0\[1\] is a fixed parameter"),
    ("q[1]", 0.5, "step", r"q\[1\] .* cannot be set"),
], ids=lambda x: str(x))
def test_bad_input_returns_error(cs, vr, name, value, when, message):
    if when == "step":
        cs.init(vr)
        cs.fmu.doStep(0.0, DT)
    before = cs.fmu.getReal([vr[n] for n in Q]) if when == "step" else None
    with pytest.raises(FMICallException, match="fmi2SetReal failed with status 3"):
        cs.fmu.setReal([vr[name]], [value])
    assert any(re.search(message, m) for m in cs.messages), cs.messages
    if when == "step":  # refused without effect, and the outputs stay finite
        after = cs.fmu.getReal([vr[n] for n in Q])
        assert after == before and np.all(np.isfinite(after))
    cs.fmu.reset()  # an error terminated the instance; reset makes it usable again
    cs.init(vr)
    cs.fmu.doStep(0.0, DT)


def _illegal_calls(fmu, vr):
    yield "doStep before initialisation", lambda: fmu.doStep(0.0, DT), "fmi2DoStep"
    yield "exit without enter", lambda: fmu.exitInitializationMode(), "fmi2ExitInitializationMode"
    yield "getReal when instantiated", lambda: fmu.getReal([vr["q[1]"]]), "fmi2GetReal"
    yield "terminate before initialisation", lambda: fmu.terminate(), "fmi2Terminate"


@pytest.mark.parametrize("case", ["doStep before initialisation", "exit without enter",
                                  "getReal when instantiated", "terminate before initialisation"])
def test_out_of_order_call_is_refused(cs, vr, case):
    _, call, function = next(c for c in _illegal_calls(cs.fmu, vr) if c[0] == case)
    with pytest.raises(FMICallException):
        call()
    assert any(function in m and "illegal call sequence" in m for m in cs.messages), cs.messages
    cs.init(vr)  # the refusal left the instance as it was
    cs.fmu.doStep(0.0, DT)


def _raw_call(fmu, function: str, *args):
    """Call an FMI function that fmpy's class for this interface does not wrap."""
    f = getattr(fmu.dll, function)
    f.restype = ctypes.c_int
    status = f(ctypes.c_void_p(fmu.component), *args)
    if status != 0:
        raise FMICallException(function, status)


@pytest.mark.parametrize("case", ["wrong communication point", "negative step", "setup twice",
                                  "ME call on CS", "doStep after terminate"])
def test_out_of_order_call_after_initialisation_is_refused(cs, vr, case):
    cs.init(vr)
    cs.fmu.doStep(0.0, DT)
    calls = {
        "wrong communication point": lambda: cs.fmu.doStep(5 * DT, DT),
        "negative step": lambda: cs.fmu.doStep(DT, -DT),
        "setup twice": lambda: cs.fmu.setupExperiment(startTime=0.0),
        "ME call on CS": lambda: _raw_call(cs.fmu, "fmi2SetTime", ctypes.c_double(DT)),
        "doStep after terminate": lambda: (cs.fmu.terminate(), cs.fmu.doStep(DT, DT)),
    }
    with pytest.raises(FMICallException):
        calls[case]()
    assert cs.messages


def test_instantiate_with_wrong_guid_fails(unzipped, md):
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped),
                    modelIdentifier="Cobot7Dynamics", instanceName="wrong")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate()
    fmu.freeLibrary()


def test_two_instances_are_independent(unzipped, md, vr):
    model = Model.default()
    a, b = Instance(unzipped, md, name="a"), Instance(unzipped, md, name="b")
    try:
        q0_b = Q0 + 0.1
        a.init(vr)
        b.init(vr, {f"q0[{i + 1}]": q0_b[i] for i in range(7)} | {"gravity[3]": -1.62})
        tau_b = np.linspace(-1, 1, 7)
        b.fmu.setReal([vr[n] for n in TAU], tau_b.tolist())
        for k in range(100):  # interleaved
            a.fmu.doStep(k * DT, DT)
            b.fmu.doStep(k * DT, DT)
        qa = python_rk4(model, Q0, np.zeros(7), np.zeros(7), 100)[0]
        qb = python_rk4(model.replace(gravity=[0.0, 0.0, -1.62]), q0_b, np.zeros(7), tau_b, 100)[0]
        np.testing.assert_allclose(a.fmu.getReal([vr[n] for n in Q]), qa, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.fmu.getReal([vr[n] for n in Q]), qb, rtol=0, atol=1e-12)
    finally:
        a.close()
        b.close()


# --- building -------------------------------------------------------------------------------

def test_build_without_compiler_names_the_problem(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(fmu_tools.FmuBuildError, match="no C compiler found"):
        fmu_tools.build_fmu(tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def test_cli_fmu_build_writes_only_the_fmu(tmp_path):
    from cobot7_env.cli import main

    out = tmp_path / "out" / "C.fmu"
    assert main(["fmu", "build", "--out", str(out)]) == 0
    assert [p.name for p in out.parent.iterdir()] == ["C.fmu"]  # no temporary left behind
    assert zipfile.is_zipfile(out)


# --- modelDescription.xml against the table; the GUID reader; ensure_fmu ------------------------

def test_model_description_variables_are_the_table(md):
    """Every ScalarVariable of the XML (read by FMPy) has the attributes of its row in
    fmu_tools.variables(), in value-reference order."""
    table = fmu_tools.variables()
    assert [v.name for v in md.modelVariables] == [v.name for v in table]
    # FMPy fills in FMI's default "initial"; the attribute as written is in the raw XML
    raw = ET.fromstring(fmu_tools.generate()["modelDescription.xml"].encode())
    written = [sv.get("initial") for sv in raw.iter("ScalarVariable")]
    assert written == [row.initial for row in table]
    for v, row in zip(md.modelVariables, table):
        assert (v.valueReference, v.causality, v.variability) == (row.vr, row.causality,
                                                                   row.variability), row.name
        assert v.description == row.description, row.name
        if row.name != "time":
            assert v.unit == row.unit, row.name
        if row.start is not None:
            assert float(v.start) == row.start, row.name
        if row.derivative_of is not None:
            assert v.derivative.name == row.derivative_of, row.name
    assert [u.variable.name for u in md.derivatives] == [r.name for r in table if r.derivative_of]
    assert [u.variable.name for u in md.outputs] == [r.name for r in table
                                                    if r.causality == "output"]


def test_model_description_is_well_formed_and_escaped(monkeypatch):
    """ElementTree reads the generated XML back; a description with XML special characters
    survives (the library escapes, no string concatenation)."""
    xml = fmu_tools.generate()["modelDescription.xml"]
    root = ET.fromstring(xml.encode())
    assert root.tag == "fmiModelDescription" and root.get("fmiVersion") == "2.0"
    for interface in ("ModelExchange", "CoSimulation"):
        files = [f.get("name") for f in root.findall(f"{interface}/SourceFiles/File")]
        assert files == list(fmu_tools.C_SOURCES)
    build = ET.fromstring(fmu_tools.build_description_xml().encode())
    assert [f.get("name") for f in build.iter("SourceFile")] == list(fmu_tools.C_SOURCES)
    from cobot7_env.export import fmu_xml

    odd = fmu_tools.Variable(vr=0, name='a<b & "c"', c_name="x", causality="independent",
                             variability="continuous", initial=None, unit="s",
                             description="x < y && y > 'z'\n")
    import dataclasses

    spec = dataclasses.replace(fmu_tools.DYNAMICS,
                               variables=lambda model=None: [odd] + fmu_tools.variables(model)[1:])
    text = fmu_xml.model_description(spec, Model.default(), "{g}", fmu_tools.C_SOURCES)
    first = ET.fromstring(text.encode()).find("ModelVariables/ScalarVariable")
    assert (first.get("name"), first.get("description")) == (odd.name, odd.description)


def test_config_h_has_no_pitch_tolerance_copy():
    """model.c takes the pitch tolerance from c7geom.h (the one C copy, tests/model/test_core.py
    ties it to Python's); config.h must not define a second one."""
    config = fmu_tools.generate()["config.h"]
    assert "PITCH_SINGULARITY_TOL" not in config
    model_c = (fmu_tools.MODEL_DIR / "model.c").read_text(encoding="ascii")
    assert '#include "c7geom.h"' in model_c


def test_fmu_guid_reads_the_archive(fmu_path, md):
    assert fmu_tools.fmu_guid(fmu_path) == md.guid == fmu_tools._guid(Model.default())


@pytest.mark.parametrize("content", [b"not a zip", None], ids=["not a zip", "no XML"])
def test_fmu_guid_of_a_broken_archive_names_it(tmp_path, content):
    path = tmp_path / "broken.fmu"
    if content is None:
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("other.txt", "x")
    else:
        path.write_bytes(content)
    with pytest.raises(fmu_tools.FmuBuildError, match="not a readable FMU"):
        fmu_tools.fmu_guid(path)


def test_ensure_fmu_keeps_a_current_fmu_and_rebuilds_a_broken_one(fmu_path, tmp_path):
    current = tmp_path / "current.fmu"
    shutil.copy(fmu_path, current)
    stamp = current.stat().st_mtime_ns
    assert fmu_tools.ensure_fmu(current) == current
    assert current.stat().st_mtime_ns == stamp  # not rebuilt
    broken = tmp_path / "broken.fmu"
    broken.write_bytes(b"truncated")
    assert fmu_tools.ensure_fmu(broken) == broken
    assert fmu_tools.fmu_guid(broken) == fmu_tools.fmu_guid(fmu_path)


# --- where FMUs go: the user's cache, never the installation (issue 12, items 1 and 7) ---------

def test_cache_dir_follows_xdg_else_home(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert fmu_tools.cache_dir() == tmp_path / "xdg" / "cobot7"
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    for value in ("", "relative/cache"):  # unset, or relative: ignored as the XDG spec says
        monkeypatch.setenv("XDG_CACHE_HOME", value)
        assert fmu_tools.cache_dir() == tmp_path / "home" / ".cache" / "cobot7"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert fmu_tools.cache_dir() == tmp_path / "home" / ".cache" / "cobot7"


def test_cached_fmu_path_is_keyed_by_the_guid(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    model = Model.default()
    guid = fmu_tools._guid(model)
    assert fmu_tools.cached_fmu_path() == tmp_path / "cobot7" / "fmu" / guid.strip("{}") / "Cobot7Dynamics.fmu"
    heavier = fmu_tools.cached_fmu_path(model.replace(payload_mass=1.0))
    assert heavier.parent.parent == fmu_tools.cached_fmu_path().parent.parent
    assert heavier != fmu_tools.cached_fmu_path()


def test_a_model_differing_only_in_its_torque_limit_has_another_controller_guid():
    """The controller FMU saturates at tau_max, which only its config.h holds (no parameter, not
    in the link parameters): a weaker motor (the drives' motor_tau_max) or a lower limit must not
    find the other model's cached controller FMU."""
    drives = Model.load(DRIVES_FILE)
    weak = drives.replace(motor_tau_max=np.full(7, 0.01))
    assert not np.array_equal(weak.tau_max, drives.tau_max)
    model = Model.default()
    for a, b in ((drives, weak), (model, model.replace(tau_max=model.tau_max / 2))):
        assert fmu_tools.generate(a, 2, "controller")["config.h"] != fmu_tools.generate(b, 2, "controller")["config.h"]
        assert fmu_tools._guid(a, 2, "controller") != fmu_tools._guid(b, 2, "controller")
        assert fmu_tools.cached_fmu_path(a, "controller") != fmu_tools.cached_fmu_path(b, "controller")
    assert fmu_tools._guid(model, 2, "controller") == fmu_tools._guid(Model.default(), 2, "controller")


def test_the_sources_are_found_in_the_checkout_or_the_wheel():
    """In the checkout: fmu/ (cobot7_env/_fmu/ exists only in a wheel install, see
    tests/test_wheel.py); every source of sources/ is there."""
    installed = fmu_tools.PACKAGE_DIR / "_fmu"
    assert fmu_tools.FMU_DIR == (installed if installed.is_dir() else ROOT / "fmu")
    assert fmu_tools._source_files()


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_implicit_fmu_is_built_into_the_cache_with_the_umasks_mode(fmu_path, monkeypatch, tmp_path):
    """ensure_fmu() without a path (cosim without --fmu, FmuPlant()) builds into the cache, once;
    every FMU (as every written file) has the umask's mode: 0600 under 077, 0644 under 022."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    old = os.umask(0o077)
    try:
        path = fmu_tools.ensure_fmu()
    finally:
        os.umask(old)
    assert path == fmu_tools.cached_fmu_path() and path.is_relative_to(tmp_path / "cache")
    assert path.stat().st_mode & 0o777 == 0o600
    assert fmu_tools.fmu_guid(path) == fmu_tools.fmu_guid(fmu_path)
    assert [p.name for p in path.parent.iterdir()] == ["Cobot7Dynamics.fmu"]  # no temporary left
    stamp = path.stat().st_mtime_ns
    assert fmu_tools.ensure_fmu() == path and path.stat().st_mtime_ns == stamp  # not rebuilt
    assert fmu_path.stat().st_mode & 0o777 == 0o666 & ~old  # the fixture's, under the umask of the run
    old = os.umask(0o022)
    try:
        out = fmu_tools.build_fmu(tmp_path / "shared" / "Cobot7Dynamics.fmu")
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_two_builders_at_once_leave_one_whole_fmu(fmu_path, monkeypatch, tmp_path):
    """Two processes building the cached FMU at the same moment (here: threads, each with its own
    compile): each renames a whole archive over the path, so a reader sees one or the other,
    never half of one, and no temporary file is left."""
    import threading

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    results, errors = [], []

    def build():
        try:
            results.append(fmu_tools.ensure_fmu())
        except BaseException as exc:  # noqa: BLE001 (reported below)
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(results)) == 1
    (path,) = set(results)
    assert fmu_tools.fmu_guid(path) == fmu_tools.fmu_guid(fmu_path)
    assert [p.name for p in path.parent.iterdir()] == ["Cobot7Dynamics.fmu"]
