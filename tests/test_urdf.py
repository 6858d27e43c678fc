"""The generated URDF: no drift, loads in PyBullet and yourdfpy, reproduces the DH frames."""
from __future__ import annotations

import numpy as np
import pybullet
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.export.urdf import PYBULLET_LINK_INDEX, REPO_URDF, REVOLUTE_JOINT_INDEX, urdf_string, write_urdf

from .conftest import random_q

DH_LINKS = [(1, "link1"), (2, "link2"), (3, "link3"), (4, "link4"), (5, "link5"),
            (6, "link6_dh"), (7, "link7"), (7, "ee")]


def load(bullet, path=REPO_URDF):
    return bullet.loadURDF(str(path), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)


def test_committed_urdf_matches_generator(model):
    assert REPO_URDF.read_text() == urdf_string(model), \
        "urdf/cobot7.urdf is stale: run `cobot7 urdf` and commit it"


def test_write_urdf_is_atomic_and_deterministic(model, tmp_path):
    out = write_urdf(model, tmp_path / "sub" / "arm.urdf")
    assert out.read_text() == urdf_string(model)
    assert [p.name for p in out.parent.iterdir()] == ["arm.urdf"]


def test_yourdfpy_fk_matches_dh(model):
    yourdfpy = pytest.importorskip("yourdfpy")
    robot = yourdfpy.URDF.load(str(REPO_URDF))
    assert robot.validate()
    for q in random_q(model, 100, seed=11):
        robot.update_cfg(dict(zip([f"joint{i}" for i in range(1, 8)], q)))
        T = kin.frames(model, q)
        for k, name in DH_LINKS:
            np.testing.assert_allclose(robot.get_transform(name, "base_link"), T[k], atol=1e-12)


def test_pybullet_link_states_match_dh(model, bullet):
    body = load(bullet)
    for q in random_q(model, 100, seed=12):
        for j, qi in zip(REVOLUTE_JOINT_INDEX, q):
            bullet.resetJointState(body, j, qi)
        T = kin.frames(model, q)
        for k, name in DH_LINKS:
            state = bullet.getLinkState(body, PYBULLET_LINK_INDEX[name], computeForwardKinematics=True)
            R = np.reshape(bullet.getMatrixFromQuaternion(state[5]), (3, 3))
            np.testing.assert_allclose(state[4], T[k][:3, 3], atol=1e-6)
            np.testing.assert_allclose(R, T[k][:3, :3], atol=1e-6)


def test_pybullet_jacobian_matches_geometric(model, bullet):
    body = load(bullet)
    zeros = [0.0] * 7
    for q in random_q(model, 100, seed=13):
        lin, ang = bullet.calculateJacobian(body, PYBULLET_LINK_INDEX["ee"], [0, 0, 0], list(q), zeros, zeros)
        np.testing.assert_allclose(np.vstack([lin, ang]), kin.geometric_jacobian(model, q), atol=1e-9)


def test_pybullet_joint_limits_and_inertials(model, bullet):
    body = load(bullet)
    for i, j in enumerate(REVOLUTE_JOINT_INDEX):
        info = bullet.getJointInfo(body, j)
        assert info[2] == pybullet.JOINT_REVOLUTE and info[1] == f"joint{i + 1}".encode()
        assert (info[8], info[9], info[10], info[11]) == pytest.approx(
            (model.q_min[i], model.q_max[i], model.tau_max[i], model.qd_max[i]))
        dyn = bullet.getDynamicsInfo(body, PYBULLET_LINK_INDEX[f"link{i + 1}"])
        assert dyn[0] == pytest.approx(model.mass[i])
        # Every default inertia is realisable, so PyBullet keeps it (it zeroes bad ones).
        np.testing.assert_allclose(dyn[2], np.diag(model.inertia[i]), rtol=1e-12)
    assert bullet.getDynamicsInfo(body, PYBULLET_LINK_INDEX["ee"])[0] == 0.0


def test_urdf_parser_py_loads():
    urdf = pytest.importorskip("urdf_parser_py.urdf")
    robot = urdf.URDF.from_xml_string(REPO_URDF.read_bytes())
    assert [j.name for j in robot.joints if j.type == "revolute"] == [f"joint{i}" for i in range(1, 8)]


def test_payload_link_when_model_has_one(model, bullet, tmp_path):
    heavy = model.replace(payload_mass=2.0, payload_offset=[0.0, 0.0, 0.05])
    body = load(bullet, write_urdf(heavy, tmp_path / "heavy.urdf"))
    assert bullet.getDynamicsInfo(body, PYBULLET_LINK_INDEX["payload"])[0] == 2.0
