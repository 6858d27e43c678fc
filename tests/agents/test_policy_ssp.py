"""``cobot7 fmu ssp --policy RUN [--mismatch]`` (issue 26 item 3): the SSP 1.0 of the policy
FMU's loop around the dynamics FMU. FMPy's reader validates it against the SSP schema; the
wiring is the paper's loop's (the element ``Controller``, its FMU ``Cobot7Policy.fmu``); the SSV
holds the case, the arm's IK start and, with ``--mismatch``, the agents' payload and friction;
and the no-Python host of the paper's SSP (fmu/tests_c/run_loop.c) runs it to FMPy's loop
(``run_policy_loop``, the same FMUs and parameters) bit for bit."""
from __future__ import annotations

import zipfile

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("stable_baselines3")

from fmpy.ssp.ssd import read_ssd

from cobot7_env.cli import main
from cobot7_env.experiments.cosim_fmus import arm_parameters
from cobot7_env.experiments.cosim_policy import run_policy_loop
from cobot7_env.export import ssp
from cobot7_env.model.params import Model
from cobot7_env.motion.cases import start_configuration

from ..experiments.test_cosim_compare import MISMATCH, residual_run  # noqa: F401 (a fixture)
from ..export.test_ssp_host import host, parse, run_host  # noqa: F401 (a fixture)


@pytest.fixture(scope="module")
def policy_ssps(residual_run, tmp_path_factory):  # noqa: F811 (the imported fixture)
    """{(case, mismatch): the SSP unzipped, its two FMUs unzipped to resources/<name>/}."""
    out = {}
    for case, mismatch in (("line", True), ("circle", False)):
        root = tmp_path_factory.mktemp(f"policy_ssp_{case}")
        argv = ["fmu", "ssp", "--policy", str(residual_run[0]), "--case", case, "--out", str(root / "loop.ssp")]
        assert main(argv + (["--mismatch"] if mismatch else [])) == 0
        folder = root / "unzipped"
        with zipfile.ZipFile(root / "loop.ssp") as zf:
            zf.extractall(folder)
        system = {"ssp": root / "loop.ssp", "ssd": folder / "SystemStructure.ssd", "ssv": folder / ssp.SSV}
        for name, fmu in (("Controller", "Cobot7Policy"), ("Arm", "Cobot7Dynamics")):
            system[name + "_fmu"] = folder / "resources" / f"{fmu}.fmu"
            with zipfile.ZipFile(system[name + "_fmu"]) as zf:
                zf.extractall(folder / "resources" / fmu)
            system[name] = folder / "resources" / fmu
        out[case, mismatch] = system
    return out


@pytest.mark.slow  # builds two policy FMUs
@pytest.mark.parametrize("case, mismatch", [("line", True), ("circle", False)])
def test_the_policy_ssp_validates_and_holds_the_case(policy_ssps, case, mismatch):
    system = read_ssd(str(policy_ssps[case, mismatch]["ssp"]), validate=True).system  # the SSP 1.0 schema
    assert {e.name: e.source for e in system.elements} == {
        "Controller": "resources/Cobot7Policy.fmu", "Arm": "resources/Cobot7Dynamics.fmu"}
    assert {(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in system.connections} == set(ssp.connections())
    values = {p.name: float(p.value) for p in system.parameterBindings[0].parameterValues[0].parameters}
    assert values.pop("Controller.case") == {"line": 0.0, "circle": 1.0}[case]
    q0 = start_configuration(Model.default(), case)
    assert [values.pop(f"Arm.q0[{i}]") for i in range(1, 8)] == q0.tolist()
    expected = {f"Arm.{k}": v for k, v in arm_parameters(MISMATCH, Model.default()).items()} if mismatch else {}
    assert values == expected


@pytest.mark.slow
def test_the_c_host_runs_the_policy_ssp_as_fmpy_does(policy_ssps, host):  # noqa: F811 (the imported fixture)
    system = policy_ssps["line", True]
    proc = run_host(host, system)
    assert proc.returncode == 0, proc.stderr
    got = parse(proc.stdout)
    loop = run_policy_loop("line", system["Controller_fmu"], system["Arm_fmu"],
                           arm_params=arm_parameters(MISMATCH, Model.default()))
    assert int(got["samples"]) == len(loop["position_error"]) == 3001
    assert float(got["max_position_error"]) == loop["position_error"].max()
    assert [float(got[f"q{i}"]) for i in range(1, 8)] == loop["q"][-1].tolist()
    assert got["saturated_ticks"] == "none" and got["repeats_identical"] == "yes"
    assert np.isfinite(loop["q"]).all()


def test_policy_ssp_without_the_run_is_one_line(tmp_path, capsys):
    assert main(["fmu", "ssp", "--policy", str(tmp_path / "no_run"), "--out", str(tmp_path / "x.ssp")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cobot7 fmu: error: ") and "no_run" in err[0], err
    assert not (tmp_path / "x.ssp").exists()
