"""The paper's two cases (docs/model.md#cases) and the numbers behind them."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.model.spec import SPEC
from cobot7_env.motion.cases import CASE_POINTS, CASES, SPEC_START_Q_DEG, paper_case, start_configuration
from cobot7_env.motion.trajectory import TOOL_DOWN


def test_paper_circle_is_half_circle_from_A_to_B():
    traj = paper_case("circle")
    A, B = CASE_POINTS["circle"]
    eta, eta_d, _ = traj.sample(np.array([0.0, traj.t_f]))
    np.testing.assert_allclose(eta[0, :3], A, atol=1e-15)
    np.testing.assert_allclose(eta[1, :3], B, atol=1e-12)
    assert traj.path.radius == pytest.approx(0.13304, abs=1e-5)
    np.testing.assert_allclose(traj.path.u, [0.9988, 0.049, 0.0], atol=1e-3)  # docs/model.md#cases
    p = traj.sample(np.linspace(0, traj.t_f, 101))[0][:, :3]
    np.testing.assert_allclose(np.linalg.norm(p - traj.path.center, axis=1), traj.path.radius, atol=1e-12)
    assert np.all(p[:, 0] >= min(A[0], B[0]) - 1e-12)  # bulges away from the base (+x)
    np.testing.assert_allclose(eta_d, 0.0, atol=1e-15)  # at rest at both ends


def test_paper_line_from_A_to_B_tool_down():
    traj = paper_case("line")
    A, B = CASE_POINTS["line"]
    eta = traj.sample(np.linspace(0, 3.0, 31))[0]
    np.testing.assert_allclose(eta[0, :3], A)
    np.testing.assert_allclose(eta[-1, :3], B, atol=1e-15)
    np.testing.assert_allclose(eta[:, 3:], np.tile([0, 0, np.pi], (31, 1)))
    d = np.cross(eta[:, :3] - A, B - A)
    np.testing.assert_allclose(d, 0.0, atol=1e-15)


@pytest.mark.parametrize("case", CASES)
def test_start_configuration_is_the_tool_down_ik_solution_at_A(model, case):
    q0 = start_configuration(model, case)
    T = kin.fk(model, q0)
    assert np.linalg.norm(T[:3, 3] - CASE_POINTS[case][0]) < 1e-10
    assert kin.rotation_angle(T[:3, :3], kin.rotation_from_rpy(TOOL_DOWN)) < 1e-10
    assert np.all(kin.limit_margin(model, q0) > 0)
    # docs/model.md#cases: "manipulability sqrt(det(J J^T)) about 0.1"
    assert abs(kin.manipulability(kin.geometric_jacobian(model, q0)) - 0.1) < 0.01
    # The seeds are printed to 0.01 deg: the solution nearest them rounds to them.
    assert np.max(np.abs(np.degrees(q0) - SPEC_START_Q_DEG[case])) < 0.01


#: The cases as the paper prints them (A and B of its Cases 1 and 2) and as docs/model.md#cases
#: fixes the rest (durations, IK seeds), typed here once more: an independent copy of the model file.
PRINTED = {
    "circle": {"A": [0.3335, -0.4781, 0.2654], "B": [0.3205, -0.2131, 0.2855], "duration_s": 5.0,
               "start_seed_deg": [-53.35, 138.77, -0.97, 261.15, 0.76, 122.38, -54.48]},
    "line": {"A": [0.3534, -0.4814, 0.2818], "B": [0.2586, -0.3318, 0.2256], "duration_s": 3.0,
             "start_seed_deg": [-51.91, 138.21, -1.15, 256.55, 0.87, 118.33, -53.18]},
}
MODEL_MD = (Path(__file__).resolve().parents[2] / "docs" / "model.md").read_text(encoding="utf-8")


def test_model_file_cases_are_the_printed_ones():
    assert set(SPEC.cases) == set(PRINTED)
    for case, want in PRINTED.items():
        got = SPEC.cases[case]
        assert np.array_equal(got.A, want["A"]) and np.array_equal(got.B, want["B"])
        assert np.array_equal(got.start_seed_deg, want["start_seed_deg"]) and got.duration_s == want["duration_s"]


def test_model_file_gains_are_the_printed_ones():
    assert (SPEC.clik_K, SPEC.clik_alpha, SPEC.kp, SPEC.kd, SPEC.dt) == (100.0, 20.0, 400.0, 40.0, 0.001)


def test_the_prose_of_docs_model_md_states_the_circle_the_code_builds():
    """docs/model.md#cases's hand-written figures (|AB|, R, u) are the circle paper_case builds."""
    traj = paper_case("circle")
    A, B = CASE_POINTS["circle"]
    ab = float(re.search(r"\|AB\| = (\d\.\d+)", MODEL_MD)[1])
    radius = float(re.search(r"R = \|AB\|/2 = (\d\.\d+)", MODEL_MD)[1])
    u = [float(x) for x in re.search(r"u = unit\(z x e1\) ~ \(([-\d., ]+)\)", MODEL_MD)[1].split(",")]
    assert np.linalg.norm(B - A) == pytest.approx(ab, abs=5e-6) and traj.path.radius == pytest.approx(radius, abs=5e-6)
    np.testing.assert_allclose(traj.path.u, u, atol=1e-3)


def test_bad_spec_entries_are_named(tmp_path):
    from cobot7_env.errors import ModelError
    from cobot7_env.model import tomllib
    from cobot7_env.model.params import DATA_FILE
    from cobot7_env.model.spec import Spec

    raw = tomllib.loads(DATA_FILE.read_text())
    raw["control"]["kp"] = True
    with pytest.raises(ModelError, match=r"control\.kp = True"):
        Spec.from_dict(raw)
    raw = tomllib.loads(DATA_FILE.read_text())
    raw["cases"]["line"]["A"] = [0.1, 0.2]
    with pytest.raises(ModelError, match=r"cases\.line\.A"):
        Spec.from_dict(raw)
    raw = tomllib.loads(DATA_FILE.read_text())
    del raw["clik"]["alpha"]
    with pytest.raises(ModelError, match="missing entry 'clik.alpha'"):
        Spec.from_dict(raw)
