"""tasks/reach.py: goals in the region, reachable and far enough; batched rewards; bad input."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import kinematics as kin
from cobot7_env.motion.cases import CASE_POINTS
from cobot7_env.tasks.reach import GOAL_MIN_DISTANCE_M, GOAL_REGION, ReachRewardWeights, ReachTask


def test_goals_in_region_and_away_from_start(model):
    task = ReachTask(model)
    rng = np.random.default_rng(0)
    for _ in range(10):
        task.reset(rng)
        assert np.all(task.goal >= GOAL_REGION[0]) and np.all(task.goal <= GOAL_REGION[1])
        assert np.linalg.norm(task.goal - CASE_POINTS["line"][0]) >= GOAL_MIN_DISTANCE_M
        # the hidden reference ends at the goal
        np.testing.assert_allclose(task.reference.eta[-1, :3], task.goal, atol=1e-12)
        assert kin.limit_margin(model, task.reference.q).min() > 0


def test_compute_reward_sparse_batch(model):
    task = ReachTask(model, reward_type="sparse", distance_threshold=0.01)
    info = {"violation": False}
    achieved = np.array([[0.3, -0.4, 0.3], [0.3, -0.4, 0.3]])
    desired = np.array([[0.3, -0.4, 0.305], [0.3, -0.4, 0.32]])
    np.testing.assert_array_equal(task.compute_reward(achieved, desired, [info, info]), [0.0, -1.0])


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_enforce_adds_the_limit_contact_term(model, reward_type):
    plain, task = ReachTask(model, reward_type=reward_type), ReachTask(model, reward_type=reward_type,
                                                                      joint_limits="enforce")
    assert task.reward_terms == plain.reward_terms + ("limit_contact",)
    info = {"violation": False, "orientation_error_rad": 0.1, "effort": 0.2, "limit_closeness": 0.0}
    goal = np.array([0.3, -0.4, 0.3])
    base = plain.compute_reward(goal, goal, info)
    assert task.compute_reward(goal, goal, {**info, "limit_contacts": 2}) == base - 2 * task.weights.limit_contact
    with pytest.raises(ValueError, match="limit_contacts"):
        task.compute_reward(goal, goal, info)
    if reward_type == "sparse":
        assert task.compute_reward(goal, goal, None) == 0.0


def test_bad_arguments(model):
    assert ReachTask(model).weights == ReachRewardWeights()
    with pytest.raises(ValueError, match="joint_limits"):
        ReachTask(model, joint_limits="clamp")
    with pytest.raises(ValueError, match="reward_type"):
        ReachTask(model, reward_type="shaped")
    with pytest.raises(ValueError, match="distance_threshold"):
        ReachTask(model, distance_threshold=0.0)


@pytest.mark.parametrize("duration, message", [
    (1e9, "duration = 1000000000.0 s: 10^12 ticks of reference at dt = 0.001 s (~3.4x10^14 bytes); "
          "expected at most 10^6 ticks (1000 s at this dt)"),
    (1e-9, "duration (s): expected a finite duration > 0 s (at least 1e-06 s)"),
])
def test_a_duration_that_costs_too_much_is_refused_at_construction(model, duration, message):
    with pytest.raises(ValueError) as err:
        ReachTask(model, duration=duration)
    assert message in str(err.value)
