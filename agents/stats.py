"""Aggregate statistics across training seeds, as rliable computes them (Agarwal et al., NeurIPS
2021, "Deep RL at the edge of the statistical precipice"): the interquartile mean (:func:`iqm`),
stratified bootstrap confidence intervals (:func:`stratified_bootstrap_ci`), the probability of
improvement (:func:`probability_of_improvement`) and performance profiles
(:func:`performance_profile`).

These are rliable 1.2.0's estimators written in numpy alone (no extra): rliable installs here but
does not import (it needs ``arch<8``; arch 7.2.0, the newest allowed, fails with pandas 3, and
nothing else pins pandas), it would add arch, pandas, seaborn and statsmodels for about 100 lines of
arithmetic, and its bootstrap draws from numpy's *global* random state, ignoring its
``random_state`` argument. The tests compare these functions with rliable (and scipy) wherever those
are installed, and with known answers always.

Scores are laid out as rliable takes them: an array-like of shape ``(runs, tasks)`` (one row per
run, e.g. a training seed; one column per task; nested lists too) or 1-D (one task); or, for tasks
whose run counts differ, a mapping task -> 1-D array of run scores (a statistic then receives the
list of the tasks' arrays, in the mapping's order).

Conventions, all rliable's:

- IQM: the mean of the sorted pooled scores with ``int(0.25 * n)`` dropped at each end (scipy's
  ``trim_mean(x, 0.25)``): 0..99 -> the mean of 25..74; 10 scores -> the middle 6; 3 or fewer -> the mean.
- Bootstrap: resample runs with replacement within each task (stratified; the tasks stay fixed);
  percentile interval, ``np.percentile`` (linear) at ``alpha / 2`` and ``1 - alpha / 2`` of ``reps``
  resampled statistics. Defaults: :data:`DEFAULT_REPS` (rliable's ``get_interval_estimates``) and
  :data:`PROFILE_REPS` for profiles (rliable's ``create_performance_profile``).
- Random stream: numpy's legacy ``RandomState(seed)``, whose stream numpy keeps fixed across
  versions (NEP 19), drawn in rliable's order (per resample, each input's ``(runs, tasks)`` index
  array in turn), so rliable after ``np.random.seed(seed)`` gets the same resamples and the same
  interval. ``seed`` is an int, a sequence of ints or a RandomState.

Sign convention: every function takes a higher score as better, as rliable does. A lower-is-better
metric (a position error) needs nothing for :func:`iqm` and its interval (IQM(-x) = -IQM(x));
:func:`probability_of_improvement` and :func:`performance_profile` take ``higher_is_better=False``,
which equals rliable on the negated scores (and taus): P(X < Y), ties 1/2, and the fraction of runs
with a score *below* tau.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError

#: Resamples of an interval estimate (rliable's ``get_interval_estimates`` default).
DEFAULT_REPS = 50_000
#: Resamples of a performance profile's bands (rliable's ``create_performance_profile`` default).
PROFILE_REPS = 2_000
#: The fraction trimmed at each end by the interquartile mean.
IQM_TRIM = 0.25
_CHUNK = 1 << 21  # resampled values (or comparisons) held in memory at once


class Interval(NamedTuple):
    """A point estimate and its confidence interval (floats, or arrays for a vector statistic)."""

    point: float | np.ndarray
    low: float | np.ndarray
    high: float | np.ndarray


# --- inputs ----------------------------------------------------------------------------------------


def _matrices(scores, name: str = "scores") -> tuple[list[np.ndarray], str]:
    """(the ``(runs, tasks)`` matrices to resample, the layout: "1d", "2d" or "tasks")."""
    if isinstance(scores, Mapping):
        if not scores:
            raise Cobot7ValueError(f"{name}: no task")
        mats = [_check(np.asarray(s, dtype=float), f"{name}[{k!r}]") for k, s in scores.items()]
        if any(m.ndim != 1 for m in mats):
            raise Cobot7ValueError(f"{name}: each task of a mapping must be a 1-D array of run scores")
        return [m[:, None] for m in mats], "tasks"
    try:
        arr = _check(np.asarray(scores, dtype=float), name)
    except ValueError as exc:
        if isinstance(exc, Cobot7ValueError):
            raise
        raise Cobot7ValueError(
            f"{name}: not an array of numbers ({exc}); tasks with different run "
            "counts go as a mapping task -> run scores"
        ) from None
    if arr.ndim == 1:
        return [arr[:, None]], "1d"
    if arr.ndim == 2:
        return [arr], "2d"
    raise Cobot7ValueError(
        f"{name}: expected a (runs, tasks) array, a 1-D array or a mapping task -> run scores, got shape {arr.shape}"
    )


def _check(arr: np.ndarray, name: str) -> np.ndarray:
    if arr.size == 0:
        raise Cobot7ValueError(f"{name}: no score")
    if not np.isfinite(arr).all():
        raise Cobot7ValueError(f"{name}: scores must be finite (got {arr[~np.isfinite(arr)][0]})")
    return arr


def _layout(mats: list[np.ndarray], layout: str):
    """The matrices back in the caller's layout (what a statistic receives)."""
    if layout == "1d":
        return mats[0][:, 0]
    if layout == "2d":
        return mats[0]
    return [m[:, 0] for m in mats]  # a mapping's tasks, in its order


def _random_state(seed) -> np.random.RandomState:
    if isinstance(seed, np.random.RandomState):
        return seed
    if isinstance(seed, np.random.Generator):
        raise Cobot7TypeError("seed: a Generator's stream is not rliable's; pass an int or a RandomState")
    return np.random.RandomState(seed)


def _check_args(reps: int, alpha: float) -> None:
    if int(reps) != reps or reps < 1:
        raise Cobot7ValueError(f"reps: expected a positive integer, got {reps!r}")
    if not 0.0 < alpha < 1.0:
        raise Cobot7ValueError(f"alpha: expected 0 < alpha < 1, got {alpha!r}")


# --- estimators ------------------------------------------------------------------------------------


def _pooled(scores) -> np.ndarray:
    mats, _ = _matrices(scores)
    return np.concatenate([m.ravel() for m in mats])


def iqm(scores) -> float:
    """The interquartile mean of all runs and tasks pooled (rliable's ``aggregate_iqm``)."""
    return float(_iqm_rows(_pooled(scores)[None])[0])


def _iqm_rows(rows: np.ndarray) -> np.ndarray:
    n = rows.shape[1]
    k = int(IQM_TRIM * n)
    return np.sort(rows, axis=1)[:, k : n - k].mean(axis=1)


def _mean_rows(rows: np.ndarray) -> np.ndarray:
    return rows.mean(axis=1)


#: Statistics with a vectorized form: function of the pooled resamples, shape (reps, values) -> (reps,).
_POOLED = {iqm: _iqm_rows, np.mean: _mean_rows}


def _bootstrap(
    mats: list[np.ndarray],
    rs: np.random.RandomState,
    reps: int,
    stat: Callable[[list[np.ndarray]], np.ndarray],
    cost: int = 1,
) -> np.ndarray:
    """``stat`` of ``reps`` stratified resamples of ``mats``: ``stat`` takes the list of resampled
    matrices, each ``(chunk, runs, tasks)``, and returns ``(chunk, ...)``; ``cost`` is its memory per
    resampled value. Per resample the indices of each matrix are drawn in turn (rliable's order);
    one ``randint`` over an array of bounds draws the same stream as those draws one by one."""
    highs = np.concatenate([np.full(m.size, m.shape[0]) for m in mats])
    chunk = max(1, _CHUNK // (highs.size * cost))
    out = []
    for start in range(0, reps, chunk):
        c = min(chunk, reps - start)
        idx = rs.randint(0, highs, size=(c, highs.size))
        resampled, off = [], 0
        for m in mats:
            n, t = m.shape
            resampled.append(m[idx[:, off : off + n * t].reshape(c, n, t), np.arange(t)])
            off += n * t
        out.append(np.asarray(stat(resampled), dtype=float))
    return np.concatenate(out)


def _percentile_interval(point, values: np.ndarray, alpha: float) -> Interval:
    size = 1.0 - alpha
    tail = (1.0 - size) / 2  # computed as arch computes it, for the same percentiles
    low, high = np.percentile(values, [100 * tail, 100 * (1.0 - tail)], axis=0)
    if np.ndim(point) == 0:
        return Interval(float(point), float(low), float(high))
    return Interval(np.asarray(point, dtype=float), low, high)


def stratified_bootstrap_ci(
    scores_by_task, statistic: Callable = iqm, reps: int = DEFAULT_REPS, seed=0, alpha: float = 0.05
) -> Interval:
    """``statistic`` of ``scores_by_task`` and its ``1 - alpha`` stratified bootstrap interval.

    ``statistic`` receives scores in the caller's layout (see the module docstring) and returns a
    number or a 1-D array; :func:`iqm` and ``np.mean`` (the pooled mean) run vectorized. With a
    2-D array and ``seed`` s this is rliable's ``get_interval_estimates({k: scores}, statistic,
    reps=reps)`` after ``np.random.seed(s)``.
    """
    _check_args(reps, alpha)
    mats, layout = _matrices(scores_by_task, "scores_by_task")
    point = statistic(_layout(mats, layout))
    rs = _random_state(seed)
    if statistic in _POOLED:
        rows = _POOLED[statistic]
        values = _bootstrap(
            mats, rs, reps, lambda res: rows(np.concatenate([r.reshape(len(r), -1) for r in res], axis=1))
        )
    else:

        def each(res):
            return np.stack(
                [np.asarray(statistic(_layout([r[i] for r in res], layout)), dtype=float) for i in range(len(res[0]))]
            )

        values = _bootstrap(mats, rs, reps, each)
    return _percentile_interval(point, values, alpha)


def _pair_matrices(x, y) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(x, Mapping) or isinstance(y, Mapping):
        raise Cobot7TypeError("x, y: expected arrays (runs, tasks), not mappings")
    (mx,), _ = _matrices(x, "x")
    (my,), _ = _matrices(y, "y")
    if mx.shape[1] != my.shape[1]:
        raise Cobot7ValueError(
            f"x, y: expected arrays (runs, tasks) with the same tasks, got shapes {mx.shape} and {my.shape}"
        )
    return mx, my


def _improvement_rows(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 per resample, averaged over tasks: xs (R, n, T), ys (R, m, T)."""
    a, b = xs[:, :, None, :], ys[:, None, :, :]
    per_task = (a > b).mean(axis=(1, 2)) + 0.5 * (a == b).mean(axis=(1, 2))
    return per_task.mean(axis=1)


def probability_of_improvement(
    x, y, reps: int = DEFAULT_REPS, seed=0, alpha: float = 0.05, higher_is_better: bool = True
) -> Interval:
    """The probability that a run of X scores better than a run of Y on the same task, averaged over
    tasks, and its ``1 - alpha`` bootstrap interval (rliable's ``probability_of_improvement``).

    ``x`` is ``(runs_x, tasks)``, ``y`` is ``(runs_y, tasks)`` (1-D: one task). Per task the estimate
    is the Mann-Whitney U of X over Y divided by ``runs_x * runs_y``: the fraction of pairs where X's
    score is higher, ties counting 1/2, so two identical samples give 0.5. The interval resamples
    the runs of X and of Y independently within each task (rliable's
    ``StratifiedIndependentBootstrap``: ``get_interval_estimates({k: (x, y)}, ...)``).
    ``higher_is_better=False``: the fraction of pairs where X's score is lower.
    """
    _check_args(reps, alpha)
    mx, my = _pair_matrices(x, y)
    if not higher_is_better:
        mx, my = -mx, -my
    point = float(_improvement_rows(mx[None], my[None])[0])
    values = _bootstrap(
        [mx, my], _random_state(seed), reps, lambda res: _improvement_rows(*res), cost=max(mx.shape[0], my.shape[0])
    )
    return _percentile_interval(point, values, alpha)


def _profile_rows(rows: np.ndarray, taus: np.ndarray) -> np.ndarray:
    return (rows[:, :, None] > taus[None, None, :]).mean(axis=1)


def performance_profile(
    scores, taus, reps: int = PROFILE_REPS, seed=0, alpha: float = 0.05, higher_is_better: bool = True
) -> Interval:
    """The fraction of runs (all tasks pooled) with a score above each tau, and its ``1 - alpha``
    stratified bootstrap band (rliable's ``create_performance_profile``, score distributions).
    ``higher_is_better=False``: the fraction with a score *below* each tau. Arrays of len(taus)."""
    _check_args(reps, alpha)
    mats, _ = _matrices(scores)
    taus = np.asarray(taus, dtype=float).ravel()
    if taus.size == 0 or not np.isfinite(taus).all():
        raise Cobot7ValueError("taus: expected a non-empty 1-D array of finite thresholds")
    sign = 1.0 if higher_is_better else -1.0
    mats, taus = [sign * m for m in mats], sign * taus
    point = _profile_rows(np.concatenate([m.ravel() for m in mats])[None], taus)[0]
    values = _bootstrap(
        mats,
        _random_state(seed),
        reps,
        lambda res: _profile_rows(np.concatenate([r.reshape(len(r), -1) for r in res], axis=1), taus),
        cost=taus.size,
    )
    return _percentile_interval(point, values, alpha)
