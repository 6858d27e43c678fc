"""The native build cache (export/build_cache.py): a second build of the same FMU runs no compiler
and gives the bytes a build without the cache gives; other sources or another compiler compile
again; the cache keeps its newest KEEP libraries; an unwritable cache or COBOT7_BUILD_CACHE=0 still
builds. The compiler is a wrapper script that counts its runs (then execs the system compiler)."""
from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

import pytest

from cobot7_env.export import build_cache
from cobot7_env.export import fmu as fmu_tools


@pytest.fixture
def counted(tmp_path, monkeypatch, c_compiler):
    """$CC is a wrapper around the system compiler that appends a line to a file per run; the
    user's cache is a fresh folder. Returns the number of compiler runs so far (a function)."""
    log = tmp_path / "runs.txt"
    wrapper = tmp_path / "bin" / "cc-counted"
    wrapper.parent.mkdir()
    wrapper.write_text(f'#!/bin/sh\necho run >> "{log}"\nexec "{c_compiler}" "$@"\n')
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", str(wrapper))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv(build_cache.SWITCH, raising=False)
    return lambda: len(log.read_text().splitlines()) if log.exists() else 0


def _binary(path: Path) -> bytes:
    with zipfile.ZipFile(path) as zf:
        (name,) = [n for n in zf.namelist() if n.startswith("binaries/")]
        return zf.read(name)


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_the_second_build_runs_no_compiler_and_gives_the_uncached_bytes(counted, tmp_path, monkeypatch):
    first = fmu_tools.build_fmu(tmp_path / "a.fmu")
    assert counted() == 1
    second = fmu_tools.build_fmu(tmp_path / "b.fmu")
    assert counted() == 1  # from the cache
    monkeypatch.setenv(build_cache.SWITCH, "0")
    fresh = fmu_tools.build_fmu(tmp_path / "c.fmu")
    assert counted() == 2  # the switch: compiled
    assert _binary(first) == _binary(second) == _binary(fresh)
    assert len(list((build_cache.cache_dir() / "build").iterdir())) == 1


def _compile_tiny(src_dir: Path, out: Path, value: int = 1) -> bool:
    """cached_compile of a one-function library (milliseconds to compile); True on a hit."""
    src_dir.mkdir(exist_ok=True)
    (src_dir / "f.c").write_text(f"int f(void) {{ return {value}; }}\n")
    cmd = [os.environ["CC"], "-shared", "-fPIC", "-I", str(src_dir), str(src_dir / "f.c"), "-o", str(out)]
    return build_cache.cached_compile(cmd, src_dir, [], out, lambda: subprocess.run(cmd, check=True))


def test_other_sources_or_another_compiler_compile_again(counted, tmp_path, monkeypatch):
    assert not _compile_tiny(tmp_path / "s1", tmp_path / "a.so")
    assert _compile_tiny(tmp_path / "s2", tmp_path / "b.so")  # other folders, the same inputs
    assert (tmp_path / "a.so").read_bytes() == (tmp_path / "b.so").read_bytes()
    assert not _compile_tiny(tmp_path / "s3", tmp_path / "c.so", value=2)  # another source
    (tmp_path / "s3" / "extra.h").write_text("#define X 1\n")  # a header more in the folder it reads
    assert not _compile_tiny(tmp_path / "s3", tmp_path / "d.so", value=2)
    other = Path(os.environ["CC"]).with_name("cc-other")  # the same script elsewhere: another compiler
    other.write_text(Path(os.environ["CC"]).read_text())
    other.chmod(0o755)
    monkeypatch.setenv("CC", str(other))
    assert not _compile_tiny(tmp_path / "s4", tmp_path / "e.so")
    assert counted() == 4


def test_the_cache_keeps_its_newest_libraries(counted, tmp_path, monkeypatch):
    monkeypatch.setattr(build_cache, "KEEP", 2)
    for k in range(3):
        _compile_tiny(tmp_path / f"s{k}", tmp_path / f"{k}.so", value=k)
    kept = list((build_cache.cache_dir() / "build").glob("*.lib"))
    assert len(kept) == 2
    assert _compile_tiny(tmp_path / "again", tmp_path / "again.so", value=2)  # the newest: kept
    assert not _compile_tiny(tmp_path / "first", tmp_path / "first.so", value=0)  # the oldest: gone
    assert counted() == 4


def test_an_unwritable_cache_still_compiles(counted, tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))  # <file>/cobot7/build cannot be made
    for name in ("a", "b"):
        assert not _compile_tiny(tmp_path / f"s{name}", tmp_path / f"{name}.so")
        assert (tmp_path / f"{name}.so").stat().st_size > 0
    assert counted() == 2


@pytest.mark.slow  # two zig cross-compiles, a few seconds each
def test_a_cross_compile_is_cached_as_a_native_one_keyed_by_zigs_own_binary(tmp_path, monkeypatch):
    """zig_compile through a wrapper that counts its runs: the second build of the same sources for
    the same target runs no zig and gives the same bytes; another target compiles; the key names
    the wheel's zig binary, not the Python that starts it."""
    from cobot7_env.export import fmu_binaries as fb

    real = fb.zig_command()
    log, wrapper = tmp_path / "runs.txt", tmp_path / "bin" / "zig-counted"
    wrapper.parent.mkdir()
    wrapper.write_text(f'#!/bin/sh\necho run >> "{log}"\nexec {" ".join(real)} "$@"\n')
    wrapper.chmod(0o755)
    monkeypatch.setattr(fb, "zig_command", lambda: [str(wrapper)])
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv(build_cache.SWITCH, raising=False)
    src = tmp_path / "src"
    src.mkdir()
    (src / "f.c").write_text("int f(void) { return 7; }\n")
    out = {name: tmp_path / f"{name}.so" for name in ("a", "b", "c")}
    fb.zig_compile("aarch64-linux-gnu", src, ["f.c"], out["a"])
    fb.zig_compile("aarch64-linux-gnu", src, ["f.c"], out["b"])
    assert len(log.read_text().splitlines()) == 1
    assert out["a"].read_bytes() == out["b"].read_bytes() and out["a"].read_bytes()[:4] == b"\x7fELF"
    fb.zig_compile("x86_64-linux-gnu", src, ["f.c"], out["c"])
    assert len(log.read_text().splitlines()) == 2 and out["c"].read_bytes() != out["a"].read_bytes()
    assert fb._zig_binary(real) == str(Path(__import__("ziglang").__file__).with_name("zig"))
