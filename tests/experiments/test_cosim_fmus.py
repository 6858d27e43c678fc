"""``cobot7 cosim --fmus`` (issue 15, part 3): the controller FMU closed around the dynamics FMU
by a fixed-step master (controller, then plant, no delay) tracks both paper cases with the same
errors as ``cobot7 cosim`` (the Python controller around the dynamics FMU), within 1e-9 m.
"""
from __future__ import annotations

import json

import pytest

pytest.importorskip("fmpy")

from cobot7_env.cli import main  # noqa: E402
from cobot7_env.experiments.cosim import run_cosim  # noqa: E402
from cobot7_env.experiments.cosim_fmus import run_cosim_fmus  # noqa: E402
from cobot7_env.export import fmu as fmu_tools  # noqa: E402

from ..export.test_fmu import fmu_path  # noqa: E402, F401 (a fixture)
from ..export.test_fmu_controller import controller_fmu  # noqa: E402, F401 (a fixture)


@pytest.mark.parametrize("case", ["line", "circle"])
@pytest.mark.slow  # a paper case co-simulated whole
def test_two_fmus_track_as_the_python_controller_does(fmu_path, controller_fmu, case, tmp_path):
    fmus = run_cosim_fmus(case, tmp_path / "fmus", controller_fmu=controller_fmu,
                          fmu_path=fmu_path, log=lambda *a: None)
    python = run_cosim(case, tmp_path / "py", fmu_path=fmu_path, figures=False,
                       log=lambda *a: None)
    assert fmus["max_position_error_m"] <= 1e-4  # the paper's dynamic claim
    assert abs(fmus["max_position_error_m"] - python["max_position_error_m"]) <= 1e-9
    a = json.loads((tmp_path / "fmus" / "summary.json").read_text())[case]["dynamic"]
    b = json.loads((tmp_path / "py" / "summary.json").read_text())[case]["dynamic"]
    assert set(a) == set(b)
    for key in ("max_position_error_m_without_null_space", "rms_position_error_m",
                "min_limit_margin", "saturated_ticks"):
        assert a[key] == pytest.approx(b[key], abs=1e-9), key


def test_cli_cosim_fmus_writes_the_summary(fmu_path, controller_fmu, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["cosim", "--fmus", "--case", "line", "--out", str(out), "--fmu", str(fmu_path),
                 "--controller-fmu", str(controller_fmu)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meta"]["controller"] == "fmu" and summary["line"]["dynamic"]
    assert "max_position_error_m: " in capsys.readouterr().out


def test_cli_controller_fmu_without_fmus_is_one_line(tmp_path, capsys):
    assert main(["cosim", "--case", "line", "--controller-fmu", str(tmp_path / "x.fmu")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cobot7 cosim: error: --controller-fmu: needs --fmus (without it the "
                   "controller is Python)"]
    assert fmu_tools.SPECS["controller"].identifier == "Cobot7Controller"
