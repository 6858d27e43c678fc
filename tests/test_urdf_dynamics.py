"""Dynamics against an independent oracle: PyBullet's own algorithms on the generated URDF."""
from __future__ import annotations

import numpy as np
import pybullet

from cobot7_env.model import dynamics as dyn
from cobot7_env.export.urdf import REPO_URDF, write_urdf

from .conftest import random_q


def load(bullet, path=REPO_URDF):
    return bullet.loadURDF(str(path), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)


def _pb_mass_matrix(bullet, body, q):
    return np.array(bullet.calculateMassMatrix(body, list(q)))


def _pb_id(bullet, body, q, qd, qdd):
    return np.array(bullet.calculateInverseDynamics(body, list(q), list(qd), list(qdd)))


def test_mass_matrix_matches_pybullet(model, bullet):
    body = load(bullet)
    for q in random_q(model, 200, seed=21):
        M_pb = _pb_mass_matrix(bullet, body, q)
        M = dyn.mass_matrix(model, q)
        assert np.abs(M - M_pb).max() <= 1e-9 * np.abs(M_pb).max()


def test_inverse_dynamics_matches_pybullet(model, bullet):
    bullet.setGravity(*model.gravity)
    body = load(bullet)
    rng = np.random.default_rng(22)
    for q in random_q(model, 200, seed=23):
        qd, qdd = rng.normal(0, 1.0, 7), rng.normal(0, 3.0, 7)
        np.testing.assert_allclose(dyn.rnea(model, q, qd, qdd), _pb_id(bullet, body, q, qd, qdd), atol=1e-9)


def test_gravity_matches_pybullet(model, bullet):
    bullet.setGravity(*model.gravity)
    body = load(bullet)
    for q in random_q(model, 100, seed=24):
        np.testing.assert_allclose(dyn.compute_gravity(model, q), _pb_id(bullet, body, q, [0.0] * 7, [0.0] * 7), atol=1e-9)


def test_payload_matches_pybullet_point_mass_link(model, bullet, tmp_path):
    """A 2 kg point mass on a fixed link in the URDF == the model's payload parameters."""
    heavy = model.replace(payload_mass=2.0, payload_offset=[0.01, -0.02, 0.06])
    bullet.setGravity(*model.gravity)
    body = load(bullet, write_urdf(heavy, tmp_path / "payload.urdf"))
    rng = np.random.default_rng(25)
    for q in random_q(model, 50, seed=26):
        qd, qdd = rng.normal(size=7), rng.normal(size=7)
        M_pb = _pb_mass_matrix(bullet, body, q)
        assert np.abs(dyn.mass_matrix(heavy, q) - M_pb).max() <= 1e-9 * np.abs(M_pb).max()
        np.testing.assert_allclose(dyn.rnea(heavy, q, qd, qdd), _pb_id(bullet, body, q, qd, qdd), atol=1e-9)
        # and the payload really changed something
        assert np.abs(dyn.rnea(model, q, qd, qdd) - dyn.rnea(heavy, q, qd, qdd)).max() > 1e-3


def test_paper_inertias_are_refused_by_pybullet(tmp_path, bullet):
    """SPEC section 1: Table 3 as printed breaks the triangle inequality and PyBullet zeroes it,
    which is why the default model repairs links 2 and 3."""
    from cobot7_env.model import Model
    from cobot7_env.export.urdf import PYBULLET_LINK_INDEX, urdf_string

    paper = Model.load(variant="paper")
    path = tmp_path / "paper.urdf"
    path.write_text(urdf_string(paper))
    body = load(bullet, path)
    inertia_link2 = bullet.getDynamicsInfo(body, PYBULLET_LINK_INDEX["link2"])[2]
    assert not np.allclose(inertia_link2, [0.11, 0.1, 0.007])
