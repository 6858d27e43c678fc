"""tasks/base.py: the reference (interpolation, holding), features, the observation layout, weights."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cobot7_env.model import Model
from cobot7_env.model import kinematics as kin
from cobot7_env.tasks.base import (JOINT_LIMITS, JOINT_POSITIONS, JOINT_VELOCITIES, LIMIT_CONTACT_TOL_RAD,
                                   LIMIT_ZONE, RewardWeights, check_joint_limits, features, hermite,
                                   joint_state_from_obs, limit_closeness, limit_contacts, model_key)
from cobot7_env.tasks.reach import ReachTask
from cobot7_env.tasks.track import TrackTask, paper_reference


def test_hermite_reproduces_a_quintic():
    t_knots = np.linspace(0.0, 1.0, 5)
    c = np.array([0.3, -1.0, 2.0, 0.5, -0.7, 0.2])
    y = lambda t: np.polyval(c, t)[:, None]  # noqa: E731
    dy, ddy = np.polyder(c), np.polyder(c, 2)
    t = np.linspace(0.0, 1.0, 101)
    val, d1, d2 = hermite(t_knots, y(t_knots), np.polyval(dy, t_knots)[:, None],
                          np.polyval(ddy, t_knots)[:, None], t)
    np.testing.assert_allclose(val, y(t), atol=1e-12)
    np.testing.assert_allclose(d1[:, 0], np.polyval(dy, t), atol=1e-10)
    np.testing.assert_allclose(d2[:, 0], np.polyval(ddy, t), atol=1e-8)


def test_reference_follows_the_path_and_holds_at_the_end(model):
    _, ref = paper_reference(model, "line", 1e-3)
    p = np.array([kin.fk_fast(model, q)[:3, 3] for q in ref.q])
    # CLIK's own lag (K = 100 1/s, ~3e-7 m on this path) plus the interpolation between its knots
    assert np.linalg.norm(p - ref.eta[:, :3], axis=1).max() < 1e-6
    q_end, qd_end, qdd_end = ref.joint(ref.n + 10)
    np.testing.assert_array_equal(q_end, ref.q[-1])
    assert not qd_end.any() and not qdd_end.any()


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


def test_check_joint_limits():
    assert JOINT_LIMITS == ("terminate", "enforce") and all(check_joint_limits(v) == v for v in JOINT_LIMITS)
    with pytest.raises(ValueError, match=r"joint_limits: expected one of \('terminate', 'enforce'\), got 'clamp'"):
        check_joint_limits("clamp")
    with pytest.raises(TypeError, match="joint_limits: expected one of .* got None"):
        check_joint_limits(None)


def test_reward_weights_validate():
    @dataclasses.dataclass(frozen=True)
    class W(RewardWeights):
        a: float = 1

    assert W().a == 1.0 and isinstance(W().a, float)
    with pytest.raises(ValueError, match="W.a"):
        W(a=float("nan"))
    with pytest.raises(TypeError, match="W.a"):
        W(a="heavy")


def test_model_key_tells_models_apart(model):
    assert model_key(model) == model_key(Model.default())
    assert model_key(model) != model_key(model.replace(payload_mass=1.0))


def test_features_equal_the_kinematics_functions_bit_for_bit(model):
    from cobot7_env.tasks.base import features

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


def _hermite_per_tick(t_knots, y, yd, ydd, t):
    """The textbook form: the Hermite coefficients computed at every time (the reference)."""
    from cobot7_env.tasks.base import _QUINTIC

    i = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    h = (t_knots[i + 1] - t_knots[i])[:, None]
    s = (t - t_knots[i])[:, None] / h
    pw = s ** np.arange(6)
    dpw = np.arange(6) * np.concatenate([np.zeros_like(s), pw[:, :5]], axis=1)
    ddpw = np.arange(6) * np.arange(-1, 5) * np.concatenate([np.zeros_like(s), np.zeros_like(s),
                                                             pw[:, :4]], axis=1)
    terms = np.stack([y[i], h * yd[i], h * h * ydd[i], y[i + 1], h * yd[i + 1],
                      h * h * ydd[i + 1]], axis=1)
    coeff = np.einsum("bk,mbj->mkj", _QUINTIC, terms)
    return (np.einsum("mk,mkj->mj", pw, coeff), np.einsum("mk,mkj->mj", dpw, coeff) / h,
            np.einsum("mk,mkj->mj", ddpw, coeff) / (h * h))


def test_hermite_per_interval_equals_per_tick_to_the_bit():
    from cobot7_env.tasks.base import hermite

    rng = np.random.default_rng(7)
    for trial in range(30):
        n = int(rng.integers(3, 500))
        tk = np.cumsum(rng.uniform(0.005, 0.02, n))
        y, yd, ydd = (rng.normal(size=(n, 7)) for _ in range(3))
        y[trial % n] = -0.0  # signed zeros too: compared as bytes
        t = np.linspace(tk[0] - 0.01, tk[-1] + 0.01, int(rng.integers(10, 3000)))
        for a, b in zip(hermite(tk, y, yd, ydd, t), _hermite_per_tick(tk, y, yd, ydd, t)):
            assert a.tobytes() == b.tobytes(), trial


def test_the_compiled_hermite_evaluation_equals_numpys_to_the_bit():
    # _c7.hermite_eval (csrc/c7task.c) against _hermite_eval, the einsum form, on every dimension
    # it takes (two or more; one stays numpy's), signed zeros and times outside the knots included
    from cobot7_env import _c7
    from cobot7_env.tasks.base import _QUINTIC, _hermite_eval

    rng = np.random.default_rng(11)
    for dims in (2, 3, 7, 9):
        n, m = int(rng.integers(3, 200)), int(rng.integers(1, 900))
        tk = np.cumsum(rng.uniform(0.005, 0.02, n))
        y, yd, ydd = (rng.normal(size=(n, dims)) * np.exp(rng.normal(size=(n, dims))) for _ in range(3))
        y[n // 2] = -0.0
        t = np.sort(rng.uniform(tk[0] - 0.01, tk[-1] + 0.01, m))
        i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, n - 2)
        hk = (tk[1:] - tk[:-1])[:, None]
        terms = np.stack([y[:-1], hk * yd[:-1], hk * hk * ydd[:-1], y[1:], hk * yd[1:], hk * hk * ydd[1:]], axis=1)
        coeff = np.einsum("bk,mbj->mkj", _QUINTIC, terms)
        h = hk[i]
        pw = ((t - tk[i])[:, None] / h) ** np.arange(6)
        got = [np.empty((m, dims)) for _ in range(3)]
        _c7.hermite_eval(pw, coeff, i.astype(np.float64), h, *got, m, dims, n - 1)
        for a, b in zip(got, _hermite_eval(pw, coeff[i], h)):
            assert a.tobytes() == b.tobytes(), dims
        for a, b in zip(hermite(tk, y, yd, ydd, t), got):  # and hermite() takes that path
            assert a.tobytes() == b.tobytes(), dims
    with pytest.raises(ValueError, match=r"index\[0\] = 5.0 is not an interval of 0..4"):
        _c7.hermite_eval(np.zeros(6), np.zeros(6 * 2 * 5), np.array([5.0]), np.ones(1), np.empty(2),
                         np.empty(2), np.empty(2), 1, 2, 5)
    with pytest.raises(ValueError, match="coeff must hold 60 float64 values"):
        _c7.hermite_eval(np.zeros(6), np.zeros(6), np.zeros(1), np.ones(1), np.empty(2), np.empty(2),
                         np.empty(2), 1, 2, 5)


def test_the_compiled_features_equal_numpys_to_the_bit(model):
    # _c7.features (csrc/c7task.c) through features() against _features_ref, the numpy form, on
    # random states in and beyond the limits, at every kind of tick
    from cobot7_env.tasks.base import _features_ref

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
