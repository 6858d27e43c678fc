"""The FMU's binaries: this machine's with its own C compiler, every platform with one pinned
cross toolchain.

``--platforms native`` (the default of ``cobot7 fmu build``) compiles ``binaries/<this
machine>/`` with the system C compiler (``$CC``, ``cc``, ``gcc`` or ``clang``), as before. Any
other choice (``all``, or platform names) compiles *every* named platform, this machine's
included, with zig's C compiler (``zig cc``, clang with the C libraries of every target), so that
a multi-platform FMU comes from one toolchain whatever machine builds it.

Why zig: the ``ziglang`` wheel (the ``[cross]`` extra, pinned in constraints.txt) is one pip
package, on every OS, that cross-compiles C to all four targets without a sysroot: glibc stubs of
any version (2.17 here, manylinux2014's baseline, so the .so loads on RHEL 7 and later),
mingw-w64 against the Universal CRT for Windows, and the macOS libSystem stubs (no Apple SDK
needed). Debian's mingw-w64 and gcc-aarch64-linux-gnu would cover two targets, and nothing in a
package index covers macOS but zig.

Flags (:data:`C_FLAGS`, the same for the system compiler): C99, ``-O3``, ``-ffp-contract=off``
(no fused multiply-add: on aarch64 clang would fuse and the results would differ in the last bits
from x86-64; with it off the aarch64 binary agrees with the x86-64 one to the bit), hidden
visibility (only the ``fmi2*`` functions are exported), warnings as errors for the cross builds.
``darwin64`` is one universal (fat) Mach-O of an x86_64 and an arm64 slice (macOS 11 or later),
merged by :func:`universal_macho`; zig signs the arm64 slice ad hoc, as Apple silicon requires,
and the merge keeps each slice byte for byte. FMI 2.0 has no folder for Linux on ARM: the aarch64
binary goes to ``binaries/aarch64-linux/``, FMI 3.0's platform tuple (FMPy's validator and
fmutool accept the folder in an FMI 2.0 archive). Only the shared libraries are kept (a Windows
build also leaves ``.lib`` and ``.pdb`` files).
"""

from __future__ import annotations

import importlib.util
import os
import platform as _platform_module
import shutil
import struct
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from ..errors import Cobot7ValueError, FmuBuildError, require
from .build_cache import cached_compile

__all__ = [
    "C_FLAGS",
    "Platform",
    "PLATFORMS",
    "native_platform",
    "native_fmi3_folder",
    "resolve_platforms",
    "fmi_headers_dir",
    "find_c_compiler",
    "zig_command",
    "compile_native",
    "zig_compile",
    "cross_compile",
    "universal_macho",
    "build_binaries",
]

#: Flags of every build (see the module docstring for why each).
C_FLAGS = ("-std=c99", "-O3", "-ffp-contract=off", "-fvisibility=hidden", "-Wall", "-Wextra")


@dataclass(frozen=True)
class Platform:
    """One platform: its FMI 2.0 folder of ``binaries/`` (``name``), its file suffix, the zig
    targets of its binary (two for the universal Mach-O of FMI 2.0), the FMI 3.0 folder of each
    target (FMI 3.0 has one folder per architecture, so no universal binary) and how the tests
    check it."""

    name: str
    suffix: str
    targets: tuple[str, ...]
    fmi3: tuple[str, ...]
    checked: str


#: Every platform ``--platforms`` knows, in the order they are built.
PLATFORMS = {
    p.name: p
    for p in (
        Platform(
            "linux64",
            ".so",
            ("x86_64-linux-gnu.2.17",),
            ("x86_64-linux",),
            "run natively: 1000 steps in the C host, FMPy, both validators",
        ),
        Platform(
            "win64",
            ".dll",
            ("x86_64-windows-gnu",),
            ("x86_64-windows",),
            "run under Wine: the C host cross-compiled for Windows, 1000 steps",
        ),
        Platform(
            "darwin64",
            ".dylib",
            ("x86_64-macos.11.0", "aarch64-macos.11.0"),
            ("x86_64-darwin", "aarch64-darwin"),
            "not run here: export table, both architectures, arm64 signature, -Werror build",
        ),
        Platform(
            "aarch64-linux",
            ".so",
            ("aarch64-linux-gnu.2.17",),
            ("aarch64-linux",),
            "run under qemu-aarch64-static: the C host against Debian's aarch64 glibc",
        ),
    )
}


def native_platform() -> Platform:
    """The platform of this machine (its FMI folder and library suffix)."""
    system, machine = sys.platform, _platform_module.machine().lower()
    if system.startswith("linux") and machine in ("x86_64", "amd64"):
        return PLATFORMS["linux64"]
    if system.startswith("linux") and machine in ("aarch64", "arm64"):
        return PLATFORMS["aarch64-linux"]
    if system == "darwin":
        return PLATFORMS["darwin64"]
    if system == "win32" and machine in ("x86_64", "amd64"):
        return PLATFORMS["win64"]
    raise FmuBuildError(
        f"no FMU platform for {system}/{machine}: build one of "
        f"{', '.join(PLATFORMS)} with --platforms, or `fmpy compile` the FMU's "
        "sources/ here"
    )


def native_fmi3_folder() -> str:
    """The FMI 3.0 folder of this machine's binary (``x86_64-linux``, ``aarch64-darwin``, ...)."""
    plat = native_platform()
    if plat.name != "darwin64":
        return plat.fmi3[0]
    machine = _platform_module.machine().lower()
    return "aarch64-darwin" if machine in ("arm64", "aarch64") else "x86_64-darwin"


def resolve_platforms(platforms: str | Iterable[str]) -> tuple[str, ...]:
    """``"native"``, ``"all"`` or platform names (a string or several) -> the platforms to build:
    ``("native",)`` or names of :data:`PLATFORMS` in build order, each once.

    Raises:
        Cobot7ValueError: an unknown name, ``native``/``all`` mixed with names, or none.
    """
    names = [platforms] if isinstance(platforms, str) else list(platforms)
    expected = f"'native', 'all' or some of {', '.join(PLATFORMS)}"
    unknown = [n for n in names if n not in PLATFORMS and n not in ("native", "all")]
    if not names or unknown:
        raise Cobot7ValueError(f"platforms = {unknown or names!r}: expected {expected}")
    if len(names) > 1 and ("native" in names or "all" in names):
        raise Cobot7ValueError(f"platforms = {names!r}: 'native' and 'all' stand alone; expected {expected}")
    if names == ["native"]:
        return ("native",)
    return tuple(p for p in PLATFORMS if names == ["all"] or p in names)


def fmi_headers_dir() -> Path:
    """The FMI 2.0 headers that FMPy ships (``fmpy/c-code``)."""
    try:
        import fmpy
    except ModuleNotFoundError:
        raise FmuBuildError("fmpy is not installed: it provides the FMI 2.0 headers (pip install fmpy)") from None
    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise FmuBuildError(f"FMI 2.0 headers not found in {path} (fmpy {fmpy.__version__})")
    return path


def find_c_compiler() -> str:
    """The C compiler: $CC, else cc, gcc or clang on PATH. Raises FmuBuildError if none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for cand in candidates:
        exe = shutil.which(cand.split()[0])
        if exe:
            return exe
    raise FmuBuildError(
        f"no C compiler found (tried {', '.join(candidates)} on PATH): install "
        "gcc or clang, or set CC, to build the FMU (or build it with "
        "--platforms all, which needs only the cross extra)"
    )


def zig_command() -> list[str]:
    """The command of zig from the ``ziglang`` wheel (MissingExtraError naming the pip command of
    the cross extra when it is not installed)."""
    require("ziglang", "cross")
    return [sys.executable, "-m", "ziglang"]


def _run(cmd: Sequence[str], what: str, cwd: Path | None = None) -> None:
    proc = subprocess.run(list(cmd), capture_output=True, text=True, cwd=cwd, check=False)  # the code is read below
    if proc.returncode != 0:
        raise FmuBuildError(f"{what} failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")


def _inputs(sources_dir: Path, sources: Sequence[str]) -> list[str]:
    return ["-I", str(sources_dir), "-I", str(fmi_headers_dir()), *[str(sources_dir / f) for f in sources]]


def compile_native(sources_dir: Path, sources: Sequence[str], out_lib: Path, cc: str | None = None) -> None:
    """Compile ``sources`` of ``sources_dir`` with the system compiler into ``out_lib``: only libc
    and libm, only the fmi2* functions exported (the dynamics core stays internal, so it cannot
    clash with another copy of itself in the importing process)."""
    cmd = [
        cc or find_c_compiler(),
        *C_FLAGS,
        "-fPIC",
        "-shared",
        *_inputs(sources_dir, sources),
        "-o",
        str(out_lib),
        "-lm",
    ]
    if sys.platform.startswith("linux"):
        cmd.insert(-3, "-Wl,--no-undefined")
    # once per distinct compiler and sources: the suite and the FMU plant build the same FMUs often
    cached_compile(cmd, sources_dir, [fmi_headers_dir()], out_lib, lambda: _run(cmd, "C compilation"))


def _zig_binary(zig: Sequence[str]) -> str:
    """The executable that compiles for ``zig`` (the build cache's key): the wheel's own ``zig``
    behind ``python -m ziglang``, else the command itself."""
    spec = importlib.util.find_spec("ziglang") if list(zig[1:]) == ["-m", "ziglang"] else None
    exe = "zig.exe" if os.name == "nt" else "zig"
    return str(Path(spec.origin).with_name(exe)) if spec is not None and spec.origin else zig[0]


def zig_compile(target: str, sources_dir: Path, sources: Sequence[str], out_lib: Path) -> None:
    """Compile ``sources`` for one zig ``target`` into ``out_lib`` (warnings are errors). The
    build happens in a temporary folder, so its by-products (.lib, .pdb) never reach
    ``out_lib``'s folder."""
    zig = zig_command()
    flags = [*C_FLAGS, "-Werror", "-shared", "-s"]
    if "macos" in target:
        flags.append(f"-Wl,-install_name,@rpath/{out_lib.name}")
    elif "linux" in target:
        flags += ["-fPIC", "-Wl,--no-undefined"]
    with tempfile.TemporaryDirectory(prefix="cobot7_zig_") as tmp:
        lib = Path(tmp) / out_lib.name
        cmd = [*zig, "cc", "-target", target, *flags, *_inputs(sources_dir, sources), "-o", str(lib), "-lm"]
        # once per distinct zig and sources: a cross-compile takes seconds, and `--platforms all` is 5 of them
        cached_compile(
            cmd,
            sources_dir,
            [fmi_headers_dir()],
            lib,
            lambda: _run(cmd, f"zig cc -target {target}", cwd=Path(tmp)),
            compiler=_zig_binary(zig),
        )
        out_lib.write_bytes(lib.read_bytes())


def cross_compile(platform: str, sources_dir: Path, sources: Sequence[str], out_lib: Path) -> None:
    """Compile ``sources`` for ``platform`` (a key of :data:`PLATFORMS`) with ``zig cc`` into
    ``out_lib``: one universal Mach-O of both slices for darwin64 (FMI 2.0's folder)."""
    plat = PLATFORMS[platform]
    with tempfile.TemporaryDirectory(prefix="cobot7_slices_") as tmp:
        slices = []
        for k, target in enumerate(plat.targets):
            lib = Path(tmp) / str(k) / out_lib.name
            lib.parent.mkdir()
            zig_compile(target, sources_dir, sources, lib)
            slices.append(lib.read_bytes())
        out_lib.write_bytes(universal_macho(slices) if len(slices) > 1 else slices[0])


# Mach-O: the 64-bit magic as a little-endian file starts; the fat header is big-endian.
_MH_MAGIC_64 = 0xFEEDFACF
_FAT_MAGIC = 0xCAFEBABE
_CPU_ALIGN = {0x01000007: 12, 0x0100000C: 14}  # x86_64: 4 KiB pages, arm64: 16 KiB (as lipo)


def universal_macho(slices: Sequence[bytes]) -> bytes:
    """One universal ("fat") Mach-O file of thin 64-bit little-endian slices (``lipo -create``):
    a big-endian fat header, one fat_arch per slice (CPU type and subtype from the slice's own
    header) and each slice at an offset aligned to its page size, bytes unchanged.

    Raises:
        FmuBuildError: a slice is not a thin 64-bit Mach-O, or two slices share a CPU type.
    """
    archs, seen = [], set()
    for k, data in enumerate(slices):
        magic, cputype, cpusubtype = struct.unpack_from("<IiI", data, 0) if len(data) >= 12 else (None, None, None)
        if magic != _MH_MAGIC_64 or cputype not in _CPU_ALIGN or cputype in seen:
            raise FmuBuildError(
                f"slices[{k}]: not a thin x86_64/arm64 Mach-O of its own CPU (magic {magic!r}, cputype {cputype!r})"
            )
        seen.add(cputype)
        archs.append((cputype, cpusubtype, _CPU_ALIGN[cputype], data))
    header = struct.pack(">II", _FAT_MAGIC, len(archs))
    offset, table, body = len(header) + 20 * len(archs), b"", b""
    for cputype, cpusubtype, align, data in archs:
        start = -(-offset // (1 << align)) << align
        body += b"\0" * (start - offset) + data
        table += struct.pack(">iIIII", cputype, cpusubtype, start, len(data), align)
        offset = start + len(data)
    return header + table + body


def build_binaries(
    sources_dir: Path,
    sources: Sequence[str],
    binaries_dir: Path,
    platforms: Sequence[str],
    library_name: str,
    cc: str | None = None,
    fmi_version: int = 2,
) -> list[Path]:
    """Compile the binaries of ``platforms`` (as :func:`resolve_platforms` returns them) into
    ``binaries_dir``: ``<platform>/<library_name><suffix>`` in FMI 2.0's folders, or FMI 3.0's
    (``x86_64-linux``, ..., one thin binary per macOS architecture). Returns the libraries."""
    written = []
    for name in platforms:
        plat = native_platform() if name == "native" else PLATFORMS[name]
        if name == "native":
            folder = native_fmi3_folder() if fmi_version == 3 else plat.name
            jobs: list[tuple[str | None, Path]] = [(None, binaries_dir / folder / f"{library_name}{plat.suffix}")]
        elif fmi_version == 3:
            jobs = [(t, binaries_dir / f / f"{library_name}{plat.suffix}") for t, f in zip(plat.targets, plat.fmi3)]
        else:
            jobs = [(name, binaries_dir / plat.name / f"{library_name}{plat.suffix}")]
        for target, lib in jobs:
            lib.parent.mkdir(parents=True, exist_ok=True)
            if name == "native":
                compile_native(sources_dir, sources, lib, cc)
            elif fmi_version == 3:
                zig_compile(cast(str, target), sources_dir, sources, lib)  # a target off the native platform
            else:
                cross_compile(cast(str, target), sources_dir, sources, lib)
            written.append(lib)
    return written
