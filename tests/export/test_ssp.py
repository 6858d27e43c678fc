"""Cobot7Loop.ssp (issue 15, part 3): the archive, its SSD and SSV validated against the SSP
schema by FMPy's reader, the wiring, the parameters of each paper case, and FMPy's own SSP master
(``simulate_ssp``) tracking the path. FMPy's master applies connections one step late and starts
every connector at 0, so its first controller output is computed from joints at 0: a one-step
kick of saturated torque; the bound below is measured (fmu/README.md).
"""
from __future__ import annotations

import zipfile

import numpy as np
import pytest

pytest.importorskip("fmpy")
from fmpy.ssp.ssd import read_ssd  # noqa: E402
from fmpy.ssp.simulation import simulate_ssp  # noqa: E402

from cobot7_env.errors import Cobot7ValueError  # noqa: E402
from cobot7_env.export import ssp  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.motion.cases import CASE_DURATION_S, start_configuration  # noqa: E402

#: FMPy's SSP master: max position error after its start-up kick (measured 8.8 mm at 50 ms, both
#: cases), and from 0.5 s on, when the kick has died out and what is left is the lag of the
#: one-step-late torque (measured 1.4e-5 m; 1.0e-5 m from 1 s on; 3.4e-6 m without the delay).
FMPY_SSP_MAX_M = 1.5e-2
FMPY_SSP_SETTLED_M = 2e-5


@pytest.fixture(scope="module")
def ssps(tmp_path_factory, c_compiler) -> dict:
    tmp = tmp_path_factory.mktemp("ssp")
    return {case: ssp.build_ssp(tmp / f"{case}.ssp", case) for case in ("line", "circle")}


def test_archive_layout(ssps):
    names = sorted(zipfile.ZipFile(ssps["line"]).namelist())
    assert names == ["SystemStructure.ssd", "resources/Cobot7Controller.fmu",
                     "resources/Cobot7Dynamics.fmu", "resources/Cobot7Loop.ssv"]


def test_ssd_validates_and_wires_the_loop(ssps):
    ssd = read_ssd(str(ssps["line"]), validate=True)  # the SSP 1.0 XML schema
    system = ssd.system
    assert {e.name: e.source for e in system.elements} == {
        "Controller": "resources/Cobot7Controller.fmu", "Arm": "resources/Cobot7Dynamics.fmu"}
    wires = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in system.connections}
    assert wires == set(ssp.connections()) and len(wires) == 21
    binding = system.parameterBindings[0]
    assert binding.source == ssp.SSV and binding.parameterValues[0].parameters


@pytest.mark.parametrize("case", ["line", "circle"])
def test_ssv_holds_the_case_and_the_ik_start(ssps, case):
    values = {p.name: float(p.value) for p in
              read_ssd(str(ssps[case])).system.parameterBindings[0].parameterValues[0].parameters}
    q0 = start_configuration(Model.default(), case)
    np.testing.assert_array_equal([values[f"Arm.q0[{i}]"] for i in range(1, 8)], q0)
    assert values["Controller.t_f"] == CASE_DURATION_S[case]
    assert values["Controller.shape"] == (1.0 if case == "circle" else 0.0)


def test_unknown_case_refused_before_building(tmp_path):
    with pytest.raises(Cobot7ValueError, match="case = 'square'"):
        ssp.build_ssp(tmp_path / "x.ssp", "square")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", ["line", "circle"])
def test_fmpy_ssp_master_tracks_within_its_measured_bound(ssps, case):
    params = read_ssd(str(ssps[case])).system.parameterBindings[0].parameterValues[0]
    result = simulate_ssp(str(ssps[case]), stop_time=CASE_DURATION_S[case], step_size=1e-3,
                          parameter_set=params)
    err = result["Controller.position_error"][1:]  # row 0: computed from connectors at 0
    assert err.max() <= FMPY_SSP_MAX_M
    assert err[result["time"][1:] >= 0.5].max() <= FMPY_SSP_SETTLED_M
