"""The controller FMU ``Cobot7Controller`` (issue 15, part 2): validity (FMPy, fmutool), its
variables against the Python defaults, its outputs against the Python controller (the CLIK
reference of run_kinematic, computed torque of ComputedTorqueController), bad parameters, FMU
states, and the platforms. The closed loop with the dynamics FMU is tested in
tests/experiments/test_cosim_fmus.py.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
from fmpy import read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402

from cobot7_env.experiments.cosim_fmus import Slave  # noqa: E402
from cobot7_env.experiments.reproduce import run_kinematic  # noqa: E402
from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.export import fmu_binaries as fb  # noqa: E402
from cobot7_env.export.fmu_controller import case_parameters, controller_variables  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.motion.control import ComputedTorqueController  # noqa: E402

from ..conftest import random_q  # noqa: E402

N = 7


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory, c_compiler) -> Path:
    return fmu_tools.build_fmu(tmp_path_factory.mktemp("ctl") / "Cobot7Controller.fmu",
                               spec="controller")


def vec(name: str, n: int = N) -> list[str]:
    return [f"{name}[{i}]" for i in range(1, n + 1)]


class Controller:
    """The controller FMU initialised for a case, keeping the log messages."""

    def __init__(self, path: Path, case: str = "line", **extra: float):
        self.s = Slave(path, "ctl")
        self.messages: list[str] = []
        self.params = {**case_parameters(case), **extra}

    def start(self):
        self.s.start(self.params)
        return self

    def get(self, *names: str) -> np.ndarray:
        return np.array(self.s.fmu.getReal(self.s.refs(*names)))

    def set(self, names: list[str], values) -> None:
        self.s.fmu.setReal(self.s.refs(*names), [float(v) for v in values])

    def close(self):
        self.s.close()


def test_validators_are_clean(controller_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(controller_fmu)) == []
    exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or "fmutool"
    proc = subprocess.run([exe, "-input", str(controller_fmu), "-check"], capture_output=True,
                          text=True, timeout=120)
    log = proc.stdout + proc.stderr
    assert "compliant with FMI-2.0" in log and "No semantic error" in log, log


def test_description_is_cs_only_with_direct_feedthrough(controller_fmu):
    md = read_model_description(str(controller_fmu))
    assert md.coSimulation is not None and md.modelExchange is None
    index = {v.name: k + 1 for k, v in enumerate(md.modelVariables)}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps["tau[1]"] == set(vec("q_meas") + vec("qd_meas"))
    assert deps["position_error"] == set(vec("q_meas")) and deps["q_d[1]"] == set()
    starts = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    for name, value in case_parameters("line").items():
        assert starts[name] == value, name  # the defaults are Case 2
    assert len(index) == len(controller_variables())


@pytest.mark.parametrize("case", ["line", "circle"])
def test_reference_equals_run_kinematic(controller_fmu, case):
    """The FMU's joint reference at every sample is the Python CLIK path, to the bit here."""
    kin = run_kinematic(Model.default(), case)
    c = Controller(controller_fmu, case).start()
    try:
        worst = 0.0
        for k in range(len(kin["t"])):
            q_d, qd_d = c.get(*vec("q_d")), c.get(*vec("qd_d"))
            eta = c.get(*vec("eta_d", 6))
            worst = max(worst, np.abs(q_d - kin["q"][k]).max(), np.abs(qd_d - kin["qd"][k]).max(),
                        np.abs(eta - kin["eta_d"][k]).max())
            if k < len(kin["t"]) - 1:
                c.s.fmu.doStep(k * 1e-3, 1e-3)
        assert worst <= 1e-12, worst
        c.s.fmu.doStep((len(kin["t"]) - 1) * 1e-3, 1.0)  # after the path: the end is held
        np.testing.assert_array_equal(c.get(*vec("q_d")), kin["q"][-1])
    finally:
        c.close()


def test_torque_equals_computed_torque_controller_at_random_states(controller_fmu, model):
    kin = run_kinematic(model, "line")
    ctl = ComputedTorqueController(model)
    c = Controller(controller_fmu).start()
    rng = np.random.default_rng(3)
    try:
        for q in random_q(model, 20, seed=3):
            qd = rng.uniform(-1, 1, N)
            c.set(vec("q_meas") + vec("qd_meas"), np.concatenate([q, qd]))
            ctl.set_goal(kin["q"][0], kin["qd"][0], kin["qdd"][0])
            tau_py = ctl.run_controller(q, qd)
            np.testing.assert_allclose(c.get(*vec("tau")), tau_py, rtol=0, atol=1e-9)
            assert c.get("saturated")[0] == float(ctl.saturated)
    finally:
        c.close()


@pytest.mark.parametrize("name, value, fragment", [
    ("shape", 0.5, "shape (0: line, 1: half circle)"),
    ("t_f", 0.0, "t_f (>= 1e-6 s)"),
    ("kp", -1.0, "K, kp, kd (>= 0)"),
    ("step_size", 1e-9, "step_size"),
    ("A[1]", float("nan"), "A[1] = nan is not finite"),
])
def test_bad_parameter_refused_naming_it(controller_fmu, name, value, fragment, capfd):
    c = Controller(controller_fmu)
    try:
        with pytest.raises(FMICallException):
            c.set([name], [value])
    finally:
        c.close()
    assert fragment in capfd.readouterr().out  # FMPy's default logger prints the message


def test_unreachable_path_fails_at_initialisation_with_the_reason(controller_fmu, capfd):
    c = Controller(controller_fmu, "line", **{"A[1]": 3.0})  # 3 m away: out of reach
    try:
        with pytest.raises(FMICallException):
            c.start()
    finally:
        c.close()
    assert "no in-limit IK solution" in capfd.readouterr().out



def test_a_failed_path_fails_again_after_reset_and_corrected_parameters_track(controller_fmu, capfd):
    """The failure is kept with its parameters (an importer retrying the same ones gets the same
    error without another IK), and does not outlive them: corrected parameters plan anew."""
    good = case_parameters("line")
    c = Controller(controller_fmu, "line", **{"A[1]": 3.0})
    fresh = Controller(controller_fmu, "line").start()
    try:
        for _ in range(2):
            with pytest.raises(FMICallException):
                c.start()
            c.s.fmu.reset()
        assert capfd.readouterr().out.count("start configuration (IK) failed (c7 error 34: no in-limit IK") == 2
        c.params["A[1]"] = good["A[1]"]
        c.start()
        names = vec("q_d") + ["position_error"]
        assert np.array_equal(c.get(*names), fresh.get(*names))
    finally:
        c.close()
        fresh.close()

def test_fmu_state_restores_the_outputs_bit_for_bit(controller_fmu):
    c = Controller(controller_fmu).start()
    try:
        for k in range(200):
            c.s.fmu.doStep(k * 1e-3, 1e-3)
        blob = c.s.fmu.serializeFMUstate(c.s.fmu.getFMUstate())
        for k in range(200, 400):
            c.s.fmu.doStep(k * 1e-3, 1e-3)
        later = c.get(*vec("q_d"))
        c.s.fmu.setFMUstate(c.s.fmu.deSerializeFMUstate(blob))
        for k in range(200, 400):
            c.s.fmu.doStep(k * 1e-3, 1e-3)
        np.testing.assert_array_equal(c.get(*vec("q_d")), later)
    finally:
        c.close()


def test_model_exchange_is_refused(controller_fmu):
    from fmpy.fmi2 import FMU2Model
    from fmpy import extract

    md = read_model_description(str(controller_fmu))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(controller_fmu)),
                    modelIdentifier="Cobot7Controller", instanceName="me")
    with pytest.raises(Exception, match="instantiate"):
        fmu.instantiate()


@pytest.mark.slow  # cross-compiles for every platform
def test_controller_builds_for_every_platform(tmp_path):
    pytest.importorskip("ziglang")
    import zipfile

    path = fmu_tools.build_fmu(tmp_path / "c.fmu", spec="controller", platforms="all")
    names = sorted(n for n in zipfile.ZipFile(path).namelist() if n.startswith("binaries/"))
    assert names == sorted(f"binaries/{p.name}/Cobot7Controller{p.suffix}"
                           for p in fb.PLATFORMS.values())


def test_readme_table_is_the_generated_one():
    from cobot7_env.export.fmu_variables import variables_markdown

    readme = (Path(__file__).resolve().parents[2] / "fmu" / "README.md").read_text()
    block = readme.split("<!-- controller variables: generated -->\n")[1]
    block = block.split("<!-- end of controller variables -->")[0]
    assert block == variables_markdown(vs=controller_variables()), (
        "fmu/README.md's controller table differs from variables_markdown(vs="
        "controller_variables()); paste its output between the markers")


def test_deserialised_state_with_an_impossible_parameter_is_refused(controller_fmu, capfd):
    """The hardening of the shared wrapper holds for the controller: a state with a valid
    checksum but shape = 0.5 (no setter accepts it) is refused, naming the field."""
    from .test_fmu_hardening import MD_AT, resigned

    shape_at = MD_AT + 8 * (7 * 5 + 6 + 2 + 3 + 3)  # ModelData: ..., A[3], B[3], shape
    c = Controller(controller_fmu).start()
    try:
        blob = bytes(c.s.fmu.serializeFMUstate(c.s.fmu.getFMUstate()))
        c.s.fmu.setFMUstate(c.s.fmu.deSerializeFMUstate(resigned(blob, shape_at, "d", 0.0)))
        with pytest.raises(FMICallException):
            c.s.fmu.deSerializeFMUstate(resigned(blob, shape_at, "d", 0.5))
    finally:
        c.close()
    assert "model data is invalid: shape (0: line, 1: half circle)" in capfd.readouterr().out


@pytest.mark.slow  # two whole loops, FMI 2 and FMI 3
def test_fmi3_loop_equals_the_fmi2_loop_to_the_bit(controller_fmu, tmp_path, model):
    """Both FMUs as FMI 3.0 (arrays) through FMPy's FMU3Slave, the same master as run_loop:
    the same joints, torques and errors as the two FMI 2.0 FMUs."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    from cobot7_env.experiments.cosim_fmus import run_loop
    from cobot7_env.motion.cases import start_configuration

    paths = {name: fmu_tools.build_fmu(tmp_path / f"{name}3.fmu", spec=name, fmi_version=3)
             for name in ("controller", "dynamics")}
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(paths["controller"])) == []
    slaves = {}
    for name, path in paths.items():
        md = read_model_description(str(path))
        f = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate()
        slaves[name] = (f, {v.name: v.valueReference for v in md.modelVariables})
    (ctl, cv), (arm, av) = slaves["controller"], slaves["dynamics"]
    arrays: dict[str, list[float]] = {}
    for name, value in case_parameters("line").items():  # whole arrays: A[1..3] -> A
        arrays.setdefault(name.partition("[")[0], []).append(value)
    for base, values in arrays.items():
        ctl.setFloat64([cv[base]], values)
    arm.setFloat64([av["q0"]], list(start_configuration(model, "line")))
    for f in (ctl, arm):
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
    n, errors = 3001, []
    for k in range(n):
        x = arm.getFloat64([av["q"], av["qd"]], 14)
        ctl.setFloat64([cv["q_meas"], cv["qd_meas"]], x)
        errors.append(ctl.getFloat64([cv["position_error"]], 1)[0])
        if k < n - 1:
            arm.setFloat64([av["tau"]], ctl.getFloat64([cv["tau"]], 7))
            arm.doStep(k * 1e-3, 1e-3)
            ctl.doStep(k * 1e-3, 1e-3)
    q3 = np.array(arm.getFloat64([av["q"]], 7))
    for f in (ctl, arm):
        f.terminate()
        f.freeInstance()
    run = run_loop("line", controller_fmu, fmu_tools.build_fmu(tmp_path / "d2.fmu"), True, model)
    np.testing.assert_array_equal(q3, run["q"][-1])
    err2 = np.linalg.norm(run["eta"][:, :3] - run["eta_d"][:, :3], axis=1).max()
    assert max(errors) == pytest.approx(err2, abs=1e-15)


def test_the_final_time_is_bounded_where_python_gives_it():
    from cobot7_env.errors import Cobot7ValueError
    from cobot7_env.export.fmu_controller import CONTROLLER, case_parameters, check_t_f
    from cobot7_env.model.spec import MAX_CASE_DURATION_S

    assert check_t_f(MAX_CASE_DURATION_S) == MAX_CASE_DURATION_S and case_parameters("line")["t_f"] == 3.0
    with pytest.raises(Cobot7ValueError, match=r"t_f = 1000000000.0 s: the controller's reference would hold "
                                               r"10\^12 samples at step_size = 0.001 s"):
        check_t_f(1e9)
    (t_f,) = [v for v in CONTROLLER.variables() if v.name == "t_f"]
    assert (t_f.min, t_f.max) == (1e-6, MAX_CASE_DURATION_S)  # the modelDescription's range
