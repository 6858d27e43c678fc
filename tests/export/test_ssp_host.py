"""The no-Python host of Cobot7Loop.ssp, fmu/tests_c/run_loop.c: both FMUs of the SSP loaded with
dlopen, the case's parameters read from the SSP's .ssv, the loop of ``run_loop`` (cosim_fmus.py)
run in C. It must track both paper cases within the paper's bound, give exactly run_loop's
results (same loop, same FMUs), pass on an FMU's refusal of a parameter (exit 1, the FMU's
message on stderr) and refuse what it cannot use (exit 2).

The SSP of each case is built once per module (both FMUs compiled); without a C compiler every
test here is skipped with the builder's message.
"""
from __future__ import annotations

import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")

from cobot7_env.export import fmu_binaries as fb  # noqa: E402
from cobot7_env.export import ssp  # noqa: E402
from cobot7_env.model.spec import SPEC  # noqa: E402
from cobot7_env.motion.cases import CASE_DURATION_S, CASES  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RUN_LOOP_C = ROOT / "fmu" / "tests_c" / "run_loop.c"
PAPER_BOUND_M = 1e-5
TIMEOUT_S = 120


@pytest.fixture(scope="module")
def host(tmp_path_factory, c_compiler) -> Path:
    exe = tmp_path_factory.mktemp("run_loop") / "run_loop"
    proc = subprocess.run([c_compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
                           str(fb.fmi_headers_dir()), str(RUN_LOOP_C), "-o", str(exe), "-ldl"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


@pytest.fixture(scope="module")
def systems(host, tmp_path_factory) -> dict[str, dict[str, Path]]:
    """Per case: the SSP, unzipped, with its two FMUs unzipped to resources/<name>/."""
    out = {}
    for case in CASES:
        root = tmp_path_factory.mktemp(f"ssp_{case}")
        path = ssp.build_ssp(root / ssp.SSP_NAME, case=case)
        folder = root / "unzipped"
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
        dirs = {}
        for name, spec in ssp.COMPONENTS.items():
            fmu = folder / "resources" / spec.file_name
            dirs[name] = folder / "resources" / spec.identifier
            with zipfile.ZipFile(fmu) as zf:
                zf.extractall(dirs[name])
            dirs[name + "_fmu"] = fmu
        out[case] = {**dirs, "ssd": folder / "SystemStructure.ssd", "ssv": folder / ssp.SSV}
    return out


def run_host(host: Path, system: dict[str, Path], *args: str, ssv: Path | None = None,
             default_args: bool = True) -> subprocess.CompletedProcess:
    cmd = [str(host), str(system["Controller"]), str(system["Arm"]), str(ssv or system["ssv"])]
    if default_args:
        cmd += ["--ssd", str(system["ssd"]), "--repeats", "3"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=TIMEOUT_S)


def parse(stdout: str) -> dict[str, str]:
    return dict(line.split(" ", 1) for line in stdout.splitlines())


@pytest.fixture(scope="module")
def host_runs(host, systems) -> dict[str, dict[str, str]]:
    out = {}
    for case, system in systems.items():
        proc = run_host(host, system)
        assert proc.returncode == 0, proc.stderr
        out[case] = parse(proc.stdout)
    return out


@pytest.fixture(scope="module")
def fmpy_runs(systems) -> dict[str, dict]:
    from cobot7_env.experiments.cosim_fmus import run_loop

    return {case: run_loop(case, s["Controller_fmu"], s["Arm_fmu"]) for case, s in systems.items()}


def final_q(values: dict[str, str]) -> np.ndarray:
    return np.array([float(values[f"q{i}"]) for i in range(1, 8)])


# --- the loop ------------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES)
@pytest.mark.slow  # both paper cases co-simulated whole
def test_host_tracks_the_paper_cases_within_the_bound(host_runs, case):
    v = host_runs[case]
    n = int(round(CASE_DURATION_S[case] / SPEC.dt)) + 1
    assert v["status"] == "ok"
    assert v["parameter_set"] == case
    assert int(v["parameters"]) == len(ssp.parameters(case))
    assert float(v["stop_time"]) == CASE_DURATION_S[case]  # from the SSD's DefaultExperiment
    assert float(v["step_size"]) == SPEC.dt
    assert (int(v["samples"]), int(v["steps"])) == (n, n - 1)
    assert v["repeats_identical"] == "yes"
    assert 0.0 < float(v["max_position_error"]) <= PAPER_BOUND_M
    assert float(v["us_per_tick"]) > 0.0


@pytest.mark.parametrize("case", CASES)
@pytest.mark.slow  # both paper cases co-simulated whole, by the host and by FMPy
def test_host_gives_run_loops_results(host_runs, fmpy_runs, case):
    v, run = host_runs[case], fmpy_runs[case]
    error = np.linalg.norm(run["eta"][:, :3] - run["eta_d"][:, :3], axis=1)
    assert abs(float(v["max_position_error"]) - float(error.max())) <= 1e-12
    np.testing.assert_allclose(final_q(v), run["q"][-1], rtol=0.0, atol=1e-12)
    qd = np.array([float(v[f"qd{i}"]) for i in range(1, 8)])
    np.testing.assert_allclose(qd, run["qd"][-1], rtol=0.0, atol=1e-12)
    assert int(v["saturated_ticks"]) == run["saturated_ticks"]


def test_stop_time_argument_overrides_the_ssd(host, systems):
    proc = run_host(host, systems["line"], "--stop-time", "0.5")
    assert proc.returncode == 0, proc.stderr
    v = parse(proc.stdout)
    assert (float(v["stop_time"]), int(v["samples"])) == (0.5, 501)
    proc = run_host(host, systems["line"], "--stop-time", "0.5", "--repeats", "1",
                    default_args=False)
    assert proc.returncode == 0, proc.stderr
    assert parse(proc.stdout)["max_position_error"] == v["max_position_error"]


# --- errors --------------------------------------------------------------------------------

def edited_ssv(system: dict[str, Path], tmp_path: Path, pattern: str, replacement: str) -> Path:
    text, n = re.subn(pattern, replacement, system["ssv"].read_text(encoding="utf-8"), count=1)
    assert n == 1, pattern
    out = tmp_path / "edited.ssv"
    out.write_text(text, encoding="utf-8")
    return out


def test_a_parameter_the_fmu_refuses_exits_1_with_its_message(host, systems, tmp_path):
    ssv = edited_ssv(systems["line"], tmp_path,
                     r'(<ssv:Parameter name="Controller\.shape">\s*<ssv:Real value=")0\.0"',
                     r'\g<1>0.5"')
    proc = run_host(host, systems["line"], ssv=ssv)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "shape = 0.5 refused" in proc.stderr  # the controller FMU's own message
    assert "fmi2SetReal(shape = 0.5) (parameter Controller.shape)" in proc.stderr
    assert "status ok" not in proc.stdout


def test_a_missing_binary_exits_1(host, systems, tmp_path):
    import shutil

    arm = tmp_path / "arm"
    shutil.copytree(systems["line"]["Arm"], arm)
    shutil.rmtree(arm / "binaries")
    proc = subprocess.run([str(host), str(systems["line"]["Controller"]), str(arm),
                           str(systems["line"]["ssv"]), "--stop-time", "0.01"],
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 1
    assert "Arm: loading" in proc.stderr


@pytest.mark.parametrize("args, message", [
    ((), "usage:"),
    (("--stop-time",), "a value is missing"),
    (("--stop-time", "soon"), "not a number"),
    (("--repeats", "0", "--stop-time", "1"), "--repeats 0"),
    (("--frobnicate", "1"), "unknown option"),
])
def test_usage_errors_exit_2(host, systems, args, message):
    proc = run_host(host, systems["line"], *args, default_args=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr


def test_no_stop_time_is_a_usage_error(host, systems):
    proc = run_host(host, systems["line"], default_args=False)
    assert proc.returncode == 2
    assert "give --ssd or --stop-time" in proc.stderr


def test_too_few_arguments_exit_2(host, systems):
    proc = subprocess.run([str(host), str(systems["line"]["Controller"])], capture_output=True,
                          text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 2
    assert "usage:" in proc.stderr


@pytest.mark.parametrize("pattern, replacement, message", [
    (r'<ssv:Real value="3\.0" />', '<ssv:Integer value="3" />', "is not an <ssv:Real>"),
    (r'<ssv:Real value="3\.0" />', '<ssv:Real value="3.0" unit="s" />', "other attributes"),
    (r'<ssv:Real value="3\.0" />', '<ssv:Real value="3 s" />', 'value "3 s" is not a number'),
    (r'name="Arm\.q0\[1\]"', 'name="Robot.q0[1]"', "names no component of the loop"),
    (r'name="Arm\.q0\[1\]"', 'name="Arm.q00[1]"', "has no Real variable q00[1]"),
    (r'name="Arm\.q0\[2\]"', 'name="Arm.q0[1]"', "given twice"),
    (r"ssv:ParameterSet", "ssv:ParameterList", "no <ssv:ParameterSet>"),
    (r"\s*</ssv:Parameters>\s*</ssv:ParameterSet>\s*$", "\n", "the file is cut short"),
])
def test_a_parameter_file_it_cannot_read_exits_2(host, systems, tmp_path, pattern, replacement,
                                                 message):
    if pattern == "ssv:ParameterSet":  # every occurrence: the start and the end tag
        text = systems["line"]["ssv"].read_text(encoding="utf-8").replace(pattern, replacement)
        ssv = tmp_path / "edited.ssv"
        ssv.write_text(text, encoding="utf-8")
    else:
        ssv = edited_ssv(systems["line"], tmp_path, pattern, replacement)
    proc = run_host(host, systems["line"], ssv=ssv)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr


def test_an_ssd_with_other_connections_exits_2(host, systems, tmp_path):
    text = systems["line"]["ssd"].read_text(encoding="utf-8")
    edited, n = re.subn(r'startConnector="tau\[7\]"', 'startConnector="tau[6]"', text)
    assert n == 1
    ssd = tmp_path / "edited.ssd"
    ssd.write_text(edited, encoding="utf-8")
    proc = run_host(host, systems["line"], "--ssd", str(ssd), default_args=False)
    assert proc.returncode == 2
    assert "connection Controller.tau[6]->Arm.tau[7] is not one of the loop" in proc.stderr


def test_swapped_fmus_exit_2(host, systems):
    s = systems["line"]
    proc = subprocess.run([str(host), str(s["Arm"]), str(s["Controller"]), str(s["ssv"]),
                           "--stop-time", "0.01"], capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    assert proc.returncode == 2
    assert "has no Real variable" in proc.stderr
