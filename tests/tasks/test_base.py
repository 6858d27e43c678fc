"""tasks/base.py: the reference (interpolation, holding), the model key, the joint_limits option, weights."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cobot7_env.model import Model
from cobot7_env.model import kinematics as kin
from cobot7_env.tasks.base import JOINT_LIMITS, RewardWeights, check_joint_limits, hermite, model_key
from cobot7_env.tasks.track import paper_reference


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


def _hermite_per_tick(t_knots, y, yd, ydd, t):
    """The textbook form: the Hermite coefficients computed at every time (the reference)."""
    from cobot7_env.tasks.base import _QUINTIC

    i = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    h = (t_knots[i + 1] - t_knots[i])[:, None]
    s = (t - t_knots[i])[:, None] / h
    pw = np.cumprod(np.concatenate([np.ones_like(s), np.repeat(s, 5, axis=1)], axis=1), axis=1)  # s^k by products
    dpw = np.arange(6) * np.concatenate([np.zeros_like(s), pw[:, :5]], axis=1)
    ddpw = np.arange(6) * np.arange(-1, 5) * np.concatenate([np.zeros_like(s), np.zeros_like(s),
                                                             pw[:, :4]], axis=1)
    terms = np.stack([y[i], h * yd[i], h * h * ydd[i], y[i + 1], h * yd[i + 1],
                      h * h * ydd[i + 1]], axis=1)
    coeff = np.einsum("bk,mbj->mkj", _QUINTIC, terms)
    return (np.einsum("mk,mkj->mj", pw, coeff), np.einsum("mk,mkj->mj", dpw, coeff) / h,
            np.einsum("mk,mkj->mj", ddpw, coeff) / (h * h))


def test_the_powers_are_repeated_products_not_pow():
    # s^k = s^(k-1) * s: IEEE products, the same bits in numpy and C on every machine (numpy's
    # power calls SVML's pow on AVX-512 and libm's elsewhere)
    from cobot7_env.tasks.base import _powers

    s = np.random.default_rng(5).uniform(0.0, 1.0, (1000, 1))
    pw = _powers(s)
    assert pw[:, 0].tolist() == [1.0] * 1000 and pw[:, 1].tobytes() == s[:, 0].tobytes()
    for k in range(2, 6):
        assert pw[:, k].tobytes() == (pw[:, k - 1] * s[:, 0]).tobytes()
    np.testing.assert_allclose(pw, s ** np.arange(6), rtol=1e-15, atol=0)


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
    from cobot7_env.tasks.base import _QUINTIC, _hermite_eval, _powers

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
        pw = _powers((t - tk[i])[:, None] / h)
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


def test_reward_weights_are_bounded_where_a_product_would_overflow():
    from cobot7_env.tasks.base import MAX_REWARD_WEIGHT
    from cobot7_env.tasks.reach import ReachRewardWeights

    assert ReachRewardWeights(position=-MAX_REWARD_WEIGHT).position == -MAX_REWARD_WEIGHT
    with pytest.raises(ValueError, match=r"ReachRewardWeights.position: expected a finite real number in "
                                         r"\[-1e\+06, 1e\+06\] \(a larger weight overflows the reward\), got 1e\+308"):
        ReachRewardWeights(position=1e308)
    import gymnasium as gym

    with pytest.raises(ValueError, match="reward_effort_weight: expected a finite real number in"):
        gym.make("cobot7/TrackLine-v0", reward_effort_weight=-2e6)


def test_a_reference_longer_than_the_bound_is_refused_before_it_is_allocated(model):
    from cobot7_env.motion.cases import paper_case
    from cobot7_env.tasks.base import make_reference

    with pytest.raises(ValueError, match=r"trajectory.t_f = 3.0 s: ~3x10\^9 ticks of reference at dt = 1e-09 s"):
        make_reference(model, paper_case("line"), model.q_mid, dt=1e-9)
