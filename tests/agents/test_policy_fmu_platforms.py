"""The policy FMU's other platforms run (issue 26 item 2): ``cobot7 fmu build --model policy
--platforms all``'s binaries under the C host of the cross-check (fmu/tests_c/run_ref.c, built
for each platform as tests/export/test_crosscheck_platforms.py builds it): the Windows DLL under
Wine, the Linux ARM one under qemu-aarch64-static, the zig linux64 one natively, each against
FMPy on the native gcc build of the same run (the measured joint state held at the line's
start, 200 ticks: twenty actions of the network, the torque of every tick). macOS's is built
(tests/export/test_fmu_binaries.py checks such binaries' export tables) but not run here.

Wine, qemu and Debian's aarch64 glibc are Debian packages that .ci/run installs; without one, the
tests that need it skip with its name (the ``hosts`` fixture)."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("stable_baselines3")
pytest.importorskip("ziglang")

from fmpy import extract, read_model_description

from cobot7_env.model.params import Model
from cobot7_env.motion.cases import start_configuration

from ..experiments.test_cosim_compare import residual_run  # noqa: F401 (a fixture)
from ..export.test_crosscheck_platforms import hosts  # noqa: F401 (a fixture)

pytestmark = pytest.mark.slow  # cross-compiles the policy FMU for every platform, runs Wine and qemu

TICKS, STEP = 200, 1e-3
#: Which binary each host family loads (run_ref.c's BINARY_DIR), and the largest torque
#: difference from the gcc build allowed there, N m. Linux (zig's x86-64 and ARM builds, no
#: fused multiply-adds: -ffp-contract=off) gives the same bits; Windows' C library rounds sin and
#: cos differently in the last bits (the dynamics FMU: 1.4e-14 rad). The FMU computes its reference
#: at initialisation, so the reference pose (c7_path_sample's sin and cos) differs there too, and a
#: last bit of it can move an observation's float32 rounding by one float32 step, the network's
#: action with it: measured 4.1e-9 N m (3.3e-16 N m while the reference was stored from the build
#: machine's numbers). The bound: a float32 step of an observation through the residual's scale.
FAMILIES = {"native": ("linux64", 0.0), "arm": ("aarch64-linux", 0.0), "windows": ("win64", 1e-7)}


@pytest.fixture(scope="module")
def builds(residual_run, tmp_path_factory):  # noqa: F811 (the imported fixture)
    """(the all-platform FMU, the native gcc one) of the tiny residual run."""
    from cobot7_agents.policy_fmu import build_policy_fmu

    run, native = residual_run
    return build_policy_fmu(run, tmp_path_factory.mktemp("all") / "Cobot7Policy.fmu", platforms="all"), native


def inputs(fmu) -> tuple[dict, list, list]:
    vr = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    u = [vr[f"{k}[{i}]"] for k in ("q_meas", "qd_meas") for i in range(1, 8)]
    values = [*start_configuration(Model.default(), "line").tolist(), *[0.0] * 7]
    return vr, u, values


def fmpy_rows(fmu) -> np.ndarray:
    """t and tau[1..7] at each tick, FMPy on the FMU's binary of this machine: the inputs held."""
    from cobot7_env.experiments.cosim_fmus import Slave

    vr, u, values = inputs(fmu)
    y = [vr[f"tau[{i}]"] for i in range(1, 8)]
    s = Slave(fmu, "policy")
    try:
        s.fmu.setupExperiment(startTime=0.0, stopTime=TICKS * STEP)
        s.fmu.setReal(u, values)
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        rows = []
        for k in range(TICKS + 1):
            rows.append([k * STEP, *s.fmu.getReal(y)])
            if k < TICKS:
                s.fmu.doStep(k * STEP, STEP)
    finally:
        s.close()
    return np.array(rows)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_each_platforms_binary_gives_the_native_builds_torques(builds, hosts, family, tmp_path):  # noqa: F811
    if family not in hosts:
        pytest.skip(f"no {family} host")
    cmd, env = hosts[family]
    folder, atol = FAMILIES[family]
    every, native = builds
    unzipped = extract(str(every), unzipdir=str(tmp_path / "fmu"))
    assert (tmp_path / "fmu" / "binaries" / folder).is_dir()
    vr, u, values = inputs(every)
    y = [vr[f"tau[{i}]"] for i in range(1, 8)]
    args = [unzipped, "2", "cs", repr(TICKS * STEP), repr(STEP), "1", ",".join(map(str, u)),
            ",".join(map(repr, values)), ",".join(map(str, y)), "1"]
    proc = subprocess.run([*cmd, *args], check=False, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines() if line.strip()])
    want = fmpy_rows(native)
    assert got.shape == want.shape == (TICKS + 1, 8)
    assert np.ptp(want[:, 1:], axis=0).max() > 1e-3  # the torques move: the actions change
    diff = np.abs(got - want).max()
    assert diff <= atol, (family, diff)
