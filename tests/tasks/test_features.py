"""tasks/features.py: the features of a state against a reference (the model formulas, the
compiled path's bits), the observation layout, and the joint-limit terms."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.tasks.features import (JOINT_POSITIONS, JOINT_VELOCITIES, LIMIT_CONTACT_TOL_RAD, LIMIT_ZONE,
                                       features, joint_state_from_obs, limit_closeness, limit_contacts)
from cobot7_env.tasks.reach import ReachTask
from cobot7_env.tasks.track import TrackTask, paper_reference


@pytest.mark.parametrize("make_task", [lambda m: TrackTask(m, "line"), lambda m: ReachTask(m)])
def test_observation_layout_inverts_to_the_joint_state(model, make_task):
    task = make_task(model)
    task.reset(np.random.default_rng(0))
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(model.q_min, model.q_max), rng.normal(size=7)
    f = features(model, q, qd, task.reference, 7)
    obs = task.get_obs(f, f)
    vec = obs["observation"] if isinstance(obs, dict) else obs
    np.testing.assert_array_equal(vec[JOINT_POSITIONS], f.q_norm.astype(np.float32))
    np.testing.assert_array_equal(vec[JOINT_VELOCITIES], f.qd_norm.astype(np.float32))
    q_back, qd_back = joint_state_from_obs(model, vec.astype(np.float64))
    np.testing.assert_allclose(q_back, q, atol=4e-7 * np.max(model.q_max - model.q_min))  # float32
    np.testing.assert_allclose(qd_back, qd, rtol=1e-6, atol=1e-7)


def test_features_use_the_model_formulas(model):
    _, ref = paper_reference(model, "circle", 1e-3)
    q = ref.q[1234] + 0.01
    f = features(model, q, np.zeros(7), ref, 1234)
    np.testing.assert_array_equal(f.margin, kin.limit_margin(model, q))
    np.testing.assert_array_equal(f.eta2, kin.rpy_from_rotation(kin.fk_fast(model, q)[:3, :3]))
    np.testing.assert_array_equal(f.orientation_error, kin.wrap_angle(ref.eta[1234, 3:] - f.eta2))
    assert f.angle == pytest.approx(float(kin.rotation_angle(kin.fk_fast(model, q)[:3, :3], ref.R[1234])))


def test_limit_closeness():
    assert limit_closeness(np.full(7, 0.5)) == 0.0
    assert limit_closeness(np.r_[0.0, np.full(6, 0.5)]) == 1.0
    assert limit_closeness(np.r_[LIMIT_ZONE / 2, np.full(6, 0.5)]) == pytest.approx(0.25)


def test_limit_contacts_count_the_joints_on_a_stop(model):
    q = 0.5 * (model.q_min + model.q_max)
    assert limit_contacts(model, q) == 0
    q[0], q[3] = model.q_max[0] - 0.5 * LIMIT_CONTACT_TOL_RAD, model.q_min[3] - 0.2  # on, and past
    q[5] = model.q_max[5] - 2 * LIMIT_CONTACT_TOL_RAD  # near, not on
    assert limit_contacts(model, q) == 2


def test_features_equal_the_kinematics_functions_bit_for_bit(model):
    from cobot7_env.tasks.features import features

    q0, ref = paper_reference(model, "line", 1e-3)
    rng = np.random.default_rng(3)
    for tick in (0, 7, 1500, ref.n + 5):
        q, qd = q0 + rng.normal(0.0, 0.2, 7), rng.normal(0.0, 1.0, 7)
        f, i = features(model, q, qd, ref, tick), ref.index(tick)
        T = kin.fk_fast(model, q)
        eta2 = kin.rpy_from_rotation(T[:3, :3], strict=False)
        np.testing.assert_array_equal(f.eta2, eta2)
        np.testing.assert_array_equal(f.orientation_error, kin.wrap_angle(ref.eta[i, 3:] - eta2))
        np.testing.assert_array_equal(f.margin, kin.limit_margin(model, q))
        np.testing.assert_array_equal(f.v, kin.jacobian_fast(model, q)[:3] @ qd)
        np.testing.assert_array_equal(f.q_norm, 2.0 * (q - model.q_mid) / (model.q_max - model.q_min))
        assert f.angle == float(kin.rotation_angle(T[:3, :3], ref.R[i]))
        g = features(model, list(q), list(qd), ref, tick)  # not float64 arrays: the checked path
        np.testing.assert_array_equal(g.margin, f.margin)


def test_the_compiled_features_equal_numpys_to_the_bit(model):
    # _c7.features (csrc/c7task.c) through features() against _features_ref, the numpy form, on
    # random states in and beyond the limits, at every kind of tick
    from cobot7_env.tasks.features import _features_ref

    for case in ("line", "circle"):
        q0, ref = paper_reference(model, case, 1e-3)
        rng = np.random.default_rng(17)
        for k in range(200):
            q = q0 + rng.normal(0.0, 0.5 if k % 2 else 2.0, 7)
            qd = rng.normal(0.0, 2.0, 7)
            if k == 0:
                q = model.q_min.copy()  # on the limits: margins of zero
            tick = int(rng.integers(0, ref.n + 20))
            f, g = features(model, q, qd, ref, tick), _features_ref(model, q, qd, ref, tick)
            for name in ("q_norm", "qd_norm", "p", "eta2", "position_error", "orientation_error", "margin",
                         "eta_d_dot", "v"):
                assert getattr(f, name).tobytes() == getattr(g, name).tobytes(), (name, k)
            assert np.float64(f.angle).tobytes() == np.float64(g.angle).tobytes() and f.phase == g.phase
    q = q0.copy()
    q[2] = np.inf  # the compiled call refuses it: the checked path names q
    with pytest.raises(ValueError, match="q"):
        features(model, q, np.zeros(7), ref, 0)
