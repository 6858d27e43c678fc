"""Open loop and co-simulation around the FMU: inverse-dynamics torques of the Case 2 path held
into the FMU, the paper's controller closed around it (FmuPlant + run_dynamic), and
``run_cosim`` / ``cobot7 cosim``. The FMU is built by tests/export/test_fmu.py's fixture;
without fmpy or a C compiler these tests are skipped.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import simulate_fmu  # noqa: E402

from cobot7_env.model import Model  # noqa: E402

from ..export.test_fmu import DT, Q, TAU, fmu_path  # noqa: E402, F401 (fmu_path: a fixture)

#: Open loop (test_open_loop_*): the inverse-dynamics torques of the Case 2 CLIK path, sampled at
#: 1 ms and held (zero-order hold, as Simulink's "From Workspace" into a fixed-step CS FMU). The
#: arm under gravity is open-loop unstable, so the hold's O(dt) torque error grows (measured:
#: 3.3e-4 rad at 2 s, 2.3e-2 rad at 3 s); feedback removes it (co-simulation: < 1e-5 m).
OPEN_LOOP_TOL_2S_RAD = 1e-3
OPEN_LOOP_TOL_3S_RAD = 5e-2
#: Co-simulation tracking bound, m (fmu/README.md: measured 3.4e-6 m).
COSIM_TOL_M = 1e-4


# --- open loop and co-simulation --------------------------------------------------------------

@pytest.fixture(scope="module")
def case2_kinematic():
    from cobot7_env.experiments.reproduce import run_kinematic

    return run_kinematic(Model.default(), "line")


def test_open_loop_inverse_dynamics_follows_case2_path(fmu_path, case2_kinematic):
    t, q_d, tau = case2_kinematic["t"], case2_kinematic["q"], case2_kinematic["tau"]
    signals = np.zeros(len(t), dtype=[("time", np.float64)] + [(n, np.float64) for n in TAU])
    signals["time"] = t
    for i, n in enumerate(TAU):
        signals[n] = tau[:, i]
    res = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=float(t[-1]),
                       output_interval=DT, input=signals, output=Q,
                       start_values={f"q0[{i + 1}]": q_d[0, i] for i in range(7)})
    q = np.stack([res[n] for n in Q], axis=1)
    assert q.shape == q_d.shape
    dev = np.abs(q - q_d).max(axis=1)
    assert dev[: int(round(2.0 / DT)) + 1].max() <= OPEN_LOOP_TOL_2S_RAD
    assert dev.max() <= OPEN_LOOP_TOL_3S_RAD


@pytest.mark.parametrize("case", ["line", "circle"])
def test_cosim_tracks_case(fmu_path, case):
    from cobot7_env.plants.fmu import FmuPlant
    from cobot7_env.experiments.reproduce import run_dynamic

    with FmuPlant(fmu_path=fmu_path) as plant:
        r = run_dynamic(case, plant, null_space=True)
    err = np.linalg.norm(r["eta"][:, :3] - r["eta_d"][:, :3], axis=1)
    assert err.max() <= COSIM_TOL_M


def test_run_cosim_writes_the_summary(fmu_path, tmp_path):
    """run_cosim (what `cobot7 cosim` runs): both null-space variants around the given FMU,
    summary.json with the FMU's GUID, the tracking error within the co-simulation bound."""
    from cobot7_env.export.fmu import fmu_guid
    from cobot7_env.experiments.cosim import run_cosim

    lines: list[str] = []
    result = run_cosim("line", tmp_path, fmu_path=fmu_path, figures=False, log=lines.append)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["meta"]["plant"] == "fmu"
    assert summary["meta"]["fmu_guid"] == fmu_guid(fmu_path)
    assert summary["meta"]["realtime_factor"] > 0
    dynamic = summary["line"]["dynamic"]
    assert result["max_position_error_m"] == dynamic["max_position_error_m"] <= COSIM_TOL_M
    assert "max_position_error_m_without_null_space" in dynamic
    assert result["out"] == str(tmp_path)
    assert len(lines) == 3  # one line per variant and the summary


def test_cli_cosim_rejects_an_unknown_case(capsys):
    from cobot7_env.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["cosim", "--case", "square"])
    assert exc.value.code == 2
    assert "invalid choice: 'square'" in capsys.readouterr().err


def test_cli_cosim_defaults_write_under_cwd_with_the_cached_fmu(fmu_path, tmp_path, monkeypatch,
                                                                capsys):
    """`cobot7 cosim --case line`: the FMU from the user's cache (copied there: nothing built),
    the results in ./results/cosim_line (figures stubbed: their own tests draw them)."""
    import shutil

    from cobot7_env.cli import main
    from cobot7_env.experiments import cosim
    from cobot7_env.export import fmu as fmu_tools

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cosim.figs, "case_figures", lambda *a, **k: None)
    cached = fmu_tools.cached_fmu_path()
    cached.parent.mkdir(parents=True)
    shutil.copy(fmu_path, cached)
    assert main(["cosim", "--case", "line"]) == 0
    summary = json.loads((tmp_path / "results" / "cosim_line" / "summary.json").read_text())
    assert summary["meta"]["fmu"] == str(cached)
    assert "out: results/cosim_line" in capsys.readouterr().out


def test_cli_cosim_names_a_missing_fmu(tmp_path, capsys):
    from cobot7_env.cli import main

    assert main(["cosim", "--case", "line", "--fmu", str(tmp_path / "none.fmu"),
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 cosim: error: --fmu {tmp_path / 'none.fmu'}: no such FMU file")
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()
