"""tasks/track.py: random paths in their region, start poses and joint margins, weights, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.tasks.features import features
from cobot7_env.tasks.track import (PATH_MARGIN, RANDOM_REGION, START_MARGIN, TrackRewardWeights, TrackTask,
                                    random_reference, random_trajectory)


def test_random_paths_stay_in_their_region():
    rng = np.random.default_rng(0)
    for _ in range(20):
        traj = random_trajectory(rng)
        eta = traj.sample(np.linspace(0.0, traj.t_f, 101))[0]
        assert np.all(eta[:, :3] >= RANDOM_REGION[0] - 1e-12) and np.all(eta[:, :3] <= RANDOM_REGION[1] + 1e-12)


def test_random_reference_margins(model):
    rng = np.random.default_rng(3)
    for _ in range(3):
        q0, ref = random_reference(model, rng, 1e-3)
        assert kin.limit_margin(model, q0).min() >= START_MARGIN
        assert kin.limit_margin(model, ref.q).min() >= PATH_MARGIN
        assert np.all(np.abs(ref.qd) <= 0.5 * model.qd_max)


def test_paper_paths_start_identically(model):
    task = TrackTask(model, "circle")
    a, b = task.reset(np.random.default_rng(0)), task.reset(np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)


def test_weights_default_and_bad_path(model):
    assert TrackTask(model).weights == TrackRewardWeights()
    with pytest.raises(ValueError, match="path"):
        TrackTask(model, "zigzag")
    with pytest.raises(ValueError, match="joint_limits"):
        TrackTask(model, joint_limits="clamp")


def test_enforce_adds_the_limit_contact_term(model):
    assert TrackTask(model).reward_terms == ("position", "orientation", "effort", "limit", "alive")
    task = TrackTask(model, joint_limits="enforce", weights=TrackRewardWeights(limit_contact=0.5))
    assert task.reward_terms[-1] == "limit_contact"
    q0 = task.reset(np.random.default_rng(0))
    f = features(model, q0, np.zeros(7), task.reference, 0)
    reward, terms = task._get_rew(f, 0.0, False, None, {"limit_contacts": 3})
    assert terms["reward_limit_contact"] == -1.5 and reward == pytest.approx(sum(terms.values()))
