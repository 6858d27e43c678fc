"""cobot7_agents.stats: rliable's estimators on synthetic data with known answers, and against
rliable and scipy where they are installed (the rliable comparisons are equal to the bit: same
random stream, same order)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from cobot7_agents import stats
from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError


def test_iqm_trims_a_quarter_at_each_end_as_scipy_trim_mean():
    assert stats.iqm(np.arange(100.0)) == pytest.approx(np.mean(np.arange(25, 75))) == 49.5
    assert stats.iqm(np.random.RandomState(0).permutation(100).astype(float)) == 49.5
    assert stats.iqm(np.arange(10.0)) == pytest.approx(np.mean(np.arange(2, 8)))  # int(2.5) = 2 cut each side
    assert stats.iqm([0.0, 1.0, 11.0]) == 4.0  # int(0.75) = 0: the plain mean
    assert stats.iqm([[0.0, 99.0], [1.0, 2.0], [3.0, -50.0]]) == 1.5  # (runs, tasks), pooled
    assert stats.iqm({"a": [0.0, 1.0], "b": [2.0, 3.0, 100.0]}) == 2.0  # tasks of 2 and 3 runs, pooled
    scipy_stats = pytest.importorskip("scipy.stats")
    r = np.random.RandomState(1)
    for n in (1, 2, 3, 4, 5, 7, 10, 33):
        x = r.standard_normal((n, 3))
        assert stats.iqm(x) == pytest.approx(scipy_stats.trim_mean(x, 0.25, axis=None), abs=1e-12)


def test_probability_of_improvement_known_answers():
    x, y = np.arange(5.0) + 10, np.arange(4.0)
    assert stats.probability_of_improvement(x, y, reps=200) == (1.0, 1.0, 1.0)
    assert stats.probability_of_improvement(y, x, reps=200) == (0.0, 0.0, 0.0)
    same = np.random.RandomState(2).rand(6, 3)
    assert stats.probability_of_improvement(same, same, reps=200).point == 0.5
    # ties count 1/2: pairs (1 vs 2) lose, (2 vs 2) tie -> 0.25; lower is better -> 0.75
    assert stats.probability_of_improvement([1.0, 2.0], [2.0], reps=10).point == 0.25
    assert stats.probability_of_improvement([1.0, 2.0], [2.0], reps=10, higher_is_better=False).point == 0.75
    # averaged over tasks: one task won, one lost
    assert stats.probability_of_improvement([[1.0, 0.0]] * 3, [[0.0, 1.0]] * 2, reps=10).point == 0.5
    scipy_stats = pytest.importorskip("scipy.stats")
    r = np.random.RandomState(3)
    a, b = r.randint(0, 4, 9).astype(float), r.randint(0, 4, 7).astype(float)  # many ties
    u = scipy_stats.mannwhitneyu(a, b, alternative="greater").statistic
    assert stats.probability_of_improvement(a, b, reps=10).point == pytest.approx(u / (9 * 7))


def test_a_constant_score_has_a_point_interval():
    for est in (stats.stratified_bootstrap_ci(np.full(5, 0.1), reps=500),
                stats.stratified_bootstrap_ci(np.full((4, 3), 0.7), np.mean, reps=500)):
        assert est.low == est.high == pytest.approx(est.point)
    prof = stats.performance_profile(np.full(6, 0.5), [0.0, 0.5, 1.0], reps=200)
    assert prof.point.tolist() == prof.low.tolist() == prof.high.tolist() == [1.0, 0.0, 0.0]
    # stratified: runs are resampled within each task, so per-task constants give a point too
    est = stats.stratified_bootstrap_ci({"a": np.zeros(3), "b": np.ones(2)}, lambda t: np.mean(np.concatenate(t)),
                                        reps=300)
    assert est == (0.4, 0.4, 0.4)


def test_the_bootstrap_interval_of_a_normal_mean_covers_it_95_percent_of_the_time():
    r = np.random.RandomState(12345)
    hits = [stats.stratified_bootstrap_ci(r.normal(3.0, 2.0, 30), np.mean, reps=1000, seed=i)
            for i in range(400)]
    coverage = np.mean([lo <= 3.0 <= hi for _, lo, hi in hits])
    assert 0.92 <= coverage <= 0.98, coverage  # the percentile interval runs a little short at n = 30
    narrower = stats.stratified_bootstrap_ci(r.normal(3.0, 2.0, 30), np.mean, reps=1000, alpha=0.5)
    wider = stats.stratified_bootstrap_ci(r.normal(3.0, 2.0, 30), np.mean, reps=1000, alpha=0.01)
    assert narrower.high - narrower.low < wider.high - wider.low


def test_deterministic_under_a_seed_and_vectorized_equals_generic():
    x = np.random.RandomState(4).rand(7, 2)
    a = stats.stratified_bootstrap_ci(x, stats.iqm, reps=3000, seed=11)
    assert a == stats.stratified_bootstrap_ci(x, stats.iqm, reps=3000, seed=11)
    assert a == stats.stratified_bootstrap_ci(x, stats.iqm, reps=3000, seed=np.random.RandomState(11))
    assert a != stats.stratified_bootstrap_ci(x, stats.iqm, reps=3000, seed=12)
    assert a.low < a.point < a.high
    generic = stats.stratified_bootstrap_ci(x, lambda s: stats.iqm(s), reps=3000, seed=11)
    assert generic == pytest.approx(a, abs=1e-12)
    seen = []
    stats.stratified_bootstrap_ci({"a": np.arange(3.0), "b": np.arange(5.0)},
                                  lambda t: seen.append([len(s) for s in t]) or 0.0, reps=4)
    assert seen == [[3, 5]] * 5  # the point, then each resample: in the caller's layout
    vec = stats.stratified_bootstrap_ci(x, lambda s: np.array([s.min(), s.max()]), reps=500)
    assert vec.point.shape == vec.low.shape == vec.high.shape == (2,)
    p = stats.probability_of_improvement(x[:, 0], x[:, 1], reps=500, seed=3)
    assert p == stats.probability_of_improvement(x[:, 0], x[:, 1], reps=500, seed=3)


def test_performance_profile_known_answers():
    scores, taus = np.arange(10.0), [-1.0, 4.5, 9.0]
    prof = stats.performance_profile(scores, taus, reps=500)
    assert prof.point.tolist() == [1.0, 0.5, 0.0]
    assert (prof.low <= prof.point).all() and (prof.point <= prof.high).all()
    assert prof.low[0] == prof.high[0] == 1.0 and 0.0 <= prof.low[1] < 0.5 < prof.high[1] <= 1.0
    lower = stats.performance_profile(scores, taus, reps=500, higher_is_better=False)
    assert lower.point.tolist() == [0.0, 0.5, 0.9]  # fraction of runs with a score below tau
    assert stats.performance_profile(np.arange(6.0).reshape(3, 2), [2.5], reps=10).point.tolist() == [0.5]


def test_bad_inputs_are_named():
    for bad, word in (([], "no score"), ([1.0, np.nan], "finite"), (np.zeros((2, 2, 2)), "shape"),
                      ([[1.0], [2.0, 3.0]], "as a mapping"), ({}, "no task"), ({"a": [[1.0]]}, "1-D")):
        with pytest.raises(Cobot7ValueError, match=word):
            stats.stratified_bootstrap_ci(bad, reps=10)
    with pytest.raises(Cobot7ValueError, match="reps"):
        stats.stratified_bootstrap_ci([1.0], reps=0)
    with pytest.raises(Cobot7ValueError, match="alpha"):
        stats.performance_profile([1.0], [0.0], alpha=1.0)
    with pytest.raises(Cobot7ValueError, match="same tasks"):
        stats.probability_of_improvement(np.zeros((3, 2)), np.zeros((3, 4)), reps=10)
    with pytest.raises(Cobot7TypeError, match="mappings"):
        stats.probability_of_improvement({"a": [1.0]}, [1.0], reps=10)
    with pytest.raises(Cobot7ValueError, match="taus"):
        stats.performance_profile([1.0], [])
    with pytest.raises(Cobot7TypeError, match="RandomState"):
        stats.stratified_bootstrap_ci([1.0], reps=2, seed=np.random.default_rng(0))


@pytest.fixture
def rliable():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rly = pytest.importorskip("rliable.library")
        metrics = pytest.importorskip("rliable.metrics")
    return rly, metrics


def test_equals_rliable_to_the_bit(rliable):
    rly, metrics = rliable
    r = np.random.RandomState(3)
    x, y = r.rand(7, 3), r.rand(4, 3)
    np.random.seed(5)
    point, ci = rly.get_interval_estimates({"a": x}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=2000)
    ours = stats.stratified_bootstrap_ci(x, stats.iqm, reps=2000, seed=5)
    assert ours.point == pytest.approx(point["a"][0], abs=1e-12)
    assert (ours.low, ours.high) == pytest.approx(tuple(ci["a"].ravel()), abs=1e-12)
    np.random.seed(7)
    point, ci = rly.get_interval_estimates({"a": (x + 0.2, y)}, metrics.probability_of_improvement, reps=2000)
    ours = stats.probability_of_improvement(x + 0.2, y, reps=2000, seed=7)
    assert ours == (point["a"], *ci["a"].ravel())
    np.random.seed(7)  # lower is better: rliable on the negated scores
    point, ci = rly.get_interval_estimates({"a": (-x, -y)}, metrics.probability_of_improvement, reps=500)
    assert stats.probability_of_improvement(x, y, reps=500, seed=7, higher_is_better=False) == (point["a"], *ci["a"].ravel())
    taus = np.linspace(0, 1, 11)
    np.random.seed(9)
    prof, bands = rly.create_performance_profile({"a": x}, taus, reps=500)
    ours = stats.performance_profile(x, taus, reps=500, seed=9)
    assert ours.point.tolist() == prof["a"].tolist()
    assert ours.low.tolist() == bands["a"][0].tolist() and ours.high.tolist() == bands["a"][1].tolist()
