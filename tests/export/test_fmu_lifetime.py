"""The FMU's lifetime (issue 23, item 8), through the C driver fmu/tests_c/lifetime.c linked with each
FMU's sources as shipped (both wrappers, FMI 2.0 and 3.0, in one binary) and built once per FMU with
gcc's AddressSanitizer: every entry point called after FreeInstance returns Error, says so through
the importer's logger and reads no freed memory (ASan aborts on any use after free); the FMU states
an importer leaves to an instance are freed with it (LeakSanitizer reports any leak at exit); a
stopTime the master defined is honoured.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from cobot7_env.export import fmu as fmu_tools

pytestmark = pytest.mark.slow  # two AddressSanitizer builds (about 10 s): out of the fast lane
ROOT = Path(__file__).resolve().parents[2]
DRIVER = ROOT / "fmu" / "tests_c" / "lifetime.c"
#: The FMI functions that take no instance (every other one is called after free, FreeInstance twice).
NO_INSTANCE = {
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2Instantiate",
    "fmi3GetVersion",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
}
ASAN = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=99"}


def _asan_compiler() -> str:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc is not installed (its AddressSanitizer builds the driver)")
    probe = subprocess.run([gcc, "-print-file-name=libasan.so"], capture_output=True, text=True, check=False)
    if not Path(probe.stdout.strip()).is_file():
        pytest.skip("gcc's libasan is not installed (Debian: libasan8 comes with gcc)")
    return gcc


@pytest.fixture(scope="module")
def drivers(tmp_path_factory) -> dict[str, Path]:
    """lifetime.c linked with each FMU's sources, built with -fsanitize=address (once per FMU)."""
    cc = _asan_compiler()
    out = {}
    for name in fmu_tools.SPECS:
        work = tmp_path_factory.mktemp(f"lifetime-{name}")
        src = work / "sources"
        fmu_tools.write_sources(src, fmi_version=2, spec=name)
        shutil.copy(fmu_tools.SRC_DIR / "fmi3Functions.c", src / "fmi3Functions.c")  # one config.h serves both
        exe = work / "lifetime"
        cmd = [
            cc,
            "-std=c99",
            "-g",
            "-O1",
            "-fsanitize=address",
            "-fno-omit-frame-pointer",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-I",
            str(src),
            "-I",
            str(fmu_tools.fmi_headers_dir()),
            str(DRIVER),
            *map(str, sorted(src.glob("*.c"))),
            "-o",
            str(exe),
            "-lm",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        assert proc.returncode == 0, proc.stderr
        out[name] = exe
    return out


def run(exe: Path, *args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [str(exe), *args], capture_output=True, text=True, timeout=120, env={**os.environ, **ASAN}, check=False
    )
    assert "AddressSanitizer" not in proc.stderr and "LeakSanitizer" not in proc.stderr, proc.stderr[-4000:]
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return proc


def lines(proc: subprocess.CompletedProcess) -> list[tuple[str, int]]:
    return [(call, int(status)) for call, status in (line.rsplit(" ", 1) for line in proc.stdout.splitlines())]


@pytest.mark.parametrize("name", list(fmu_tools.SPECS))
def test_every_entry_point_after_free_is_an_error_that_reads_no_freed_memory(drivers, name):
    out = lines(run(drivers[name], "after-free"))
    calls = [(call.split("(")[0], status) for call, status in out if call.startswith("fmi")]
    interfaces = 2 if fmu_tools.SPECS[name].model_exchange else 1
    for v in (2, 3):
        # the oracle: every function the FMI header declares (FMI2_Export / FMI3_Export)
        header = (fmu_tools.fmi_headers_dir() / f"fmi{v}Functions.h").read_text(encoding="ascii")
        declared = set(re.findall(rf"FMI{v}_Export\s+fmi{v}\w+TYPE\s+(fmi{v}\w+)\s*;", header))
        assert len(declared) == {2: 44, 3: 75}[v]
        called = {call for call, _ in calls if call.startswith(f"fmi{v}")}
        assert called == declared - NO_INSTANCE - {f"fmi{v}FreeInstance"}
    assert {status for _, status in calls} == {3}  # fmi2Error == fmi3Error == 3
    # each refused call, and each second FreeInstance, told the importer's logger that the instance was freed
    assert dict(out)["freed_messages"] == len(calls) + 2 * interfaces
    assert dict(out)["failures"] == 0


@pytest.mark.parametrize("name", list(fmu_tools.SPECS))
def test_fmu_states_are_freed_with_their_instance(drivers, name):
    """Cycles that each leave an FMI 2.0 and an FMI 3.0 FMU state (one deserialised) to their
    instances: LeakSanitizer finds nothing at exit (run() fails on its report), no fd is left open.
    (The controller plans its reference in each initialisation, 0.1 s under ASan: fewer cycles.)"""
    n = {"dynamics": 200, "controller": 10}[name]
    out = dict(lines(run(drivers[name], "cycles", str(n))))
    assert out["cycles"] == n
    assert out["fds_after"] == out["fds_before"]


def test_step_past_a_defined_stop_time_is_an_error(drivers):
    out = lines(run(drivers["dynamics"], "stop-time"))
    statuses: dict[str, list[int]] = {}
    for call, status in out:
        statuses.setdefault(call, []).append(status)
    assert statuses["fmi2DoStep_before_stop"] == statuses["fmi3DoStep_before_stop"] == [0] * 10
    assert statuses["fmi2DoStep_past_stop"] == statuses["fmi3DoStep_past_stop"] == [3]
    assert statuses["fmi2DoStep_after_reset"] == [0] * 11  # fmi2Reset forgets the stopTime


def test_stop_time_message_names_the_times(drivers):
    proc = subprocess.run(
        [str(drivers["dynamics"]), "stop-time"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **ASAN, "LIFETIME_VERBOSE": "1"},
        check=False,
    )
    assert (
        "fmi2DoStep: the step from 0.01 s by 0.001 s ends after stopTime = 0.01 s (defined in fmi2SetupExperiment)."
    ) in proc.stderr
    assert (
        "fmi3DoStep: the step from 0.01 s by 0.001 s ends after stopTime = 0.01 s (defined in "
        "fmi3EnterInitializationMode)." in proc.stderr
    )
