"""``cobot7 fmu crosscheck --platforms all`` (issue 29 item 3): every built platform gets its
cross-check folders, and each FMU of the platforms FMPy cannot load here is re-simulated against
its ``_ref.csv`` by the C host fmu/tests_c/run_ref.c: the Windows binaries under Wine, the Linux
ARM ones under qemu-aarch64-static, and (the host's own check) this machine's under the native
host. A result passes FMPy's ``validate_result`` against the reference (the cross-check's band,
from _ref.opt's tolerance) and is within 1e-9 of it (the host integrates Model Exchange with the
reference's own RK4 at _ref.opt's StepSize, so every interface is the reference to rounding).
macOS binaries are only built and filed here: nothing runs them.

Wine, qemu and Debian's aarch64 glibc are what test_fmu_binaries.py needs too; without one, the
tests that need it skip with its name.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.cross_check import validate_result  # noqa: E402
from fmpy.util import read_csv, read_ref_opt_file  # noqa: E402

from cobot7_env.export import crosscheck as xc  # noqa: E402
from cobot7_env.export import crosscheck_models as xm  # noqa: E402
from cobot7_env.export import fmu_binaries as fb  # noqa: E402

from ..hosts import compile_host, tool, zig_cc  # noqa: E402
from ..hosts import wine as wine_and_env  # noqa: E402
from .test_crosscheck import STOP_TIME  # noqa: E402

pytestmark = pytest.mark.slow  # cross-compiles both FMUs for every platform, runs Wine and qemu
RUN_REF_C = Path(__file__).resolve().parents[2] / "fmu" / "tests_c" / "run_ref.c"
ATOL = 1e-9  # rad or N m: any platform's binary against the numpy reference
FOLDERS = {
    "2.0": ("linux64", "win64", "darwin64", "aarch64-linux"),
    "3.0": ("x86_64-linux", "x86_64-windows", "x86_64-darwin", "aarch64-darwin", "aarch64-linux"),
}


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("xc_all")
    with pytest.MonkeyPatch.context() as mp:  # test_crosscheck.py's shorter dynamics scenario (one reference)
        mp.setattr(xm, "DYNAMICS_STOP_TIME", STOP_TIME)
        return out, xc.crosscheck(out, platforms="all")


def _host(target: str | None, out: Path) -> Path:
    """run_ref.c for zig's ``target`` (warnings as errors), or for this machine (None)."""
    compiler = [fb.find_c_compiler()] if target is None else zig_cc(target)
    cmd = [*compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(fb.fmi_headers_dir()),
           str(RUN_REF_C), "-o", str(out)]
    return compile_host(cmd + ([] if target and "windows" in target else ["-ldl"]), out)


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, tuple[list[str], dict[str, str] | None]]:
    """The command of run_ref for each platform family and its environment."""
    tmp = tmp_path_factory.mktemp("hosts")
    found: dict[str, tuple[list[str], dict[str, str] | None]] = {
        "native": ([str(_host(None, tmp / "run_ref"))], None)}
    wine, env = wine_and_env()
    found["windows"] = ([wine, str(_host("x86_64-windows-gnu", tmp / "run_ref.exe"))], env)
    qemu, sysroot = tool("qemu-aarch64-static"), Path("/usr/aarch64-linux-gnu")
    if not (sysroot / "lib" / "libc.so.6").is_file():
        pytest.skip("libc6-arm64-cross is not installed (Debian package; .ci/run installs it)")
    # linked against Debian's aarch64 glibc (a static host could not dlopen)
    found["arm"] = ([qemu, "-L", str(sysroot), str(_host("aarch64-linux-gnu.2.36", tmp / "run_ref_arm"))], None)
    return found


def _family(platform: str) -> str | None:
    if platform in ("linux64", "x86_64-linux"):
        return "native"
    if platform in ("win64", "x86_64-windows"):
        return "windows"
    return "arm" if platform == "aarch64-linux" else None  # macOS: not run here


def test_every_platform_has_its_folders_and_validate_repo_stays_clean(repo):
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    out, problems = repo
    for version, platforms in FOLDERS.items():
        for name, cm in xm.MODELS.items():
            for kind in cm.kinds:
                found = sorted(p.name for p in (out / "fmus" / version / kind).iterdir())
                assert found == sorted(platforms), (version, kind)
                for platform in platforms:
                    assert any((out / "fmus" / version / kind / platform / "cobot7_env").glob(f"*/{name}/{name}.fmu"))
    assert all(p is None for p in problems.values()) and len(problems) == 6  # FMPy: this platform only
    fmu_count, result_count, found_problems = validate_repo(str(out))
    assert found_problems == [] and result_count == 6 and fmu_count >= 6


def _run(cmd: list[str], env: dict[str, str] | None, folder: Path, tmp: Path) -> np.ndarray:
    """run_ref of the FMU in ``folder`` under its _in.csv and _ref.opt: rows of time and outputs."""
    cm = xm.MODELS[folder.name]
    version, kind = folder.parts[-6], folder.parts[-5]
    unzipped = extract(str(folder / f"{cm.name}.fmu"), unzipdir=str(tmp))
    md = read_model_description(unzipped)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    opt = read_ref_opt_file(str(folder / f"{cm.name}_ref.opt"))
    inputs = read_csv(str(folder / f"{cm.name}_in.csv"))
    values = [float(inputs[n][0]) for n in cm.inputs]
    if version == "2.0":
        u_vrs, y_vrs, per = [vr[n] for n in cm.inputs], [vr[n] for n in cm.outputs], 1
    else:  # FMI 3.0 arrays, in the order of the scalars
        u_vrs, y_vrs = [vr[a] for a in xm.fmi3_names(cm.inputs)], [vr[a] for a in xm.fmi3_names(cm.outputs)]
        per = len(cm.outputs) // len(y_vrs)
    every = round(xm.OUTPUT_INTERVAL / opt["StepSize"])
    args = [unzipped, version[0], kind, repr(opt["StopTime"]), repr(opt["StepSize"]), str(every),
            ",".join(map(str, u_vrs)), ",".join(map(repr, values)), ",".join(map(str, y_vrs)), str(per)]
    proc = subprocess.run([*cmd, *args], check=False, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines() if line.strip()])


def test_every_fmu_of_every_runnable_platform_matches_its_reference(repo, hosts, tmp_path):
    out, _ = repo
    ran: set[tuple[str, str, str, str]] = set()
    for folder in sorted(out.glob("fmus/*/*/*/cobot7_env/*/*")):
        family = _family(folder.parts[-4])
        if family is None:
            continue
        cm = xm.MODELS[folder.name]
        cmd, env = hosts[family]
        rows = _run(cmd, env, folder, tmp_path / str(len(ran)))
        ref = read_csv(str(folder / f"{cm.name}_ref.csv"))
        expected = np.column_stack([ref["time"], *[ref[n] for n in cm.outputs]])
        assert rows.shape == expected.shape, folder
        np.testing.assert_allclose(rows[:, 0], expected[:, 0], rtol=0, atol=1e-12)
        err = np.abs(rows[:, 1:] - expected[:, 1:]).max()
        assert err <= ATOL, (folder, err)
        result = np.zeros(len(rows), dtype=[("time", np.float64)] + [(n, np.float64) for n in cm.outputs])
        for k, name in enumerate(("time", *cm.outputs)):
            result[name] = rows[:, k]
        assert validate_result(result=result, reference=ref, t_start=0.0, t_stop=float(ref["time"][-1])) is None
        ran.add((folder.name, *folder.parts[-6:-3]))
    # both models' interfaces (dynamics CS and ME, controller CS), both versions, on the three
    # runnable platform families; the macOS folders are not run
    assert len(ran) == 3 * 2 * 3 and not any("darwin" in r[3] for r in ran), sorted(ran)
