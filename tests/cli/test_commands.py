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


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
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


def test_fmu_crosscheck_unknown_platform_is_one_line_exit_2(tmp_path, capsys):
    assert main(["fmu", "crosscheck", "--platforms", "win32", "--out", str(tmp_path / "xc")]) == 2
    assert not (tmp_path / "xc").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cobot7 fmu: error: platforms = ['win32']"), err


def test_fmu_crosscheck_out_on_a_file_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["fmu", "crosscheck", "--out", str(tmp_path / "file" / "xc")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cobot7 fmu: error: ") and "--out" in err[0], err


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


# --- issue 23: writing never replaces what it does not own; OS errors are one line ----------------

import errno  # noqa: E402
import socket  # noqa: E402
import stat  # noqa: E402
import zipfile  # noqa: E402

from ..faults import FAULTS, inject, leftovers, reason, snapshot  # noqa: E402


def _no_build(*args, **kwargs):
    raise AssertionError("the FMU was compiled although its --out is refused")


def _fake_binaries(sources_dir, sources, binaries_dir, platforms, library_name, cc=None, fmi_version=2):
    """The compiler's part of `fmu build`, without compiling: the test is about the archive's write."""
    (binaries_dir / "linux64").mkdir(parents=True)
    (binaries_dir / "linux64" / f"{library_name}.so").write_bytes(b"\x7fELF" + b"\0" * 4096)


def _node(kind: str, path):
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(path))
        s.close()
    elif kind == "folder":
        path.mkdir()
    elif kind == "device":
        try:
            os.mknod(path, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
        except PermissionError:
            pytest.skip("os.mknod of a character device needs root (CAP_MKNOD)")
    return {"fifo": "a FIFO (named pipe)", "socket": "a socket", "folder": "a directory",
            "device": "a character device"}[kind]


@pytest.mark.parametrize("kind", ["fifo", "socket", "folder", "device"])
@pytest.mark.parametrize("argv", [["urdf"], ["fmu", "build"], ["fmu", "build", "--model", "controller"],
                                  ["fmu", "ssp"]], ids=" ".join)
def test_a_node_given_as_out_file_is_refused_before_any_work(tmp_path, capsys, monkeypatch, argv, kind):
    from cobot7_env.export import fmu

    monkeypatch.setattr(fmu, "build_binaries", _no_build)
    node = tmp_path / "node"
    what = _node(kind, node)
    link = tmp_path / "link"
    link.symlink_to(node)
    for given, shown in ((node, ""), (link, f"links to {node}, ")):
        assert main([*argv, "--out", str(given)]) == 2
        err = capsys.readouterr().err
        assert err == f"cobot7 {argv[0]}: error: {given}: {shown}{what}, not a regular file (nothing written)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "node"] and os.readlink(link) == str(node)


@pytest.mark.parametrize("argv", [["fmu", "generate"], ["reproduce", "--no-figures"], ["cosim", "--case", "line"]],
                         ids=" ".join)
def test_a_fifo_given_as_out_folder_is_refused_before_any_work(tmp_path, capsys, argv):
    os.mkfifo(tmp_path / "fifo")
    assert main([*argv, "--out", str(tmp_path / "fifo")]) == 2
    assert capsys.readouterr().err == f"cobot7 {argv[0]}: error: {tmp_path / 'fifo'}: cannot write there (File exists)\n"
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo").st_mode) and [p.name for p in tmp_path.iterdir()] == ["fifo"]


def test_fmu_generate_refuses_a_fifo_inside_before_writing_either_file(tmp_path, capsys):
    os.mkfifo(tmp_path / "config.h")
    assert main(["fmu", "generate", "--out", str(tmp_path)]) == 2
    assert "config.h: a FIFO (named pipe), not a regular file" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["config.h"]  # modelDescription.xml not written either


def test_urdf_through_a_symlink_writes_its_target(tmp_path, capsys):
    (tmp_path / "real.urdf").write_text("old")
    (tmp_path / "link.urdf").symlink_to("real.urdf")
    assert main(["urdf", "--out", str(tmp_path / "link.urdf")]) == 0
    assert (tmp_path / "link.urdf").is_symlink() and (tmp_path / "real.urdf").read_text() == urdf_string(Model.default())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.urdf", "real.urdf"]


def _fake_fmu(path, name="Cobot7Dynamics", version="2.0"):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", f'<fmiModelDescription fmiVersion="{version}" modelName="{name}"/>')
    return path


#: Every package command that writes, with its output (OUT: the faulty folder), the path its error
#: names, and the one a full disk names (None: its first write comes after the whole run).
WRITERS = {
    "urdf": (["urdf", "--out", "OUT/arm.urdf"], "OUT/arm.urdf", "OUT/arm.urdf"),
    "fmu build": (["fmu", "build", "--out", "OUT/x.fmu"], "OUT/x.fmu", "OUT/x.fmu"),
    "fmu generate": (["fmu", "generate", "--out", "OUT/gen"], "OUT/gen", "OUT/gen/config.h"),
    "fmu ssp": (["fmu", "ssp", "--out", "OUT/loop.ssp"], "OUT/loop.ssp", "OUT/loop.ssp"),
    "reproduce": (["reproduce", "--no-figures", "--out", "OUT/res"], "OUT/res", None),
    "cosim": (["cosim", "--case", "line", "--fmu", "FMU", "--out", "OUT/cs"], "OUT/cs", None),
    "cosim --fmus": (["cosim", "--fmus", "--case", "line", "--fmu", "FMU", "--controller-fmu", "CTL", "--out", "OUT/cs"],
                     "OUT/cs", None),
}


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("command", list(WRITERS))
def test_an_os_error_is_one_line_naming_the_file_for_every_writing_command(tmp_path, capsys, monkeypatch, command,
                                                                            fault):
    from cobot7_env.export import fmu, ssp

    argv, named, named_when_full = WRITERS[command]
    if fault == "ENOSPC":
        named = named_when_full
    if named is None:
        pytest.skip("a full disk shows at the first write, after the whole run: benchmarks/fuzz_edges.py runs it")
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.setattr(fmu, "build_binaries", _fake_binaries)
    monkeypatch.setattr(ssp, "build_fmu", lambda out, model=None, spec=None: _fake_fmu(out))
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("the user's")
    before = snapshot(out)
    fmus = {"FMU": str(_fake_fmu(tmp_path / "d.fmu")), "CTL": str(_fake_fmu(tmp_path / "c.fmu", "Cobot7Controller"))}
    argv = [fmus.get(a, a.replace("OUT", str(out))) for a in argv]
    inject(monkeypatch, out, FAULTS[fault])
    assert main(argv) == 2
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert err == f"cobot7 {argv[0]}: error: {named.replace('OUT', str(out))}: cannot write there ({reason(FAULTS[fault])})\n"
    assert leftovers(out, before) == []  # nothing half-written, no temporary file


@pytest.mark.parametrize("argv, fmu, what", [
    (["cosim", "--case", "line", "--fmu", "FMU"], ("Cobot7Controller", "2.0"),
     "--fmu FMU: the FMI 2.0 FMU of Cobot7Controller; expected Cobot7Dynamics.fmu, the FMI 2.0 FMU of Cobot7Dynamics "
     "(`cobot7 fmu build`)"),
    (["cosim", "--case", "line", "--fmu", "FMU"], ("Cobot7Dynamics", "3.0"),
     "--fmu FMU: the FMI 3.0 FMU of Cobot7Dynamics; expected Cobot7Dynamics.fmu"),
    (["cosim", "--fmus", "--case", "line", "--controller-fmu", "FMU"], ("Cobot7Dynamics", "2.0"),
     "--controller-fmu FMU: the FMI 2.0 FMU of Cobot7Dynamics; expected Cobot7Controller.fmu, the FMI 2.0 FMU of "
     "Cobot7Controller (`cobot7 fmu build --model controller`)"),
    (["cosim", "--fmus", "--case", "line", "--fmu", "FMU"], None,
     "--fmu FMU: not a readable FMU (BadZipFile: File is not a zip file); expected Cobot7Dynamics.fmu"),
], ids=["controller-as-fmu", "fmi3-as-fmu", "dynamics-as-controller", "not-a-zip"])
def test_cosim_says_which_fmu_it_needs_before_loading_one(tmp_path, capsys, monkeypatch, argv, fmu, what):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "given.fmu"
    if fmu is None:
        path.write_text("not a zip")
    else:
        _fake_fmu(path, *fmu)
    assert main([str(path) if a == "FMU" else a for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 cosim: error: {what.replace('FMU', str(path), 1)}") and err.count("\n") == 1, err
    assert [p.name for p in tmp_path.iterdir()] == ["given.fmu"]  # no results/ either
