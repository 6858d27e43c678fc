"""The wheel carries everything (issue 12, item 1): built from a copy of the checkout, installed
into a fresh virtual environment, and run from a folder outside the checkout: every env resets and
steps, ``cobot7 urdf``, ``fmu build``, ``cosim`` and a 300-step ``train`` work, each writes where it
is told, into the current directory or the user's cache (``XDG_CACHE_HOME``), and none writes into
site-packages.

The wheel's dependencies (torch's CPU build first, then the ``rl`` extra, with the pinned versions
of ``-c constraints.txt``, as the README installs them) are installed once per version of
constraints.txt and pyproject.toml into a dependency layer in the user's cache
(``cobot7-tests/wheel-deps-<hash>``, about a minute the first time, mostly torch); each session's
fresh venv sees that layer through a ``.pth`` file and pip installs the wheel with its ``rl``
extra from no index, so pip itself checks that the layer satisfies the wheel's requirements.
Marked ``wheel``: the suite runs it (``python3 dev.py test``); ``-m 'not wheel'`` deselects it.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytestmark = [pytest.mark.wheel, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
TORCH = "torch==2.13.0"  # as dev.py: first, so that SB3 does not pull a CUDA build
#: What the copy of the checkout leaves out: build outputs, environments, results, VCS data.
IGNORE = shutil.ignore_patterns(".git", ".venv", "build", "dist", "results", "runs", "runs_archive",
                                "*.egg-info", "__pycache__", "*.so", "*.fmu", ".pytest_cache",
                                ".benchmarks")


#: Dependency layers kept in the cache (the newest): another constraints.txt makes another.
KEEP_LAYERS = 2


def _run(cmd, timeout=600, **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout,
                          **kwargs)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n" \
                                 f"{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    return proc


def _listing(site: Path) -> dict[str, tuple[int, int]]:
    """Every file below ``site`` (but __pycache__'s) with its mtime and size."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(site):
        dirnames[:] = [d for d in dirnames if d != "__pycache__"]
        for name in filenames:
            st = os.lstat(os.path.join(dirpath, name))
            out[os.path.relpath(os.path.join(dirpath, name), site)] = (st.st_mtime_ns, st.st_size)
    return out


class Installed:
    """The venv with the wheel installed, a work folder outside the checkout, and the listing of
    site-packages right after the install."""

    def __init__(self, base: Path):
        self.base = base
        self.venv = base / "venv"
        self.bin = self.venv / "bin"
        self.work = base / "work"
        self.cache = base / "cache"
        self.work.mkdir()
        self.env = {k: v for k, v in os.environ.items()
                    if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")}
        self.env.update(PATH=f"{self.bin}{os.pathsep}{os.environ.get('PATH', '')}",
                        VIRTUAL_ENV=str(self.venv), XDG_CACHE_HOME=str(self.cache),
                        MPLCONFIGDIR=str(base / "mpl"), COBOT7_TRACEBACK="1")
        self.site = Path(_run([self.bin / "python", "-c", "import sysconfig; "
                               "print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
        self.before: dict[str, tuple[int, int]] = {}

    def run(self, *cmd, timeout=600) -> subprocess.CompletedProcess:
        exe = cmd[0] if os.path.isabs(str(cmd[0])) else self.bin / cmd[0]
        return _run([exe, *cmd[1:]], timeout=timeout, cwd=self.work, env=self.env)

    def assert_site_untouched(self) -> None:
        after = _listing(self.site)
        added = sorted(set(after) - set(self.before))
        changed = sorted(k for k in self.before if after.get(k) != self.before[k])
        assert not added and not changed, f"written into {self.site}: added {added[:20]}, " \
                                          f"changed or removed {changed[:20]}"


def _cache_root() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cobot7-tests"


def _dependency_layer(wheel: Path) -> Path:
    """The site-packages of a venv holding the wheel's dependencies (torch first, then its ``rl``
    extra, pinned by constraints.txt) but not the wheel: made once per constraints.txt,
    pyproject.toml and Python version, atomically (a rename), the older layers pruned."""
    key = hashlib.sha256()
    for part in ((ROOT / "constraints.txt").read_bytes(), (ROOT / "pyproject.toml").read_bytes(),
                 TORCH.encode(), sys.version.encode()):
        key.update(part + b"\0")
    root = _cache_root()
    layer = root / f"wheel-deps-{key.hexdigest()[:16]}"
    site = layer / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    if not site.is_dir():
        root.mkdir(parents=True, exist_ok=True)
        tmp = root / f".{layer.name}.{os.getpid()}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        _run([sys.executable, "-m", "venv", "--without-pip", tmp])
        # --no-compile: the imports compile what they use (pip would byte-compile all of torch, 20 s)
        pip = [sys.executable, "-m", "pip", "--python", tmp / "bin" / "python", "install", "-q",
               "--disable-pip-version-check", "--no-compile"]
        _run([*pip, TORCH])
        _run([*pip, "-c", ROOT / "constraints.txt", f"{wheel}[rl]"])
        _run([sys.executable, "-m", "pip", "--python", tmp / "bin" / "python", "uninstall", "-q", "-y", "cobot7-env"])
        try:
            os.rename(tmp, layer)
        except OSError:  # another session made it first
            shutil.rmtree(tmp, ignore_errors=True)
    others = sorted((p for p in root.glob("wheel-deps-*") if p != layer), key=lambda p: p.stat().st_mtime)
    for old in others[: max(0, len(others) - (KEEP_LAYERS - 1))]:
        shutil.rmtree(old, ignore_errors=True)
    os.utime(layer)
    return site


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    base = tmp_path_factory.mktemp("wheel")
    src, dist = base / "src", base / "dist"
    shutil.copytree(ROOT, src, ignore=IGNORE)
    # the running venv's setuptools (dev.py installs it): no isolated build environment to make
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", dist, src])
    (wheel,) = dist.glob("cobot7_env-*.whl")
    layer = _dependency_layer(wheel)
    _run([sys.executable, "-m", "venv", "--without-pip", base / "venv"])
    inst = Installed(base)
    # the layer's own .pth files run too (addsitedir), as in the venv it was installed into
    (inst.site / "cobot7_wheel_deps.pth").write_text(f"import site; site.addsitedir({str(layer)!r})\n")
    # from no index and no configured folder of wheels (PIP_CONFIG_FILE=os.devnull: no pip.conf):
    # pip must find every requirement of the wheel and its rl extra in the layer
    quiet = {k: v for k, v in inst.env.items() if not k.startswith("PIP_")}
    _run([sys.executable, "-m", "pip", "--python", inst.bin / "python", "install", "-q", "--no-index",
          "--disable-pip-version-check", "--no-compile", "-c", ROOT / "constraints.txt", f"{wheel}[rl]"],
         env={**quiet, "PIP_CONFIG_FILE": os.devnull})
    inst.before = _listing(inst.site)
    assert (inst.site / "cobot7_env" / "_fmu" / "Cobot7Dynamics" / "model.c").is_file()
    assert not (layer / "cobot7_env").exists() and "cobot7_env" not in os.listdir(layer)
    yield inst
    shutil.rmtree(base, ignore_errors=True)


def test_the_wheel_holds_the_fmu_sources_and_the_data(installed):
    pkg = installed.site / "cobot7_env"
    for rel in ("_fmu/src/fmi2Functions.c", "_fmu/src/instance.c", "_fmu/src/solver.c",
                "_fmu/src/model.h", "_fmu/src/discrete.h", "_fmu/Cobot7Dynamics/model.c",
                "_fmu/Cobot7Policy/model.c", "_fmu/Cobot7Policy/c7policy.h", "csrc/c7dyn.c", "csrc/c7dyn.h",
                "csrc/c7geom.h", "data/cobot7.toml"):
        assert (pkg / rel).read_bytes() == (ROOT / ("fmu" + rel[4:] if rel.startswith("_fmu")
                                                    else f"cobot7_env/{rel}")).read_bytes(), rel
    assert not (installed.site / "fmu").exists() and not (installed.site / "urdf").exists()


def test_every_env_resets_and_steps(installed):
    code = ("import gymnasium as gym, cobot7_env\n"
            "for i in cobot7_env.envs.ENV_IDS:\n"
            "    env = gym.make(i)\n"
            "    env.reset(seed=0)\n"
            "    env.step(env.action_space.sample())\n"
            "    env.close()\n"
            "print(len(cobot7_env.envs.ENV_IDS))")
    assert installed.run("python", "-c", code).stdout.split() == ["4"]
    installed.assert_site_untouched()


def test_urdf_writes_where_told_or_into_the_cwd(installed):
    from cobot7_env.export.urdf import REPO_URDF

    installed.run("cobot7", "urdf", "--out", "out/arm.urdf")
    installed.run("cobot7", "urdf")
    for path in (installed.work / "out" / "arm.urdf", installed.work / "cobot7.urdf"):
        assert path.read_text() == REPO_URDF.read_text()
    installed.assert_site_untouched()


def test_fmu_build_from_the_shipped_sources(installed):
    from cobot7_env.export import fmu as fmu_tools
    from cobot7_env.model import Model

    out = installed.work / "fmus" / "Cobot7Dynamics.fmu"
    installed.run("cobot7", "fmu", "build", "--out", out)
    with zipfile.ZipFile(out) as zf:
        names = set(zf.namelist())
        assert {"modelDescription.xml", "binaries/linux64/Cobot7Dynamics.so",
                "sources/model.c", "sources/c7dyn.c"} <= names
    # the same sources as the checkout's: the same GUID
    assert fmu_tools.fmu_guid(out) == fmu_tools._guid(Model.default())
    installed.assert_site_untouched()


def test_cosim_builds_its_fmu_into_the_cache(installed):
    from cobot7_env.export import fmu as fmu_tools
    from cobot7_env.model import Model

    installed.run("cobot7", "cosim", "--case", "line")
    summary = json.loads((installed.work / "results" / "cosim_line" / "summary.json").read_text())
    cached = (installed.cache / "cobot7" / "fmu" / fmu_tools._guid(Model.default()).strip("{}")
              / "Cobot7Dynamics.fmu")
    assert summary["meta"]["fmu"] == str(cached) and cached.is_file()
    assert summary["line"]["dynamic"]["max_position_error_m"] < 1e-4
    installed.assert_site_untouched()


def test_a_short_training_run(installed):
    installed.run("cobot7", "train", "--algo", "ppo", "--env", "cobot7/TrackLine-v0", "--steps",
                  "300", "--out", "runs/ppo", "--no-progress", "--hyperparams", "n_steps=64",
                  "batch_size=32", "policy_kwargs.net_arch=[16,16]")
    assert any((installed.work / "runs" / "ppo").iterdir())
    installed.assert_site_untouched()
