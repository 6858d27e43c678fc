"""The user's cache, and the compiled native libraries kept in it.

:func:`cache_dir` is cobot7's
folder in the user's cache (the FMUs ``cobot7 cosim`` and the FMU plant build live there too).
:func:`cached_compile` runs a native compile once per distinct input, as ccache does (for the system
compiler and for zig's cross-compiles alike): the key hashes the command (with the paths of the
sources folder and of the output left out, since every build writes into a fresh temporary folder),
the compiler (its real path, size and modification time: an upgraded compiler is another key), and
the bytes of every file in the folders the command reads (the sources and the FMI headers). A hit
copies the library kept under ``<cache_dir()>/build/``; a miss compiles and keeps a copy. The newest
:data:`KEEP` libraries stay. ``COBOT7_BUILD_CACHE=0`` turns it off; a cache that cannot be written
only costs the copy.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

from ..atomic import atomic_path

#: How many compiled libraries the cache keeps (the newest; 30-400 kB each, about 40 MB at most):
#: more than the suite builds (about 50 native, 60 cross-compiled).
KEEP = 256
#: The environment variable that turns the cache off (``0``).
SWITCH = "COBOT7_BUILD_CACHE"


def cache_dir() -> Path:
    """cobot7's folder in the user's cache: ``$XDG_CACHE_HOME/cobot7``, else ``~/.cache/cobot7``
    (a relative XDG_CACHE_HOME is ignored, as the XDG spec says)."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "cobot7"


def _tree_digest(folder: Path, h) -> None:
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(json.dumps([str(path.relative_to(folder)), path.stat().st_size]).encode())
        h.update(path.read_bytes())


def build_key(
    cmd: Sequence[str], sources_dir: Path, read_dirs: Sequence[Path], out_lib: Path, compiler: str | None = None
) -> str | None:
    """The cache key of compiling ``cmd`` in ``sources_dir`` (reading the folders ``read_dirs``
    too) into ``out_lib``, or None where the compiler cannot be found (then nothing is cached).
    ``compiler`` is the executable that compiles, where ``cmd[0]`` only starts it (zig's wheel:
    ``python -m ziglang``); default ``cmd[0]``."""
    found = shutil.which(compiler or cmd[0])
    if found is None:
        return None
    real = os.path.realpath(found)
    st = os.stat(real)
    h = hashlib.sha256()
    out, src = str(out_lib), str(sources_dir)
    args = [a.replace(out, "<out>").replace(src, "<src>") for a in cmd[1:]]
    h.update(json.dumps([real, st.st_size, st.st_mtime_ns, Path(out_lib).suffix, args]).encode())
    for folder in (sources_dir, *read_dirs):
        h.update(b"\0folder\0")
        _tree_digest(Path(folder), h)
    return h.hexdigest()


def _prune(folder: Path) -> None:
    entries = sorted(folder.glob("*.lib"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    for old in entries[KEEP:]:
        old.unlink(missing_ok=True)


def cached_compile(
    cmd: Sequence[str],
    sources_dir: Path,
    read_dirs: Sequence[Path],
    out_lib: Path,
    compile: Callable[[], None],
    compiler: str | None = None,
) -> bool:
    """Write ``out_lib`` as ``compile()`` (which runs ``cmd``) would, from the cache where it holds
    the same inputs' library; True on a hit. ``compiler``: as :func:`build_key`'s."""
    key = None if os.environ.get(SWITCH, "1") == "0" else build_key(cmd, sources_dir, read_dirs, out_lib, compiler)
    if key is None:
        compile()
        return False
    kept = cache_dir() / "build" / f"{key}.lib"
    try:
        with atomic_path(out_lib) as tmp:
            shutil.copyfile(kept, tmp)
    except OSError as exc:  # not kept, pruned by another build meanwhile, or no cache to read: compile
        if exc.filename != str(kept):
            raise
    else:
        with contextlib.suppress(OSError):
            os.utime(kept)  # recently used: kept longest
        return True
    compile()
    with contextlib.suppress(OSError):  # a read-only or full cache: the library is built all the same
        kept.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(kept) as tmp:
            shutil.copyfile(out_lib, tmp)
        _prune(kept.parent)
    return False


__all__ = ["KEEP", "SWITCH", "cache_dir", "build_key", "cached_compile"]
