"""The paper's two cases (SPEC section 4) and the SPEC numbers behind them."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.model.spec import SPEC
from cobot7_env.motion.cases import CASE_POINTS, CASES, SPEC_START_Q_DEG, paper_case, start_configuration
from cobot7_env.motion.trajectory import TOOL_DOWN

SPEC_MD = Path(__file__).resolve().parents[3] / "shared" / "SPEC.md"


def test_paper_circle_is_half_circle_from_A_to_B():
    traj = paper_case("circle")
    A, B = CASE_POINTS["circle"]
    eta, eta_d, _ = traj.sample(np.array([0.0, traj.t_f]))
    np.testing.assert_allclose(eta[0, :3], A, atol=1e-15)
    np.testing.assert_allclose(eta[1, :3], B, atol=1e-12)
    assert traj.path.radius == pytest.approx(0.13304, abs=1e-5)
    np.testing.assert_allclose(traj.path.u, [0.9988, 0.049, 0.0], atol=1e-3)  # SPEC section 4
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
    # SPEC section 4: "manipulability sqrt(det(J J^T)) about 0.1"
    assert abs(kin.manipulability(kin.geometric_jacobian(model, q0)) - 0.1) < 0.01
    # The seeds are printed to 0.01 deg: the solution nearest them rounds to them.
    assert np.max(np.abs(np.degrees(q0) - SPEC_START_Q_DEG[case])) < 0.01


def _spec_text() -> str:
    if not SPEC_MD.is_file():
        pytest.skip(f"{SPEC_MD} not beside the checkout")
    return SPEC_MD.read_text()


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+|-?\d+", text)]


def test_model_file_cases_are_the_ones_spec_md_prints():
    """The [cases.*] tables against SPEC.md's own text (an independent copy of the numbers)."""
    text = _spec_text()
    for case, label in (("circle", "Case 1, circle"), ("line", "Case 2, line")):
        para = text[text.index(label):]
        A = _numbers(para[para.index("A = ("):para.index(")", para.index("A = ("))])
        B = _numbers(para[para.index("B = ("):para.index(")", para.index("B = ("))])
        assert np.array_equal(SPEC.cases[case].A, A) and np.array_equal(SPEC.cases[case].B, B)
        seed_label = "Case 1: (" if case == "circle" else "Case 2: ("
        i = text.index(seed_label)
        seed = _numbers(text[i + len(seed_label) - 1:text.index(")", i)])
        assert np.array_equal(SPEC.cases[case].start_seed_deg, seed)
    assert SPEC.cases["circle"].duration_s == 5.0 and SPEC.cases["line"].duration_s == 3.0


def test_model_file_gains_are_the_ones_spec_md_prints():
    text = _spec_text()
    assert f"K = {SPEC.clik_K:g} I_6" in text and f"alpha = {SPEC.clik_alpha:g}" in text
    assert f"Kp = {SPEC.kp:g} I, Kd = {SPEC.kd:g} I" in text
    assert f"dt = {SPEC.dt * 1e3:g} ms" in text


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
