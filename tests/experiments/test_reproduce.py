"""`cobot7 reproduce`, end to end: every file, every summary key, the paper's targets."""
from __future__ import annotations

import json

import pytest

from cobot7_env.cli import main
from cobot7_env.experiments.reproduce import null_space_experiment, obstacle_experiment

KEYS = ["max_position_error_m", "rms_position_error_m", "max_orientation_error_rad", "min_limit_margin",
        "max_joint_speed_rad_s", "max_abs_torque_nm", "objective_phi_final"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["reproduce", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


@pytest.mark.slow  # the paper's whole reproduction
def test_reproduce_writes_every_figure(results):
    out, _ = results
    for case in ("circle", "line"):
        for name in (f"fig4_{case}_kinematic.png", f"fig5_{case}_dynamic.png", f"arm_{case}_3d.png",
                     f"arm_{case}_pybullet.png", f"arm_{case}.gif"):
            assert (out / name).stat().st_size > 1000, name
    report = (out / "report.md").read_text()
    assert "1e-10" in report and "1e-4" in report and "fig5_line_dynamic.png" in report
    assert not list(out.glob("*.tmp"))


@pytest.mark.parametrize("case", ["circle", "line"])
@pytest.mark.parametrize("stage", ["kinematic", "dynamic", "dynamic_ideal"])
@pytest.mark.slow  # the paper's whole reproduction
def test_summary_has_every_key(results, case, stage):
    s = results[1][case][stage]
    for key in KEYS:
        assert key in s and key + "_without_null_space" in s
    assert len(s["max_abs_torque_nm"]) == 7


@pytest.mark.parametrize("case", ["circle", "line"])
@pytest.mark.slow  # the paper's whole reproduction
def test_summary_meets_paper_targets(results, case):
    s = results[1][case]
    assert s["kinematic"]["max_position_error_m"] <= 1e-10
    assert s["kinematic"]["max_orientation_error_rad"] <= 1e-9
    assert s["dynamic"]["max_position_error_m"] <= 1e-4
    for stage in ("kinematic", "dynamic", "dynamic_ideal"):
        assert s[stage]["within_limits"] and s[stage]["within_limits_without_null_space"]


@pytest.mark.slow  # the paper's whole reproduction
def test_summary_experiments(results):
    s = results[1]
    assert s["null_space_experiment"]["ratio"] >= 3
    assert s["obstacle_experiment"]["min_clearance_with_m"] > s["obstacle_experiment"]["min_clearance_without_m"]


def test_null_space_raises_margin_from_poor_start(model):
    """Documented experiment (reproduce.poorly_centred_start): >= 3x the margin without it."""
    out = null_space_experiment(model)
    assert out["min_limit_margin_with"] >= 3 * out["min_limit_margin_without"]
    assert out["max_position_error_m_with"] <= 1e-9


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_obstacle_objective_increases_clearance(model):
    out = obstacle_experiment(model)
    assert out["min_clearance_with_m"] > out["min_clearance_without_m"] + 0.005
    assert out["max_position_error_m_with"] <= 1e-10


@pytest.mark.slow  # the paper's whole reproduction
def test_reproduce_writes_the_obstacle_figure_and_pngs(results):
    from PIL import Image

    out, _ = results
    names = ["obstacle_line.png"] + [f"{kind}_{case}{tail}" for case in ("circle", "line") for kind, tail in
                                     (("fig4", "_kinematic.png"), ("fig5", "_dynamic.png"), ("arm", "_3d.png"),
                                      ("arm", "_pybullet.png"))]
    for name in names:
        with Image.open(out / name) as im:
            assert im.format == "PNG", name
    with Image.open(out / "arm_line_pybullet.png") as im:
        assert len(im.text["frame_times_s"].split()) == 4


@pytest.mark.slow  # the paper's whole reproduction
def test_summary_obstacle_fields_are_scalars_only(results):
    """The figure's series (joint paths, clearance along time) stay out of summary.json."""
    assert set(results[1]["obstacle_experiment"]) == {"center_m", "radius_m", "min_clearance_without_m",
                                                      "min_clearance_with_m", "max_position_error_m_with"}


def test_the_dynamic_stage_is_named_by_the_plant_s_registered_label(tmp_path, monkeypatch):
    from cobot7_env.errors import Cobot7ValueError
    from cobot7_env.experiments import reproduce
    from cobot7_env.plants import base

    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    base.register_plant("toy", "cobot7_env.plants.ideal:IdealPlant", label="Toy engine")
    seen = []
    monkeypatch.setattr(reproduce, "_reproduce", lambda out, figures, log, model, plant, label, dynamic:
                        seen.append((plant, label, type(dynamic).__name__)) or {})
    for plant in ("toy", "mujoco", "pybullet"):
        if plant == "mujoco":
            pytest.importorskip("mujoco")
        reproduce.reproduce(tmp_path, plant=plant)
    assert seen == [("toy", "Toy engine", "IdealPlant"), ("mujoco", "MuJoCo", "MujocoPlant"),
                    ("pybullet", "PyBullet", "PyBulletPlant")]
    with pytest.raises(Cobot7ValueError, match=r"^plant: unknown name 'moon'; expected one of \('pybullet', "):
        reproduce.reproduce(tmp_path, plant="moon")
