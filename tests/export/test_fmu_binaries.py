"""The FMU's binaries for every platform (issue 14, platforms): ``--platforms`` resolution, the
universal Mach-O against llvm-lipo, each binary's export table, architecture and imports read by
LIEF (a library we did not write), both validators on the all-platform archive, and the binaries
run: the Windows DLL under Wine and the Linux ARM one under qemu-aarch64-static, each from the C
host fmu/tests_c/run_fmu.c cross-compiled for its platform, against the native Linux build.

The all-platform FMU is built once per module (about 2 s with zig's cache warm, ~40 s cold).
Wine, qemu and llvm-lipo are Debian packages that .ci/run installs; without one, the tests that
need it skip with its name.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
lief = pytest.importorskip("lief")
from fmpy import extract  # noqa: E402

from cobot7_env.errors import Cobot7ValueError, FmuBuildError, MissingExtraError  # noqa: E402
from cobot7_env.export import fmu as fmu_tools  # noqa: E402
from cobot7_env.export import fmu_binaries as fb  # noqa: E402

from ..hosts import compile_host, tool, zig_cc  # noqa: E402
from ..hosts import wine as wine_and_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RUN_FMU_C = ROOT / "fmu" / "tests_c" / "run_fmu.c"
#: The functions an FMI 2.0 binary exports: every FMI2_Export declaration of the standard's header.
FMI2_FUNCTIONS = frozenset(re.findall(r"FMI2_Export\s+\w+TYPE\s+(fmi2\w+);",
                                      (fb.fmi_headers_dir() / "fmi2Functions.h").read_text()))
#: Linker-defined symbols zig's Mach-O linker exports from every dylib (the image's own header,
#: not code; macOS binds symbols per image, two-level namespace, so they clash with nothing).
MACHO_LINKER_SYMBOLS = frozenset({"__mh_dylib_header", "___dso_handle"})
JOINT_ATOL = 1e-12  # rad after 1 s of free fall, between any two platforms' binaries


def llvm_lipo() -> str:
    return tool("llvm-lipo", *sorted(map(str, Path("/usr/bin").glob("llvm-lipo-*"))))


# --- which platforms -------------------------------------------------------------------------

@pytest.mark.parametrize("spec, expected", [
    ("native", ("native",)), (["native"], ("native",)),
    ("all", tuple(fb.PLATFORMS)), (["all"], tuple(fb.PLATFORMS)),
    (["aarch64-linux", "win64", "win64"], ("win64", "aarch64-linux")),  # build order, once
])
def test_resolve_platforms(spec, expected):
    assert fb.resolve_platforms(spec) == expected


@pytest.mark.parametrize("spec, fragment", [
    ("win32", "'win32'"), (["linux64", "macos"], "'macos'"), ([], "[]"),
    (["all", "win64"], "stand alone"), (["native", "linux64"], "stand alone"),
])
def test_resolve_platforms_refuses_with_the_value_and_the_choices(spec, fragment):
    with pytest.raises(Cobot7ValueError, match="platforms") as info:
        fb.resolve_platforms(spec)
    assert fragment in str(info.value) and "aarch64-linux" in str(info.value)


def test_bad_platform_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "x.fmu"
    with pytest.raises(Cobot7ValueError):
        fmu_tools.build_fmu(out, platforms=["linux64", "solaris"])
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_missing_cross_extra_is_one_error_naming_the_pip_command(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ziglang", None)  # import ziglang -> ModuleNotFoundError
    with pytest.raises(MissingExtraError, match=r"pip install 'cobot7-env\[cross\]'"):
        fmu_tools.build_fmu(tmp_path / "x.fmu", platforms="win64")
    assert list(tmp_path.iterdir()) == []


def test_cross_build_treats_warnings_as_errors(tmp_path):
    (tmp_path / "w.c").write_text("int f(void) { int unused; return 0; }\n")
    with pytest.raises(FmuBuildError, match="zig cc -target aarch64-linux-gnu") as info:
        fb.cross_compile("aarch64-linux", tmp_path, ["w.c"], tmp_path / "w.so")
    assert "unused" in str(info.value) and not (tmp_path / "w.so").exists()


# --- the all-platform archive ------------------------------------------------------------------

@pytest.fixture(scope="module")
def all_fmu(tmp_path_factory) -> Path:
    return fmu_tools.build_fmu(tmp_path_factory.mktemp("all") / "Cobot7Dynamics.fmu",
                               platforms="all")


@pytest.fixture(scope="module")
def all_dir(all_fmu, tmp_path_factory) -> Path:
    return Path(extract(str(all_fmu), unzipdir=str(tmp_path_factory.mktemp("all_unzipped"))))


@pytest.fixture(scope="module")
def native_dir(tmp_path_factory, c_compiler) -> Path:
    """The default build: this machine's binary from the system C compiler."""
    path = fmu_tools.build_fmu(tmp_path_factory.mktemp("native") / "Cobot7Dynamics.fmu")
    return Path(extract(str(path), unzipdir=str(tmp_path_factory.mktemp("native_unzipped"))))


@pytest.mark.slow  # cross-compiles for every platform
def test_archive_holds_one_shared_library_per_platform_and_nothing_else(all_fmu):
    names = [n for n in zipfile.ZipFile(all_fmu).namelist() if n.startswith("binaries/")]
    assert sorted(names) == sorted(f"binaries/{p.name}/Cobot7Dynamics{p.suffix}"
                                   for p in fb.PLATFORMS.values())  # no .lib, .pdb, slices


@pytest.mark.slow  # cross-compiles for every platform
def test_all_platform_archive_passes_fmpy_validate(all_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(all_fmu)) == []


@pytest.mark.slow  # cross-compiles for every platform
def test_all_platform_archive_passes_fmutool_check(all_fmu):
    # fmutool (fmu-manipulation-toolbox) is in the dev extra: no skip.
    exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or "fmutool"
    proc = subprocess.run([exe, "-input", str(all_fmu), "-check"], capture_output=True,
                          text=True, timeout=120)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    assert "compliant with FMI-2.0" in log and "No semantic error" in log, log


def elf_facts(binary) -> tuple[set[str], set[str], tuple[int, ...]]:
    """Exported functions, needed libraries and the newest glibc symbol version required."""
    exported = {s.name for s in binary.dynamic_symbols if s.exported}
    versions = {v.name for req in binary.symbols_version_requirement
                for v in req.get_auxiliary_symbols()}
    assert versions and all(v.startswith("GLIBC_") for v in versions), versions
    newest = max(tuple(int(x) for x in v[len("GLIBC_"):].split(".")) for v in versions)
    return exported, set(binary.libraries), newest


@pytest.mark.parametrize("platform, machine", [("linux64", "X86_64"), ("aarch64-linux", "AARCH64")])
@pytest.mark.slow  # cross-compiles for every platform
def test_elf_exports_exactly_fmi2_needs_only_libc_libm_of_glibc_2_17(all_dir, platform, machine):
    binary = lief.parse(str(all_dir / "binaries" / platform / "Cobot7Dynamics.so"))
    assert binary.header.machine_type.name == machine
    exported, libraries, newest = elf_facts(binary)
    assert exported == FMI2_FUNCTIONS
    assert libraries <= {"libc.so.6", "libm.so.6"}
    assert newest <= (2, 17), newest  # loads on every glibc since 2.17 (manylinux2014)


@pytest.mark.slow  # cross-compiles for every platform
def test_windows_dll_exports_exactly_fmi2_and_imports_only_the_system(all_dir):
    binary = lief.parse(str(all_dir / "binaries" / "win64" / "Cobot7Dynamics.dll"))
    assert binary.header.machine.name == "AMD64"
    assert {e.name for e in binary.get_export().entries} == FMI2_FUNCTIONS
    dlls = {imp.name.lower() for imp in binary.imports}
    assert all(d == "kernel32.dll" or d.startswith("api-ms-win-crt-") for d in dlls), dlls


@pytest.mark.slow  # cross-compiles for every platform
def test_macos_dylib_is_universal_x86_64_arm64_exporting_fmi2(all_dir):
    fat = lief.MachO.parse(str(all_dir / "binaries" / "darwin64" / "Cobot7Dynamics.dylib"))
    slices = {b.header.cpu_type.name: b for b in fat}
    assert set(slices) == {"X86_64", "ARM64"}
    for name, b in slices.items():
        assert {s.name for s in b.exported_symbols} == \
            {"_" + f for f in FMI2_FUNCTIONS} | MACHO_LINKER_SYMBOLS, name
        assert [lib.name for lib in b.libraries] == ["@rpath/Cobot7Dynamics.dylib",
                                                      "/usr/lib/libSystem.B.dylib"]
    assert slices["ARM64"].has_code_signature  # Apple silicon loads signed code only


@pytest.mark.slow  # cross-compiles for every platform
def test_universal_macho_equals_llvm_lipo_byte_for_byte(all_dir, tmp_path):
    lipo = llvm_lipo()
    fat = all_dir / "binaries" / "darwin64" / "Cobot7Dynamics.dylib"
    thin = []
    for arch in ("x86_64", "arm64"):
        out = tmp_path / f"{arch}.dylib"
        subprocess.run([lipo, str(fat), "-thin", arch, "-output", str(out)], check=True)
        thin.append(out)
    subprocess.run([lipo, "-create", *map(str, thin), "-output", str(tmp_path / "lipo.dylib")],
                   check=True)
    slices = [p.read_bytes() for p in thin]
    assert fb.universal_macho(slices) == (tmp_path / "lipo.dylib").read_bytes()
    assert fat.read_bytes() == (tmp_path / "lipo.dylib").read_bytes()


@pytest.mark.parametrize("slices, fragment", [
    ([b"\x7fELF" + bytes(60)], "slices[0]"),
    ([b"", b""], "slices[0]"),
])
def test_universal_macho_refuses_what_is_not_a_thin_macho(slices, fragment):
    with pytest.raises(FmuBuildError, match=re.escape(fragment)):
        fb.universal_macho(slices)


@pytest.mark.slow  # cross-compiles for every platform
def test_universal_macho_refuses_two_slices_of_one_cpu(all_dir, tmp_path):
    fat = lief.MachO.parse(str(all_dir / "binaries" / "darwin64" / "Cobot7Dynamics.dylib"))
    arm = next(b for b in fat if b.header.cpu_type.name == "ARM64")
    arm.write(str(tmp_path / "arm.dylib"))
    data = (tmp_path / "arm.dylib").read_bytes()
    with pytest.raises(FmuBuildError, match=r"slices\[1\]"):
        fb.universal_macho([data, data])


# --- the FMI 3.0 FMU on every platform ---------------------------------------------------------

FMI3_FUNCTIONS = frozenset(re.findall(r"FMI3_Export\s+\w+TYPE\s+(fmi3\w+);",
                                      (fb.fmi_headers_dir() / "fmi3Functions.h").read_text()))


@pytest.fixture(scope="module")
def all_fmu3(tmp_path_factory) -> Path:
    return fmu_tools.build_fmu(tmp_path_factory.mktemp("all3") / "Cobot7Dynamics.fmu",
                               platforms="all", fmi_version=3)


@pytest.mark.slow  # cross-compiles for every platform
def test_fmi3_archive_has_fmi3_folders_one_thin_binary_each_and_validates(all_fmu3):
    from fmpy.validation import validate_fmu

    names = sorted(n for n in zipfile.ZipFile(all_fmu3).namelist() if n.startswith("binaries/"))
    assert names == sorted(f"binaries/{folder}/Cobot7Dynamics{p.suffix}"
                           for p in fb.PLATFORMS.values() for folder in p.fmi3)
    assert validate_fmu(str(all_fmu3)) == []


@pytest.mark.slow  # cross-compiles for every platform
def test_fmi3_binaries_export_exactly_the_fmi3_functions(all_fmu3, tmp_path):
    assert {"fmi3DoStep", "fmi3GetAdjointDerivative", "fmi3SetClock"} <= FMI3_FUNCTIONS  # parsed
    zipfile.ZipFile(all_fmu3).extractall(tmp_path)
    for lib in sorted((tmp_path / "binaries").glob("*/Cobot7Dynamics.*")):
        binary = lief.parse(str(lib))
        if isinstance(binary, lief.PE.Binary):
            exported = {e.name for e in binary.get_export().entries}
        elif isinstance(binary, lief.MachO.Binary):
            exported = {s.name[1:] for s in binary.exported_symbols} - \
                {s[1:] for s in MACHO_LINKER_SYMBOLS}
            assert binary.header.cpu_type.name == \
                {"x86_64-darwin": "X86_64", "aarch64-darwin": "ARM64"}[lib.parent.name]
        else:
            exported = elf_facts(binary)[0]
        assert exported == FMI3_FUNCTIONS, lib


# --- the binaries run ----------------------------------------------------------------------------

def host_for(target: str, out: Path) -> Path:
    """fmu/tests_c/run_fmu.c cross-compiled for ``target`` with zig (warnings as errors)."""
    cmd = [*zig_cc(target), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(fb.fmi_headers_dir()),
           str(RUN_FMU_C), "-o", str(out)]
    return compile_host(cmd + ([] if "windows" in target else ["-ldl"]), out)


def run_host(cmd: list[str], *args: str, env: dict[str, str] | None = None) -> dict[str, str]:
    """Run the C host; its "key value" lines (\r of Windows' text mode stripped)."""
    proc = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return dict(line.strip().split(" ", 1) for line in proc.stdout.splitlines() if " " in line)


def joints(out: dict[str, str]) -> np.ndarray:
    """q[1..7], qd[1..7] after 1 s of free fall (1000 steps of 1 ms)."""
    assert out.get("status") == "ok" and float(out["time"]) == 1.0, out
    return np.array([float(out[f"{k}{i}"]) for k in ("q", "qd") for i in range(1, 8)])


@pytest.fixture(scope="module")
def native_host(tmp_path_factory) -> list[str]:
    exe = tmp_path_factory.mktemp("host") / "run_fmu"
    compile_host([fb.find_c_compiler(), "-std=c99", "-O2", "-I", str(fb.fmi_headers_dir()), str(RUN_FMU_C),
                  "-o", str(exe), "-ldl"], exe)
    return [str(exe)]


@pytest.fixture(scope="module")
def native_joints(native_host, native_dir) -> np.ndarray:
    return joints(run_host(native_host, str(native_dir), "1000", "1"))


@pytest.fixture(scope="module")
def wine(tmp_path_factory) -> tuple[list[str], dict[str, str]]:
    """The Windows C host under Wine, and Wine's environment (a fresh prefix, no Mono/Gecko
    install dialogs, no debug output)."""
    exe, env = wine_and_env()
    host = host_for("x86_64-windows-gnu", tmp_path_factory.mktemp("winhost") / "run_fmu.exe")
    return [exe, str(host)], env


@pytest.mark.slow  # cross-compiles for every platform
def test_windows_dll_runs_under_wine_and_agrees_with_linux(all_dir, wine, native_joints):
    cmd, env = wine
    win = joints(run_host(cmd, str(all_dir), "1000", "1", env=env))
    # Windows' C library (UCRT) rounds sin/cos differently in the last bits: ~1e-14 measured.
    np.testing.assert_allclose(win, native_joints, rtol=0, atol=JOINT_ATOL)


@pytest.mark.slow  # cross-compiles for every platform
def test_windows_dll_answers_the_misuse_cases_as_linux_does(all_dir, wine, native_host,
                                                             native_dir):
    cmd, env = wine
    win = run_host(cmd, str(all_dir), "--misuse", env=env)
    assert win == run_host(native_host, str(native_dir), "--misuse")
    assert win["misuse_long_step"] == "3" and win["misuse_double_free"] == "survived"


@pytest.mark.slow  # cross-compiles for every platform
def test_aarch64_binary_runs_under_qemu_and_agrees_with_linux(all_dir, native_joints, tmp_path):
    qemu = tool("qemu-aarch64-static")
    sysroot = Path("/usr/aarch64-linux-gnu")
    if not (sysroot / "lib" / "libc.so.6").is_file():
        pytest.skip("libc6-arm64-cross is not installed (Debian package; .ci/run installs it)")
    # Linked against Debian's aarch64 glibc (2.36; a static host could not dlopen).
    host = host_for("aarch64-linux-gnu.2.36", tmp_path / "run_fmu")
    arm = joints(run_host([qemu, "-L", str(sysroot), str(host)], str(all_dir), "1000", "1"))
    np.testing.assert_allclose(arm, native_joints, rtol=0, atol=JOINT_ATOL)


@pytest.mark.slow  # cross-compiles for every platform
def test_zig_linux64_binary_agrees_with_the_native_build(all_dir, native_host, native_joints):
    zig_built = joints(run_host(native_host, str(all_dir), "1000", "1"))
    np.testing.assert_allclose(zig_built, native_joints, rtol=0, atol=JOINT_ATOL)
