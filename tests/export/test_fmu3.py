"""The FMI 3.0 FMU of the dynamics (issue 15, part 1): the same C model behind fmi3Functions.c.
Checked by FMPy's FMI 3.0 import (FMU3Slave, FMU3Model) against the FMI 2.0 FMU (to the last
bit), its directional and adjoint derivatives against Pinocchio's ABA derivatives on the URDF and
against central differences of the FMU itself, both validators, FMU states and the hardening.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Model, FMU2Slave  # noqa: E402
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3LogMessageCallback  # noqa: E402

from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.export import fmu_binaries as fb  # noqa: E402
from cobot7_env.export.urdf import REPO_URDF  # noqa: E402
from cobot7_env.model import Model  # noqa: E402

from ..conftest import random_q  # noqa: E402

N = 7
DT = 1e-3
#: FMI 3.0 value references: each array's is its first scalar's in the FMI 2.0 FMU.
VR = {"q": 1, "qd": 8, "der(q)": 15, "der(qd)": 22, "tau": 29, "ee_position": 36, "ee_rpy": 39,
      "step_size": 70}


@pytest.fixture(scope="module")
def builds(tmp_path_factory, c_compiler) -> dict[int, tuple[Path, Path]]:
    out = {}
    for version in (2, 3):
        tmp = tmp_path_factory.mktemp(f"fmi{version}")
        path = fmu_tools.build_fmu(tmp / "Cobot7Dynamics.fmu", fmi_version=version)
        out[version] = (path, Path(extract(str(path), unzipdir=str(tmp / "unzipped"))))
    return out


class Fmu3:
    """An FMI 3.0 instance through FMPy that keeps its log messages."""

    def __init__(self, builds, kind: str = "cs"):
        path, unzipped = builds[3]
        md = read_model_description(str(path))
        cls = FMU3Slave if kind == "cs" else FMU3Model
        self.fmu = cls(guid=md.guid, unzipDirectory=str(unzipped),
                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t3")
        self.messages: list[str] = []
        self.fmu.instantiate(logMessage=lambda env, status, cat, msg:
                             self.messages.append(msg.decode()))

    def init(self, **floats):
        for name, values in floats.items():
            self.fmu.setFloat64([VR[name]], list(np.atleast_1d(values)))
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        return self

    def get(self, name: str, n: int = N) -> np.ndarray:
        return np.array(self.fmu.getFloat64([VR[name]], n))

    def close(self):
        self.fmu.freeInstance()


def fmi2_instance(builds, kind: str = "cs"):
    path, unzipped = builds[2]
    md = read_model_description(str(path))
    cls = FMU2Slave if kind == "cs" else FMU2Model
    fmu = cls(guid=md.guid, unzipDirectory=str(unzipped),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t2")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def c_doubles(x):
    """A ctypes double array of x (FMPy's ME state functions take C arrays)."""
    import ctypes

    return (ctypes.c_double * len(x))(*x)


# --- the archive ------------------------------------------------------------------------------

def test_fmi3_archive_passes_fmpy_validate_and_fmutool(builds):
    from fmpy.validation import validate_fmu

    path = builds[3][0]
    assert validate_fmu(str(path)) == []
    exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or "fmutool"
    proc = subprocess.run([exe, "-input", str(path), "-check"], capture_output=True, text=True,
                          timeout=120)
    log = proc.stdout + proc.stderr
    assert "compliant with FMI-3.0" in log and "No semantic error" in log, log


def test_fmi3_description_declares_arrays_and_exact_derivatives(builds):
    md = read_model_description(str(builds[3][0]))
    assert md.fmiVersion == "3.0"
    dims = {v.name: [int(d.start) for d in v.dimensions] for v in md.modelVariables}
    assert dims["q"] == dims["qd"] == dims["tau"] == [N] and dims["ee_position"] == [3]
    assert {v.name: v.valueReference for v in md.modelVariables if v.name in VR} == VR
    # read from the XML: FMPy 0.3.32 maps FMI 3.0's providesDirectionalDerivatives to no field
    import xml.etree.ElementTree as ET

    root = ET.fromstring(zipfile.ZipFile(builds[3][0]).read("modelDescription.xml"))
    for tag in ("ModelExchange", "CoSimulation"):
        attrs = root.find(tag).attrib
        for name in ("providesDirectionalDerivatives", "providesAdjointDerivatives",
                     "canGetAndSetFMUState", "canSerializeFMUState"):
            assert attrs[name] == "true", (tag, name)
    names = zipfile.ZipFile(builds[3][0]).namelist()
    assert f"binaries/{fb.native_fmi3_folder()}/Cobot7Dynamics.so" in names
    assert "sources/fmi3Functions.c" in names and "sources/fmi2Functions.c" not in names


# --- the same model as FMI 2.0 ------------------------------------------------------------------

def test_cs_free_fall_equals_fmi2_to_the_last_bit(builds):
    f3 = Fmu3(builds).init()
    f2, vr = fmi2_instance(builds)
    f2.enterInitializationMode()
    f2.exitInitializationMode()
    q2 = [vr[f"q[{i}]"] for i in range(1, 8)] + [vr[f"qd[{i}]"] for i in range(1, 8)]
    try:
        for k in range(1000):
            f3.fmu.doStep(k * DT, DT)
            f2.doStep(k * DT, DT)
        x3 = np.concatenate([f3.get("q"), f3.get("qd")])
        assert np.array_equal(x3, np.array(f2.getReal(q2)))
        assert f3.get("ee_position", 3).tolist() == [f2.getReal([vr[f"ee_{a}"]])[0] for a in "xyz"]
    finally:
        f3.close()
        f2.terminate()
        f2.freeInstance()


def test_me_derivatives_equal_fmi2_at_random_states(builds, model):
    f3 = Fmu3(builds, "me").init()
    f2, vr = fmi2_instance(builds, "me")
    f2.enterInitializationMode()
    f2.exitInitializationMode()
    f2.enterContinuousTimeMode()
    f3.fmu.enterContinuousTimeMode()
    rng = np.random.default_rng(5)
    tau2 = [vr[f"tau[{i}]"] for i in range(1, 8)]
    try:
        for q in random_q(model, 10, seed=5):
            x, tau = np.concatenate([q, rng.uniform(-2, 2, N)]), rng.uniform(-20, 20, N)
            f3.fmu.setFloat64([VR["tau"]], list(tau))
            f2.setReal(tau2, list(tau))
            dx3, dx2 = (np.zeros(2 * N) for _ in range(2))
            f3.fmu.setContinuousStates(x.ctypes.data_as(fmpy.fmi3.POINTER(fmpy.fmi3.fmi3Float64)),
                                       2 * N)
            f3.fmu.getContinuousStateDerivatives(
                dx3.ctypes.data_as(fmpy.fmi3.POINTER(fmpy.fmi3.fmi3Float64)), 2 * N)
            f2.setContinuousStates(c_doubles(x), 2 * N)
            dx2 = c_doubles(np.zeros(2 * N))
            f2.getDerivatives(dx2, 2 * N)
            assert np.array_equal(dx3, np.array(dx2))
    finally:
        f3.close()
        f2.freeInstance()


# --- exact directional and adjoint derivatives -------------------------------------------------

def jacobian(f3: Fmu3, unknown: str, known: str, rows: int = N) -> np.ndarray:
    """d unknown / d known from one directional derivative per column (unit seeds)."""
    cols = []
    for j in range(N):
        seed = np.zeros(N)
        seed[j] = 1.0
        cols.append(f3.fmu.getDirectionalDerivative([VR[unknown]], [VR[known]], list(seed), rows))
    return np.array(cols).T


def me_at(builds, q, qd, tau) -> Fmu3:
    f3 = Fmu3(builds, "me").init(tau=tau)
    f3.fmu.enterContinuousTimeMode()
    x = np.concatenate([q, qd])
    f3.fmu.setContinuousStates(x.ctypes.data_as(fmpy.fmi3.POINTER(fmpy.fmi3.fmi3Float64)), 2 * N)
    return f3


def qdd_of(f3: Fmu3, q, qd, tau) -> np.ndarray:
    f3.fmu.setFloat64([VR["tau"]], list(tau))
    x = np.concatenate([q, qd])
    f3.fmu.setContinuousStates(x.ctypes.data_as(fmpy.fmi3.POINTER(fmpy.fmi3.fmi3Float64)), 2 * N)
    return f3.get("der(qd)")


def _rel(a, ref) -> float:
    return float(np.abs(a - ref).max() / np.abs(ref).max())


def states(model, n, seed):
    rng = np.random.default_rng(seed)
    return [(q, rng.uniform(-2, 2, N), rng.uniform(-20, 20, N)) for q in random_q(model, n, seed)]


def test_directional_derivatives_equal_pinocchio_aba_derivatives(builds, model):
    pin = pytest.importorskip("pinocchio")
    pm = pin.buildModelFromUrdf(str(REPO_URDF))
    pd = pm.createData()
    assert not np.any(model.damping)  # Pinocchio has no viscous damping: the model file has none
    for q, qd, tau in states(model, 6, seed=11):
        pin.computeABADerivatives(pm, pd, q, qd, tau)
        minv = np.triu(pd.Minv) + np.triu(pd.Minv, 1).T
        f3 = me_at(builds, q, qd, tau)
        try:
            assert _rel(jacobian(f3, "der(qd)", "q"), pd.ddq_dq) <= 1e-9
            assert _rel(jacobian(f3, "der(qd)", "qd"), pd.ddq_dv) <= 1e-9
            assert _rel(jacobian(f3, "der(qd)", "tau"), minv) <= 1e-9
            np.testing.assert_array_equal(jacobian(f3, "der(q)", "qd"), np.eye(N))
        finally:
            f3.close()


def test_directional_derivatives_equal_central_differences_of_the_fmu(builds, model):
    for q, qd, tau in states(model, 3, seed=12):
        f3 = me_at(builds, q, qd, tau)
        try:
            exact = {k: jacobian(f3, "der(qd)", k) for k in ("q", "qd", "tau")}
            pose = jacobian(f3, "ee_position", "q", 3), jacobian(f3, "ee_rpy", "q", 3)
            for k, x in (("q", q), ("qd", qd), ("tau", tau)):
                fd = np.empty((N, N))
                for j in range(N):
                    h = 1e-6 * max(1.0, abs(x[j]))
                    args = [np.array(a, float) for a in (q, qd, tau)]
                    i = ("q", "qd", "tau").index(k)
                    args[i][j] += h
                    up = qdd_of(f3, *args)
                    args[i][j] -= 2 * h
                    fd[:, j] = (up - qdd_of(f3, *args)) / (2 * h)
                assert _rel(exact[k], fd) <= 1e-6, k
            fd_pose = np.empty((6, N))
            for j in range(N):
                dq = np.zeros(N)
                dq[j] = 1e-6
                up = (qdd_of(f3, q + dq, qd, tau), f3.get("ee_position", 3), f3.get("ee_rpy", 3))
                dn = (qdd_of(f3, q - dq, qd, tau), f3.get("ee_position", 3), f3.get("ee_rpy", 3))
                fd_pose[:, j] = np.concatenate([up[1] - dn[1], up[2] - dn[2]]) / 2e-6
            assert _rel(np.vstack(pose), fd_pose) <= 1e-6
        finally:
            f3.close()


def test_adjoint_is_the_transpose_and_fmi2_gives_the_same_derivatives(builds, model):
    q, qd, tau = states(model, 1, seed=13)[0]
    f3 = me_at(builds, q, qd, tau)
    f2, vr = fmi2_instance(builds, "me")
    try:
        J = np.hstack([jacobian(f3, "der(qd)", k) for k in ("q", "qd", "tau")])
        w = np.random.default_rng(0).normal(size=N)
        adj = f3.fmu.getAdjointDerivative([VR["der(qd)"]], [VR["q"], VR["qd"], VR["tau"]],
                                          list(w), 3 * N)
        np.testing.assert_allclose(adj, J.T @ w, rtol=0, atol=1e-12 * np.abs(J).max())
        f2.setReal([vr[f"tau[{i}]"] for i in range(1, 8)], list(tau))
        f2.enterInitializationMode()
        f2.exitInitializationMode()
        f2.enterContinuousTimeMode()
        f2.setContinuousStates(c_doubles(np.concatenate([q, qd])), 2 * N)
        unknown = [vr[f"der(qd[{i}])"] for i in range(1, 8)]
        known = [vr[f"{k}[{i}]"] for k in ("q", "qd", "tau") for i in range(1, 8)]
        seed = np.random.default_rng(1).normal(size=3 * N)
        d2 = np.array(f2.getDirectionalDerivative(unknown, known, list(seed)))
        np.testing.assert_array_equal(d2, np.array(f3.fmu.getDirectionalDerivative(
            [VR["der(qd)"]], [VR["q"], VR["qd"], VR["tau"]], list(seed), N)))
    finally:
        f3.close()
        f2.freeInstance()


def test_derivative_of_a_parameter_is_refused_with_its_name(builds):
    f3 = Fmu3(builds).init()
    try:
        with pytest.raises(FMICallException):
            f3.fmu.getDirectionalDerivative([VR["der(qd)"]], [VR["step_size"]], [1.0], N)
        assert any("step_size" in m and "not a known" in m for m in f3.messages), f3.messages
    finally:
        f3.close()


# --- FMU state and the hardening, through FMI 3.0 -----------------------------------------------

def test_fmu_state_round_trip_and_corruption_refused(builds):
    f3 = Fmu3(builds).init()
    try:
        for k in range(100):
            f3.fmu.doStep(k * DT, DT)
        blob = f3.fmu.serializeFMUState(f3.fmu.getFMUState())
        for k in range(100, 150):
            f3.fmu.doStep(k * DT, DT)
        later = f3.get("q")
        f3.fmu.setFMUState(f3.fmu.deserializeFMUState(blob))
        for k in range(100, 150):
            f3.fmu.doStep(k * DT, DT)
        assert np.array_equal(f3.get("q"), later)
        bad = bytearray(blob)
        bad[-9] ^= 0x10
        with pytest.raises(FMICallException):
            f3.fmu.deserializeFMUState(bytes(bad))
        assert any("checksum mismatch" in m for m in f3.messages), f3.messages
    finally:
        f3.close()


def test_fmi2_state_is_refused_by_the_fmi3_fmu(builds):
    f2, _ = fmi2_instance(builds)
    f2.enterInitializationMode()
    f2.exitInitializationMode()
    blob2 = f2.serializeFMUstate(f2.getFMUstate())
    f2.terminate()
    f2.freeInstance()
    f3 = Fmu3(builds).init()
    try:
        with pytest.raises(FMICallException):
            f3.fmu.deserializeFMUState(bytes(blob2))
        assert any("not a serialised state of this FMU" in m for m in f3.messages)
    finally:
        f3.close()


@pytest.mark.parametrize("name, value, fragment", [
    ("step_size", 1e-9, "step_size = 1e-09 s must be in [1e-06, 0.1] s"),
    ("tau", [0, 0, np.nan, 0, 0, 0, 0], "fmi3SetFloat64: tau[3] = nan is not finite"),
])
def test_bad_values_refused_with_fmi3_names(builds, name, value, fragment):
    f3 = Fmu3(builds)
    try:
        with pytest.raises(FMICallException):
            f3.fmu.setFloat64([VR[name]], list(np.atleast_1d(value)))
        assert any(fragment in m for m in f3.messages), f3.messages
    finally:
        f3.close()


def test_wrong_value_count_and_inner_element_refused(builds):
    f3 = Fmu3(builds).init()
    try:
        with pytest.raises(FMICallException):
            f3.fmu.getFloat64([VR["q"]], 3)
        with pytest.raises(FMICallException):
            Fmu3(builds).init().fmu.getFloat64([2], 1)  # q[2] is inside the array q
        assert any(re.search(r"nValues = 3, but the value references have 7", m)
                   for m in f3.messages), f3.messages
    finally:
        f3.close()


def test_unbounded_step_returns_error_not_a_hang(builds):
    f3 = Fmu3(builds).init(step_size=1e-6)
    try:
        with pytest.raises(FMICallException):
            f3.fmu.doStep(0.0, 1e3)
        assert any("more than MAX_SUBSTEPS" in m for m in f3.messages), f3.messages
    finally:
        f3.close()


def test_double_free_is_logged_not_a_crash(builds):
    code = f"""
import ctypes
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
md = read_model_description({str(builds[3][0])!r})
f = FMU3Slave(guid=md.guid, unzipDirectory={str(builds[3][1])!r}, modelIdentifier="Cobot7Dynamics",
              instanceName="x")
msgs = []
f.instantiate(logMessage=lambda e, s, c, m: msgs.append(m.decode()))
c = f.component
f.fmi3FreeInstance(c)
f.fmi3FreeInstance(c)
print("already freed" in " ".join(msgs), "survived")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "survived"], proc.stdout
