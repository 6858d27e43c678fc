"""The C hosts of fmu/tests_c and the programs that run them, shared by the platform tests.

:func:`compile_host` builds a host (natively or with zig for another platform) through the
project's build cache (cobot7_env/export/build_cache.py), so a host is compiled once per distinct
command, compiler and sources, not once per test module and run (a zig build takes seconds).
:func:`wine` is Wine with one prefix for every test and run, made once under a lock in the
user's cache (``<cache>/tests/wine-prefix``): a fresh prefix costs 8-15 s and ~700 MB, and each
module used to make its own.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from cobot7_env.export import fmu_binaries as fb
from cobot7_env.export.build_cache import cache_dir, cached_compile

HOSTS_DIR = Path(__file__).resolve().parents[1] / "fmu" / "tests_c"
#: The marker of a complete prefix (one whose first start was killed lacks it).
_READY = "cobot7-prefix-ready"


def tool(*names: str) -> str:
    """The first of ``names`` on PATH (or an existing path); else the test skips naming it."""
    for name in names:
        found = shutil.which(name) or (name if os.path.isfile(name) else None)
        if found:
            return found
    pytest.skip(f"{names[0]} is not installed (Debian package; .ci/run installs it)")


def zig_cc(target: str) -> list[str]:
    """zig's C compiler for ``target``."""
    return [*fb.zig_command(), "cc", "-target", target]


def compile_host(cmd: list[str], out: Path) -> Path:
    """Run ``cmd`` (a compile of fmu/tests_c sources that writes ``out``) in ``out``'s folder, or
    copy its output from the build cache."""
    compiler = fb._zig_binary(cmd[:3]) if cmd[1:3] == ["-m", "ziglang"] else None

    def run() -> None:
        subprocess.run(cmd, check=True, capture_output=True, cwd=out.parent)

    cached_compile(cmd, HOSTS_DIR, [fb.fmi_headers_dir()], out, run, compiler=compiler)
    umask = os.umask(0)
    os.umask(umask)
    out.chmod(0o777 & ~umask)  # an executable, as the compiler writes it (the cache's copy is not)
    return out


def wine() -> tuple[str, dict[str, str]]:
    """Wine and its environment: the tests' one prefix (no Mono/Gecko install dialogs, no debug
    output), made here the first time."""
    exe = tool("wine64", "/usr/lib/wine/wine64", "wine")
    prefix = cache_dir() / "tests" / "wine-prefix"
    env = dict(os.environ, WINEPREFIX=str(prefix), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
    prefix.parent.mkdir(parents=True, exist_ok=True)
    with open(prefix.parent / "wine-prefix.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one maker; the others wait for it, then share the prefix
        if not (prefix / _READY).is_file():
            shutil.rmtree(prefix, ignore_errors=True)
            subprocess.run([exe, "cmd", "/c", "exit"], env=env, check=True, capture_output=True, timeout=300)
            (prefix / _READY).write_text("made by tests/hosts.py\n")
    return exe, env
