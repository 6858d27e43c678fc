"""Misuse of the FMU Cobot7Dynamics (issue 14, hardening): bounded step size and substeps,
validated and checksummed FMU states, errors that terminate the instance, divergence reported by
the step, NaN guards that survive -ffast-math, a harmless double free, and the small ones.

A separate module from tests/export/test_fmu.py (which would pass ~900 lines with these); it
uses that module's fixtures. Whatever could hang or crash the host runs in a subprocess with a
timeout (the C host fmu/tests_c/run_fmu.c, or a Python child through FMPy).
"""
from __future__ import annotations

import ctypes
import re
import shutil
import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from .test_fmu import (DT, QD, Instance, Q, _raw_call, fmu_path, md,  # noqa: F401
                       run_fmu_exe, unzipped, vr)

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from cobot7_env import __version__  # noqa: E402
from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.export.fmu_variables import (MAX_SUBSTEPS, RUNAWAY_Q, RUNAWAY_QD,  # noqa: E402
                                             STEP_SIZE_MAX, STEP_SIZE_MIN)

# The serialised state: SerialHeader (fmi2Functions.c), then the InstanceState bytes (model.h).
HEADER = 88            # magic[8], token[64], stateSize, interfaceType, checksum (u64)
CHECKSUM_AT = 80
STATE_AT, TIME_AT, NSTEPS_AT = 0, 8, 32
MD_AT = 48             # ModelData: q[7], qd[7], qdd[7], tau[7], ee[6], q0[7], qd0[7], ...
Q_AT, QD_AT = MD_AT, MD_AT + 56
PAYLOAD_MASS_AT = MD_AT + 8 * (7 * 6 + 6)
DAMPING_AT = PAYLOAD_MASS_AT + 8 * 4
STEP_SIZE_AT = DAMPING_AT + 8 * 10
# then limit_stops, q_min[7], q_max[7], stop_indicator[14], gear_ratio[7], rotor_inertia[7], gear_viscous[7]
GEAR_COULOMB_AT = STEP_SIZE_AT + 8 * (1 + 1 + 7 + 7 + 14 + 7 * 3)


def fnv1a(data: bytes) -> int:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def resigned(serialized: bytes, at: int, fmt: str, value) -> bytes:
    """serialized with the body field at ``at`` set to value, checksum recomputed (a state that
    is well-formed bytes but not one the setters could make)."""
    data = bytearray(serialized)
    struct.pack_into("<" + fmt, data, HEADER + at, value)
    struct.pack_into("<Q", data, CHECKSUM_AT, fnv1a(bytes(data[HEADER:])))
    return bytes(data)


@pytest.fixture
def cs(unzipped, md):  # noqa: F811 (the fixtures imported above)
    inst = Instance(unzipped, md)
    yield inst
    inst.close()


def run_child(code: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run FMPy code in a child Python: a hang is a timeout, a crash a signal, not pytest's."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout)


# --- 1. step size and substeps ---------------------------------------------------------------

def test_step_size_range_is_in_the_model_description(md):  # noqa: F811
    v = next(v for v in md.modelVariables if v.name == "step_size")
    assert (float(v.min), float(v.max)) == (STEP_SIZE_MIN, STEP_SIZE_MAX)
    config = fmu_tools.generate()["config.h"]
    assert f"#define MAX_SUBSTEPS {MAX_SUBSTEPS}" in config


def test_c_host_misuse_cases_return_error_without_hanging(run_fmu_exe, unzipped, vr):  # noqa: F811
    assert vr["step_size"] == 70  # run_fmu.c hard-codes it
    proc = subprocess.run([str(run_fmu_exe), str(unzipped), "--misuse"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    assert out["misuse_set_step_size_1e-300"] == "3"
    assert out["misuse_set_step_size_1e-09"] == "3"
    assert out["misuse_dostep_after_step_size_1e-300"] == "3"  # terminated, never hangs
    assert out["misuse_long_step"] == "3"
    assert out["misuse_time_does_not_advance"] == "3"
    assert out["misuse_double_free"] == "survived"
    assert "more than MAX_SUBSTEPS" in proc.stderr
    assert "already freed" in proc.stderr


@pytest.mark.parametrize("h, start, step, message", [
    (1e-6, 0.0, 1e3, r"needs 1e\+09 RK4 steps .* more than MAX_SUBSTEPS = 100000"),
    (1e-3, 1e20, 1.0, r"time no longer advances"),
])
def test_unbounded_step_through_fmpy_returns_error(fmu_path, h, start, step, message):  # noqa: F811
    proc = run_child(f"""
        import fmpy
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave
        md = fmpy.read_model_description({str(fmu_path)!r})
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract({str(fmu_path)!r}),
                        modelIdentifier="Cobot7Dynamics", instanceName="child")
        fmu.instantiate(loggingOn=False)
        fmu.setReal([vr["step_size"]], [{h!r}])
        fmu.setupExperiment(startTime={start!r})
        fmu.enterInitializationMode(); fmu.exitInitializationMode()
        try:
            fmu.doStep({start!r}, {step!r})
            print("OK")
        except FMICallException as e:
            print("ERROR", e)
        fmu.freeInstance()
    """)
    assert proc.returncode == 0, proc.stderr
    assert re.search(r"^ERROR fmi2DoStep failed with status 3", proc.stdout, re.M), proc.stdout
    assert re.search(message, proc.stdout + proc.stderr), proc.stdout + proc.stderr


def test_smallest_step_size_still_steps(cs, vr):  # noqa: F811
    cs.init(vr, {"step_size": STEP_SIZE_MIN})
    cs.fmu.doStep(0.0, DT)  # 1000 substeps
    assert cs.fmu.getReal([vr["time"]]) == [DT]


# --- 2. FMU states: validated and checksummed ------------------------------------------------

def _stepped_state(cs, vr):
    cs.init(vr)
    for k in range(5):
        cs.fmu.doStep(k * DT, DT)
    state = cs.fmu.getFMUstate()
    return state, cs.fmu.serializeFMUstate(state)


@pytest.mark.parametrize("at, fmt, value, message", [
    (STEP_SIZE_AT, "d", 0.0, "step_size"),
    (STEP_SIZE_AT, "d", 1e-300, "step_size"),
    (STEP_SIZE_AT, "d", float("nan"), "step_size"),
    (Q_AT + 8, "d", float("nan"), "q, qd"),
    (QD_AT, "d", 1e30, "q, qd"),
    (PAYLOAD_MASS_AT, "d", -1.0, "payload_mass"),
    (DAMPING_AT + 8 * 3, "d", -0.5, "damping"),
    # a finite gear_coulomb[2] whose slope gear_coulomb / coulomb_velocity (0.01) overflows
    (GEAR_COULOMB_AT + 8, "d", 1e307, r"the drives \(an armature, damping sum or Coulomb slope not finite\)"),
    (STATE_AT, "i", 0, "model state"),
    (STATE_AT, "i", 3, "model state"),
    (STATE_AT, "i", 1 << 3, "other interface"),  # EventMode in a CS instance
    (NSTEPS_AT, "q", -1, "nSteps"),
    (TIME_AT, "d", 0.5, "anchorTime \\+ nSteps"),
], ids=lambda x: str(x))
def test_deserialize_refuses_an_invalid_state(cs, vr, at, fmt, value, message):
    state, serialized = _stepped_state(cs, vr)
    with pytest.raises(FMICallException):
        cs.fmu.deSerializeFMUstate(resigned(serialized, at, fmt, value))
    assert any("fmi2DeSerializeFMUstate" in m and re.search(message, m) for m in cs.messages), \
        cs.messages
    cs.fmu.setFMUstate(state)  # the instance is usable again from a good state
    cs.fmu.doStep(5 * DT, DT)
    assert np.all(np.isfinite(cs.fmu.getReal([vr[n] for n in Q + QD])))
    cs.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name, at, value, rule", [
    ("payload_mass", PAYLOAD_MASS_AT, -1.0, "payload_mass = -1 kg must be >= 0."),
    ("damping[4]", DAMPING_AT + 8 * 3, -0.5, "damping[4] = -0.5 N.m.s/rad must be >= 0."),
    ("step_size", STEP_SIZE_AT, 1e-300, "step_size = 1e-300 s must be in [1e-06, 0.1] s."),
    ("step_size", STEP_SIZE_AT, float("nan"), "step_size = nan is not finite (value reference 70)."),
], ids=lambda x: str(x))
def test_setter_and_deserialize_refuse_a_parameter_by_the_same_rule(cs, vr, name, at, value, rule):
    """model.c writes each parameter's rule once: the setter's message and a deserialised
    state's are the same words."""
    state, serialized = _stepped_state(cs, vr)
    cs.messages.clear()
    with pytest.raises(FMICallException):
        cs.fmu.deSerializeFMUstate(resigned(serialized, at, "d", value))
    assert [m for m in cs.messages if "model data is invalid" in m] == [
        f"fmi2DeSerializeFMUstate: the state's model data is invalid: {rule}"]
    cs.fmu.freeFMUstate(state)
    cs.fmu.reset()
    cs.messages.clear()
    with pytest.raises(FMICallException):
        cs.fmu.setReal([vr[name]], [value])
    assert [m for m in cs.messages if rule in m] == [f"fmi2SetReal: {rule}"]
    cs.fmu.reset()


def test_resigned_unchanged_state_is_accepted(cs, vr):
    state, serialized = _stepped_state(cs, vr)
    restored = cs.fmu.deSerializeFMUstate(resigned(serialized, STEP_SIZE_AT, "d", DT))
    assert cs.fmu.serializeFMUstate(restored) == serialized
    cs.fmu.freeFMUstate(restored)
    cs.fmu.freeFMUstate(state)


def test_every_single_bit_flip_is_refused(cs, vr):
    state, serialized = _stepped_state(cs, vr)
    assert len(serialized) > HEADER + STEP_SIZE_AT
    refused = 0
    for bit in range(8 * len(serialized)):  # every bit of header and body
        data = bytearray(serialized)
        data[bit // 8] ^= 1 << (bit % 8)
        try:
            cs.fmu.deSerializeFMUstate(bytes(data))
        except FMICallException:
            refused += 1
    assert refused == 8 * len(serialized)
    assert any("checksum mismatch" in m for m in cs.messages)
    cs.fmu.setFMUstate(state)
    cs.fmu.doStep(5 * DT, DT)
    cs.fmu.freeFMUstate(state)


# --- 3. errors terminate the instance --------------------------------------------------------

@pytest.mark.parametrize("case", ["getReal NULL", "unknown log category"])
def test_error_terminates_the_instance(cs, vr, case):
    cs.init(vr)
    cs.fmu.doStep(0.0, DT)
    with pytest.raises(FMICallException):
        if case == "getReal NULL":
            _raw_call(cs.fmu, "fmi2GetReal", None, ctypes.c_size_t(1), None)
        else:
            cs.fmu.setDebugLogging(True, ["noSuchCategory"])
    with pytest.raises(FMICallException):  # terminated: no more steps
        cs.fmu.doStep(DT, DT)
    assert any("illegal call sequence: not allowed in state Terminated" in m
               for m in cs.messages), cs.messages
    assert np.all(np.isfinite(cs.fmu.getReal([vr[n] for n in Q])))  # values can still be read
    cs.fmu.reset()
    cs.init(vr)
    cs.fmu.doStep(0.0, DT)


def test_out_of_order_call_leaves_the_instance_as_it_was(cs, vr):
    cs.init(vr)
    with pytest.raises(FMICallException):
        cs.fmu.setupExperiment(startTime=0.0)  # refused: illegal call sequence
    cs.fmu.doStep(0.0, DT)


# --- 4. divergence is reported by the step ---------------------------------------------------

# an overflow, and a finite torque that drives the wrist past the runaway speed (a damping of 3 on
# joint 7 diverged here too while the solver took the damping explicitly: it is split off now)
@pytest.mark.parametrize("start", [{"tau[2]": 1e308}, {"tau[7]": 1e4}],
                         ids=["tau 1e308", "tau 1e4 on the wrist"])
def test_divergence_is_an_error_of_the_step(cs, vr, start):
    inputs = {k: v for k, v in start.items() if k.startswith("tau")}
    cs.init(vr, {k: v for k, v in start.items() if not k.startswith("tau")})
    for name, value in inputs.items():
        cs.fmu.setReal([vr[name]], [value])
    out = [vr[n] for n in Q + QD]
    for k in range(20000):
        try:
            cs.fmu.doStep(k * DT, DT)
        except FMICallException:
            break
        x = np.array(cs.fmu.getReal(out))  # every OK step is within the runaway bounds
        assert np.all(np.abs(x[:7]) <= RUNAWAY_Q) and np.all(np.abs(x[7:]) <= RUNAWAY_QD), k
    else:
        pytest.fail("no divergence")
    msg = [m for m in cs.messages if "diverged" in m]
    assert msg and msg[0].startswith("fmi2DoStep: the solution diverged in the RK4 step from "
                                     f"t = {k * DT:.9g} s"), cs.messages
    assert re.search(r"(q|qd)\[\d\] = \S+ is (not finite|beyond the runaway bound)", msg[0])
    assert not any("fmi2SetContinuousStates" in m for m in cs.messages), cs.messages
    assert np.all(np.isfinite(cs.fmu.getReal(out)))  # the last good states, never NaN


# --- 5. -ffast-math keeps the NaN guards -----------------------------------------------------

@pytest.fixture(scope="module")
def fast_math_dir(unzipped, tmp_path_factory):  # noqa: F811
    out = tmp_path_factory.mktemp("fast_math")
    shutil.copytree(unzipped, out, dirs_exist_ok=True)
    lib = next((out / "binaries").glob("*/Cobot7Dynamics.*"))
    src = out / "sources"
    cc = fmu_tools.find_c_compiler()
    # Compile with -ffast-math (what folds naive NaN tests away), but link without it: gcc then
    # adds crtfastmath.o, which sets flush-to-zero for the whole process on load and would break
    # every later floating-point test in this pytest process.
    objects = []
    for f in fmu_tools.C_SOURCES:
        obj = out / f"{f}.o"
        subprocess.run([cc, "-std=c99", "-O2", "-ffast-math", "-fPIC", "-fvisibility=hidden", "-c",
                        "-I", str(src), "-I", str(fmu_tools.fmi_headers_dir()), str(src / f), "-o", str(obj)],
                       check=True, capture_output=True)
        objects.append(str(obj))
    subprocess.run([cc, "-shared", *objects, "-o", str(lib), "-lm"], check=True, capture_output=True)
    return out


@pytest.mark.slow  # its own -ffast-math build (about 4 s): out of the fast lane
@pytest.mark.parametrize("name, value", [("tau[3]", float("nan")), ("tau[1]", float("inf")),
                                         ("gravity[3]", float("nan"))])
def test_fast_math_build_still_refuses_nan(fast_math_dir, md, vr, name, value):  # noqa: F811
    inst = Instance(fast_math_dir, md)
    try:
        assert np.float64(5e-324) * 1.0 != 0.0  # loading it left subnormals alone (no flush-to-zero)
        inst.init(vr)
        inst.fmu.doStep(0.0, DT)
        with pytest.raises(FMICallException):
            inst.fmu.setReal([vr[name]], [value])
        assert any("is not finite" in m for m in inst.messages), inst.messages
    finally:
        inst.close()


def test_fast_math_build_still_reports_divergence(fast_math_dir, md, vr):  # noqa: F811
    inst = Instance(fast_math_dir, md)
    try:
        inst.init(vr)
        inst.fmu.setReal([vr["tau[2]"]], [1e308])
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, DT)
        assert any("diverged" in m for m in inst.messages), inst.messages
    finally:
        inst.close()


# --- 6. double free --------------------------------------------------------------------------

def test_double_free_through_fmpy_is_logged_and_harmless(fmu_path):  # noqa: F811
    proc = run_child(f"""
        import ctypes, fmpy
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                               fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)
        md = fmpy.read_model_description({str(fmu_path)!r})
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract({str(fmu_path)!r}),
                        modelIdentifier="Cobot7Dynamics", instanceName="child")
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda c, n, s, cat, m: print("LOG", m.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        fmu.instantiate(callbacks=cb)
        other = FMU2Slave(guid=md.guid, unzipDirectory=fmu.unzipDirectory,
                          modelIdentifier="Cobot7Dynamics", instanceName="other")
        other.instantiate(callbacks=cb)
        free = fmu.dll.fmi2FreeInstance
        free.argtypes = [ctypes.c_void_p]
        free(fmu.component)
        free(fmu.component)
        other.setupExperiment(startTime=0.0)  # the other instance is untouched
        other.enterInitializationMode(); other.exitInitializationMode()
        other.doStep(0.0, 1e-3)
        other.freeInstance()
        print("survived")
    """)
    assert proc.returncode == 0, proc.stderr
    assert "already freed" in proc.stdout and "survived" in proc.stdout, proc.stdout


# --- 7. small ones ---------------------------------------------------------------------------

def test_empty_instance_name_is_logged(unzipped, md):  # noqa: F811
    messages = []
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Cobot7Dynamics",
                    instanceName="")
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda c, n, s, cat, m: messages.append(m.decode()))
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=cb)
    fmu.freeLibrary()
    assert any("instanceName is empty" in m for m in messages), messages


def test_generation_tool_carries_the_package_version(md):  # noqa: F811
    assert md.generationTool == f"cobot7_env.export.fmu {__version__}"
