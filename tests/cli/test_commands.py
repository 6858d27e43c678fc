"""The package's own subcommands, run through ``cobot7_env.cli.main``."""
from __future__ import annotations

import json

import numpy as np

from cobot7_env.cli import main
from cobot7_env.export.urdf import urdf_string
from cobot7_env.model import Model
from cobot7_env.motion.cases import SPEC_START_Q_DEG


def test_urdf_writes_the_generated_file(tmp_path, capsys):
    out = tmp_path / "arm.urdf"
    assert main(["urdf", "--out", str(out)]) == 0
    assert out.read_text() == urdf_string(Model.default())
    assert capsys.readouterr().out == f"wrote {out}\n"


def test_info_prints_the_seed_poses(capsys):
    from cobot7_env import Robot

    assert main(["info"]) == 0
    out = capsys.readouterr().out
    eta = Robot.default().pose(np.radians(SPEC_START_Q_DEG["line"]))
    assert f"line seed pose: p = {np.round(eta[:3], 4)} m" in out


def test_reproduce_without_figures_writes_the_summary(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--no-figures"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["line"]["kinematic"]["max_position_error_m"] < 1e-10  # the paper's claim
    assert (tmp_path / "report.md").is_file()


def test_reproduce_into_a_file_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["reproduce", "--out", str(blocker), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cobot7 reproduce: error: ") and err.count("\n") == 1
