"""The package's own subcommands, run through ``cobot7_env.cli.main``."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from cobot7_env.cli import main
from cobot7_env.export.urdf import urdf_string
from cobot7_env.model import Model
from cobot7_env.motion.cases import SPEC_START_Q_DEG


@pytest.fixture
def umask():
    """Set the process umask for one test, restored afterwards."""
    old = os.umask(0o022)
    os.umask(old)
    yield os.umask
    os.umask(old)


def test_urdf_writes_the_generated_file(tmp_path, capsys):
    out = tmp_path / "arm.urdf"
    assert main(["urdf", "--out", str(out)]) == 0
    assert out.read_text() == urdf_string(Model.default())
    assert capsys.readouterr().out == f"wrote {out}\n"


def test_writing_commands_default_to_the_current_directory(tmp_path, monkeypatch, capsys, umask, c_compiler):
    """Without --out, `cobot7 urdf` writes ./cobot7.urdf and `cobot7 fmu build`
    ./Cobot7Dynamics.fmu (never into the installation); the FMU has the umask's mode."""
    from cobot7_env.export import fmu as fmu_tools

    monkeypatch.chdir(tmp_path)
    assert main(["urdf"]) == 0
    assert (tmp_path / "cobot7.urdf").read_text() == urdf_string(Model.default())
    umask(0o077)
    assert main(["fmu", "build"]) == 0
    fmu = tmp_path / "Cobot7Dynamics.fmu"
    assert fmu_tools.fmu_guid(fmu) == fmu_tools._guid(Model.default())
    assert fmu.stat().st_mode & 0o777 == 0o600
    assert capsys.readouterr().out == "wrote cobot7.urdf\nwrote Cobot7Dynamics.fmu\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Cobot7Dynamics.fmu", "cobot7.urdf"]


def test_fmu_generate_writes_both_files(tmp_path, capsys):
    assert main(["fmu", "generate", "--out", str(tmp_path / "gen")]) == 0
    assert sorted(p.name for p in (tmp_path / "gen").iterdir()) == ["config.h", "modelDescription.xml"]


def test_fmu_build_platforms_writes_those_binaries(tmp_path, capsys):
    pytest.importorskip("ziglang")
    import zipfile

    out = tmp_path / "two.fmu"
    assert main(["fmu", "build", "--platforms", "win64", "aarch64-linux", "--out", str(out)]) == 0
    assert sorted(n for n in zipfile.ZipFile(out).namelist() if n.startswith("binaries/")) == [
        "binaries/aarch64-linux/Cobot7Dynamics.so", "binaries/win64/Cobot7Dynamics.dll"]


def test_fmu_build_unknown_platform_is_one_line_exit_2(tmp_path, capsys):
    assert main(["fmu", "build", "--platforms", "win32", "--out", str(tmp_path / "x.fmu")]) == 2
    assert not (tmp_path / "x.fmu").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cobot7 fmu: error: platforms = ['win32']"), err


def test_fmu_build_fmi3_writes_an_fmi3_archive(tmp_path, capsys):
    from fmpy import read_model_description

    out = tmp_path / "three.fmu"
    assert main(["fmu", "build", "--fmi", "3", "--out", str(out)]) == 0
    assert read_model_description(str(out)).fmiVersion == "3.0"
    assert main(["fmu", "generate", "--fmi", "3", "--out", str(tmp_path / "g")]) == 0
    assert 'fmiVersion="3.0"' in (tmp_path / "g" / "modelDescription.xml").read_text()


def test_info_prints_the_seed_poses(capsys):
    from cobot7_env import Robot

    assert main(["info"]) == 0
    out = capsys.readouterr().out
    eta = Robot.default().pose(np.radians(SPEC_START_Q_DEG["line"]))
    assert f"line seed pose: p = {np.round(eta[:3], 4)} m" in out


@pytest.mark.slow  # the whole reproduction
def test_reproduce_without_figures_writes_the_summary(tmp_path, umask):
    """... with the umask's mode (0600 under 077: no other account reads it; tests/test_atomic.py
    has 022 -> 0644)."""
    umask(0o077)
    assert main(["reproduce", "--out", str(tmp_path), "--no-figures"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["line"]["kinematic"]["max_position_error_m"] < 1e-10  # the paper's claim
    assert (tmp_path / "report.md").is_file()
    for name in ("summary.json", "report.md"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o600, name


def test_reproduce_into_a_file_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["reproduce", "--out", str(blocker), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cobot7 reproduce: error: ") and err.count("\n") == 1


def test_read_only_out_is_one_line_for_every_writing_command(tmp_path):
    """Root ignores permission bits: the --out folder is made read-only by a read-only bind mount in
    a private mount namespace (``unshare -m``); each writing command must say so in one line."""
    import os
    import shutil
    import subprocess
    import sys

    import pytest

    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("a read-only bind mount needs unshare and root (as a user, permission bits would do)")
    ro = tmp_path / "ro"
    ro.mkdir()
    script = f"""
import sys
from cobot7_env.cli import main
for argv in (["urdf", "--out", "{ro}/arm.urdf"], ["fmu", "build", "--out", "{ro}/x.fmu"],
             ["fmu", "generate", "--out", "{ro}/gen"], ["reproduce", "--no-figures", "--out", "{ro}/res"]):
    print("rc", main(argv), file=sys.stderr)
"""
    env = {k: v for k, v in os.environ.items() if k != "COBOT7_TRACEBACK"}
    proc = subprocess.run(["unshare", "-m", "sh", "-c", f'mount --bind -o ro "{ro}" "{ro}" && exec "$0" -c "$1"',
                           sys.executable, script], capture_output=True, text=True, timeout=300, env=env)
    if proc.returncode != 0 and "mount" in proc.stderr and "rc" not in proc.stderr:
        pytest.skip(f"unshare -m with a bind mount failed here: {proc.stderr.strip()}")
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("pybullet build time")]
    assert lines[1::2] == ["rc 2"] * 4, proc.stderr
    targets = (f"{ro}/arm.urdf", f"{ro}/x.fmu", f"{ro}/gen", f"{ro}/res")
    for cmd, target, line in zip(("urdf", "fmu", "fmu", "reproduce"), targets, lines[0::2]):
        assert line == f"cobot7 {cmd}: error: {target}: cannot write there (Read-only file system)"
    assert list(ro.iterdir()) == []


def test_reproduce_offers_every_registered_plant_with_its_note(monkeypatch, capsys):
    from cobot7_env.plants import base

    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    base.register_plant("toy", "cobot7_env.plants.ideal:IdealPlant", note="a test's")
    monkeypatch.setenv("COLUMNS", "1000")  # one line per option
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = capsys.readouterr().out
    assert "--plant {pybullet,mujoco,ideal,fmu,toy}" in text
    assert ("the plant of the dynamic stage: pybullet, mujoco (the mujoco extra), ideal (the model's own RK4), "
            "fmu (the FMU via FMPy) or toy (a test's); the dynamic_ideal stage always runs on the ideal plant "
            "(default: pybullet)") in text
