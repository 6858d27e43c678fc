"""The FMU's C is portable C99 (issue 22, item 8): the sources as shipped in each FMU's
``sources/`` (the dynamics and the controller, FMI 2.0 and 3.0) compile as a shared library with
``-std=c99 -pedantic -Werror`` under gcc and clang and with ``tcc -Werror`` (Debian's tcc has none
of GCC's builtins, as MSVC has none), and the C11 branch of the one atomic in instance.c with
``-std=c11``. The library each compiler builds loads and answers; the tcc and clang builds of the
dynamics step 1000 times to the same bits as the gcc build. No compiler builtin or pragma in
``fmu/`` or ``cobot7_env/csrc/`` stands outside an ``#if`` on the compiler.

A compiler that is not installed skips its cases with the reason; CI installs gcc, clang and tcc
(``.ci/run``), so they run there. Without Debian's clang, zig's (the cross extra) stands in.
"""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from cobot7_env.errors import MissingExtraError
from cobot7_env.export import fmu as fmu_tools
from cobot7_env.export.build_cache import cached_compile
from cobot7_env.export.fmu_binaries import C_FLAGS, fmi_headers_dir, zig_command

ROOT = Path(__file__).resolve().parents[2]
CSRC = ROOT / "cobot7_env" / "csrc"
STRICT = ("-pedantic", "-Werror")
STD = {"c99": "-std=c99", "c11": "-std=c11"}


def _clang() -> list[str] | None:
    if shutil.which("clang"):
        return [shutil.which("clang")]
    try:
        return [*zig_command(), "cc"]
    except MissingExtraError:
        return None


def _which(name: str) -> list[str] | None:
    exe = shutil.which(name)
    return [exe] if exe else None


#: compiler case -> (how to find it, its flags, the registry lock instance.c must choose)
COMPILERS = {
    "gcc-c99": (lambda: _which("gcc"), [*C_FLAGS, *STRICT], "GCC __sync builtins"),
    "gcc-c11": (lambda: _which("gcc"), [*(f for f in C_FLAGS if f != STD["c99"]), STD["c11"],
                                        *STRICT], "C11 atomic_flag"),
    "clang-c99": (_clang, [*C_FLAGS, *STRICT], "GCC __sync builtins"),
    "clang-c11": (_clang, [*(f for f in C_FLAGS if f != STD["c99"]), STD["c11"], *STRICT],
                  "C11 atomic_flag"),
    # tcc takes no -O or -f options worth passing; -Wall -Werror is its strictest
    "tcc": (lambda: _which("tcc"), ["-std=c99", "-Wall", "-Werror"],
            "none (single-threaded use only)"),
}
FMUS = [(name, v) for name in fmu_tools.SPECS for v in fmu_tools.SPECS[name].fmi_versions]


def compiler(case: str) -> list[str]:
    cmd = COMPILERS[case][0]()
    if cmd is None:
        pytest.skip(f"{case.split('-')[0]} is not installed (CI installs it: .ci/run)")
    return cmd


def run(cmd: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=cwd,
                          check=False)
    assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr[-4000:]}"
    return proc


@pytest.fixture(scope="module")
def shipped(tmp_path_factory) -> dict[tuple[str, int], Path]:
    """Each FMU, built (native, the system compiler) and unzipped: its sources/ as shipped."""
    out = {}
    for name, version in FMUS:
        d = tmp_path_factory.mktemp(f"{name}{version}")
        path = fmu_tools.build_fmu(d / "x.fmu", fmi_version=version, spec=name)
        with zipfile.ZipFile(path) as zf:
            zf.extractall(d / "unzipped")
        out[name, version] = d / "unzipped"
    return out


def shipped_sources(unzipped: Path) -> list[str]:
    """The C files the FMU's buildDescription.xml names, in its order."""
    tree = ET.parse(unzipped / "sources" / "buildDescription.xml")
    names = [e.get("name") for e in tree.iter("SourceFile")]
    assert names and all((unzipped / "sources" / n).is_file() for n in names)
    return names


def build(case: str, sources_dir: Path, names: list[str], out: Path) -> Path:
    """The library ``case`` compiles; kept in the build cache as ccache would (a hit is the library
    of a compile of these bytes, by this compiler, with these flags, that passed ``-Werror``), but
    for zig, whose key would not hold zig's own version."""
    cmd = [*compiler(case), *COMPILERS[case][1], "-shared", "-fPIC", "-I", str(sources_dir),
           "-I", str(fmi_headers_dir()), *[str(sources_dir / n) for n in names], "-o", str(out),
           "-lm"]
    if cmd[0] == sys.executable:  # python -m ziglang
        run(cmd, cwd=out.parent)
    else:
        cached_compile(cmd, sources_dir, [fmi_headers_dir()], out, lambda: run(cmd, cwd=out.parent))
    return out


@pytest.mark.parametrize("case", COMPILERS)
@pytest.mark.parametrize("name,version", FMUS)
@pytest.mark.slow  # compiles with every compiler
def test_shipped_sources_compile_strictly_and_load(shipped, tmp_path, case, name, version):
    unzipped = shipped[name, version]
    lib = build(case, unzipped / "sources", shipped_sources(unzipped), tmp_path / "fmu.so")
    dll = ctypes.CDLL(str(lib))
    get_version = getattr(dll, f"fmi{version}GetVersion")
    get_version.restype = ctypes.c_char_p
    assert get_version() == f"{version}.0".encode()


@pytest.mark.parametrize("case", COMPILERS)
def test_instance_c_takes_the_atomic_its_compiler_has(shipped, case):
    sources = shipped["dynamics", 2] / "sources"
    macros = run([*compiler(case), *COMPILERS[case][1], "-I", str(sources), "-I",
                  str(fmi_headers_dir()), "-dM", "-E", str(sources / "instance.c")]).stdout
    found = re.findall(r'^#define REGISTRY_LOCK "(.*)"$', macros, re.MULTILINE)
    assert found == [COMPILERS[case][2]]


@pytest.mark.parametrize("case", ["tcc", "clang-c99", "gcc-c11"])
@pytest.mark.slow  # compiles with every compiler
def test_other_compilers_dynamics_steps_to_the_gcc_builds_bits(shipped, tmp_path, case,
                                                               run_fmu_host):
    """1000 steps of free fall (fmu/tests_c/run_fmu.c): the same bits from each compiler's
    binary (no fused multiply-adds anywhere; the same libm)."""
    reference = shipped["dynamics", 2]
    other = tmp_path / "unzipped"
    shutil.copytree(reference, other)
    lib = next((other / "binaries" / "linux64").glob("*.so"))
    build(case, other / "sources", shipped_sources(other), tmp_path / lib.name)
    shutil.copyfile(tmp_path / lib.name, lib)

    def joints(unzipped):
        out = run([str(run_fmu_host), str(unzipped), "1000", "1"]).stdout
        values = dict(line.split(" ", 1) for line in out.splitlines() if " " in line)
        assert values["status"] == "ok" and float(values["time"]) == 1.0, values
        return {k: v for k, v in values.items() if re.fullmatch(r"q\d|qd\d", k)}

    ref = joints(reference)
    assert len(ref) == 14
    assert joints(other) == ref


@pytest.fixture(scope="module")
def run_fmu_host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "run_fmu"
    run([fmu_tools.find_c_compiler(), "-std=c99", "-O2", "-I", str(fmi_headers_dir()),
         str(ROOT / "fmu" / "tests_c" / "run_fmu.c"), "-o", str(exe), "-ldl"])
    return exe


@pytest.mark.parametrize("case", COMPILERS)
@pytest.mark.slow  # compiles with every compiler
def test_core_sources_compile_strictly(tmp_path, case):
    """Every C file of the core (also those only the Python extension builds), but the two that
    include Python.h: one library of them all, as the FMUs' sources are built."""
    files = sorted(p.name for p in CSRC.glob("c7*.c"))
    assert set(files) >= {"c7dyn.c", "c7deriv.c", "c7clik.c", "c7ctrl.c"}
    assert build(case, CSRC, files, tmp_path / "core.so").stat().st_size > 0


# --- no unguarded builtin ---------------------------------------------------------------------

#: What is not ISO C: compiler builtins and intrinsics, attributes, inline assembly, pragmas.
NON_ISO = re.compile(r"\b(__sync_\w+|__atomic_\w+|__builtin_\w+|_Interlocked\w+|Interlocked\w+"
                     r"|__attribute__|__declspec|__asm__|asm|_Pragma)\b|^\s*#\s*pragma\b")
#: The macros a compiler check tests.
COMPILER_MACROS = re.compile(r"__GNUC__|__clang__|_MSC_VER|__TINYC__|__STDC_VERSION__"
                             r"|__STDC_NO_ATOMICS__")
CONDITIONAL = re.compile(r"^\s*#\s*(if|ifdef|ifndef|elif|else|endif)\b(.*)")


def unguarded(text: str) -> list[tuple[int, str]]:
    """The lines with something of NON_ISO not inside an #if/#elif/#else that tests a compiler
    macro (a chain's #else: the chain's own conditions), after comments are removed."""
    text = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group()), text, flags=re.DOTALL)
    text = re.sub(r"//[^\n]*", "", text)
    stack: list[bool] = []  # per open #if chain: does any of its conditions test a compiler?
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        m = CONDITIONAL.match(line)
        if m:
            word, condition = m.groups()
            if word in ("if", "ifdef", "ifndef"):
                stack.append(bool(COMPILER_MACROS.search(condition)))
            elif word == "elif":
                stack[-1] = stack[-1] or bool(COMPILER_MACROS.search(condition))
            elif word == "endif":
                stack.pop()
            continue
        if NON_ISO.search(line) and not any(stack):
            found.append((number, line.strip()))
    return found


def test_the_scan_finds_an_unguarded_builtin_and_passes_a_guarded_one():
    assert unguarded("int f(void) { return __builtin_popcount(3); }") == [
        (1, "int f(void) { return __builtin_popcount(3); }")]
    assert unguarded("#pragma once\n") == [(1, "#pragma once")]
    assert unguarded("#if defined(FOO)\n__sync_synchronize();\n#endif\n") == [
        (2, "__sync_synchronize();")]
    assert unguarded("/* __builtin_expect */\n#ifdef _MSC_VER\n_InterlockedExchange(&a, 1);\n"
                     "#elif defined(__GNUC__)\n__sync_lock_release(&a);\n#else\nx = 0;\n"
                     "#endif\n") == []


def test_no_compiler_builtin_outside_a_compiler_check():
    files = sorted([*(ROOT / "fmu").rglob("*.[ch]"), *CSRC.glob("*.[ch]")])
    assert len(files) > 20
    found = {str(p.relative_to(ROOT)): hits for p in files if (hits := unguarded(p.read_text()))}
    assert found == {}
